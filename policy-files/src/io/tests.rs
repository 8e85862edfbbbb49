use super::*;
use policy_format::KILOBOT_POLICY_ADDR;

fn leftovers(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn regular_files_are_read_and_others_refused_without_opening() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a.kpol");
    std::fs::write(&file, b"KPOL1234").unwrap();
    assert_eq!(read_input(&file, 100).unwrap(), b"KPOL1234");

    let e = read_input(dir.path(), 100).unwrap_err();
    assert!(e.to_string().contains("is a directory"), "{e}");
    let e = read_input(&dir.path().join("missing"), 100).unwrap_err();
    assert!(e.to_string().contains("missing"), "{e}");
    let e = read_input(&file, 4).unwrap_err();
    assert!(e.to_string().contains("8 bytes, more than the 4"), "{e}");
}

#[cfg(unix)]
#[test]
fn a_fifo_is_refused_up_front_instead_of_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("policy.kpol");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    // Opening a FIFO with no writer would block this test forever.
    let e = read_policy_image(&fifo).unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    let e = Outputs::new().create(&fifo).err().unwrap();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    let e = Outputs::new().create(Path::new("/dev/null")).err().unwrap();
    assert!(e.to_string().contains("/dev/null"), "{e}");
}

#[test]
fn images_read_from_kpol_and_hex_alike() {
    let dir = tempfile::tempdir().unwrap();
    let image: Vec<u8> = b"KPOL".iter().copied().chain(0..40u8).collect();
    let kpol = dir.path().join("p.kpol");
    let hex = dir.path().join("p.hex");
    std::fs::write(&kpol, &image).unwrap();
    std::fs::write(&hex, crate::hex::image_hex(&image).unwrap()).unwrap();
    assert_eq!(read_policy_image(&kpol).unwrap(), image);
    assert_eq!(read_policy_image(&hex).unwrap(), image);

    std::fs::write(&hex, &image).unwrap();
    let e = read_policy_image(&hex).unwrap_err();
    assert!(e.to_string().contains("not Intel HEX"), "{e}");
    let mut elsewhere = crate::hex::Memory::default();
    elsewhere.insert(KILOBOT_POLICY_ADDR - 64, &image[..16]);
    std::fs::write(&hex, elsewhere.to_hex()).unwrap();
    let e = read_policy_image(&hex).unwrap_err();
    assert!(e.to_string().starts_with(&hex.display().to_string()), "{e}");
}

#[test]
fn outputs_appear_only_on_commit_and_a_dropped_set_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.kpol"), dir.path().join("b.h"));
    let mut out = Outputs::new();
    out.write(&a, b"one").unwrap();
    write!(out.create(&b).unwrap(), "two").unwrap();
    assert_eq!(out.destinations().count(), 2);
    assert!(!a.exists() && !b.exists());
    assert_eq!(
        leftovers(dir.path()).len(),
        2,
        "two temporaries while staged"
    );
    out.commit().unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), b"one");
    assert_eq!(std::fs::read(&b).unwrap(), b"two");
    assert_eq!(leftovers(dir.path()), ["a.kpol", "b.h"]);

    let mut out = Outputs::new();
    out.write(&a, b"replaced").unwrap();
    drop(out);
    assert_eq!(
        std::fs::read(&a).unwrap(),
        b"one",
        "untouched without commit"
    );
    assert_eq!(leftovers(dir.path()), ["a.kpol", "b.h"]);
}

#[test]
fn a_failed_commit_removes_what_it_placed() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.kpol");
    let blocked = dir.path().join("blocked");
    let mut out = Outputs::new();
    out.write(&good, b"image").unwrap();
    out.write(&blocked, b"x").unwrap();
    // A directory appears where the second output goes: its rename fails.
    std::fs::create_dir(&blocked).unwrap();
    std::fs::write(blocked.join("keep"), b"k").unwrap();
    let e = out.commit().unwrap_err();
    assert_eq!(e.path, blocked);
    assert!(!good.exists(), "the first output was taken back");
    assert_eq!(leftovers(dir.path()), ["blocked"]);
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_names_the_file_and_leaves_nothing() {
    // /dev/full is a device: refused as a destination before anything is written.
    let e = write_atomic(Path::new("/dev/full"), b"x").unwrap_err();
    assert_eq!(e.path, Path::new("/dev/full"));
    let dir = tempfile::tempdir().unwrap();
    let e = write_atomic(&dir.path().join("no/such/dir/p.kpol"), b"x").unwrap_err();
    assert!(e.to_string().contains("p.kpol: cannot write here"), "{e}");
    assert!(leftovers(dir.path()).is_empty());
}

#[test]
fn a_streamed_output_is_placed_only_when_committed() {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("run.trace");
    let mut staged = Staged::new(&trace).unwrap();
    staged.write_all(b"KBTRACE").unwrap();
    assert!(!trace.exists());
    drop(staged);
    assert!(
        leftovers(dir.path()).is_empty(),
        "a dropped stream leaves nothing"
    );

    let mut staged = Staged::new(&trace).unwrap();
    staged.write_all(b"KBTRACE").unwrap();
    staged.commit().unwrap();
    assert_eq!(std::fs::read(&trace).unwrap(), b"KBTRACE");

    // Given to a set, it goes with the set's other outputs.
    let mut out = Outputs::new();
    let mut staged = Staged::new(&trace).unwrap();
    staged.write_all(b"second").unwrap();
    out.add(staged).unwrap();
    out.write(&dir.path().join("junit.xml"), b"<x/>").unwrap();
    out.commit().unwrap();
    assert_eq!(std::fs::read(&trace).unwrap(), b"second");
}

#[test]
fn the_same_output_twice_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.xml");
    let mut out = Outputs::new();
    out.write(&a, b"1").unwrap();
    let e = out.write(&a, b"2").unwrap_err();
    assert!(e.to_string().contains("named twice"), "{e}");
}

#[test]
fn folders_made_for_outputs_go_again_unless_committed() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("render/frames");
    let mut out = Outputs::new();
    out.create_dir_all(&frames).unwrap();
    // Many written outputs hold no file open each (a render's frames).
    for i in 0..50 {
        out.write(&frames.join(format!("frame-{i:03}.png")), &[i])
            .unwrap();
    }
    drop(out);
    assert!(
        leftovers(dir.path()).is_empty(),
        "{:?}",
        leftovers(dir.path())
    );

    let mut out = Outputs::new();
    out.create_dir_all(&frames).unwrap();
    out.write(&frames.join("frame-000.png"), b"png").unwrap();
    out.commit().unwrap();
    assert_eq!(leftovers(&frames), ["frame-000.png"]);

    // A file where a folder should be is named.
    let file = dir.path().join("file");
    std::fs::write(&file, b"x").unwrap();
    let e = Outputs::new()
        .create_dir_all(&file.join("sub"))
        .unwrap_err();
    assert_eq!(e.path, file);
}
