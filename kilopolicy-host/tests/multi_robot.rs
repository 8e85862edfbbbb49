//! The host library in C, many robots in one process: `tests/c/multi_robot.c` (compiled
//! with `cc` against `libkilopolicy_host.a` and the shared header) runs 10 robots side by
//! side, fed interleaved messages and steps; every answer must equal, bit for bit, what the
//! Rust firmware (`firmware::Controller`, the robot's capacity) answers for a controller of
//! its own fed only that robot's inputs. Shared or overflowing state between robots would
//! make the answers differ (each robot hears other neighbours at other distances, one runs
//! a truncated image and faults).

use firmware::message::{KiloMessage, Payload, MESSAGE_LEN};
use firmware::motion::{Calibration, MotionConfig, StoredRates};
use firmware::{Controller, ControllerConfig, Status};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const ROBOTS: usize = 10;

type Reference = Controller<&'static [u8], 8, 260, 32>;

/// The documented `kp_config_t` mapping: id, seed byte stirred in, typical calibration.
fn reference_config(id: u16, seed: u8) -> ControllerConfig {
    let mut c = ControllerConfig {
        robot_id: id,
        ..ControllerConfig::default()
    };
    c.seed ^= u16::from(seed) << 8 | u16::from(seed);
    c.motion = MotionConfig {
        calibration: Calibration::TYPICAL,
        ..MotionConfig::default()
    };
    c
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// `target/<profile>/` of this test binary (it runs from `target/<profile>/deps/`).
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary has a path");
    exe.parent()
        .and_then(Path::parent)
        .expect("the test binary lives in target/<profile>/deps")
        .to_path_buf()
}

/// The static library cargo built beside this test. `cargo build` copies it to
/// `target/<profile>/libkilopolicy_host.a`; `cargo test` leaves it only in `deps/` under its
/// hashed name, so the newest of those is the one built with this test.
fn static_library() -> PathBuf {
    let dir = profile_dir();
    let deps = dir.join("deps");
    let hashed = std::fs::read_dir(&deps)
        .unwrap_or_else(|e| panic!("{}: {e}", deps.display()))
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("libkilopolicy_host-") && n.ends_with(".a"))
        })
        .max_by_key(|p| p.metadata().and_then(|m| m.modified()).ok());
    let lib = hashed.unwrap_or_else(|| dir.join("libkilopolicy_host.a"));
    assert!(lib.exists(), "{} not built", lib.display());
    lib
}

fn compile_c(dir: &Path) -> PathBuf {
    let lib = static_library();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bin = dir.join("multi_robot");
    let out = Command::new("cc")
        .args(["-std=c99", "-Wall", "-Werror", "-O1", "-o"])
        .arg(&bin)
        .arg(root.join("tests/c/multi_robot.c"))
        .arg(format!(
            "-I{}",
            root.join("../robot-avr/kilopolicy/include").display()
        ))
        .arg(&lib)
        .args(["-lpthread", "-ldl", "-lm"])
        .output()
        .expect("a host C compiler (cc)");
    assert!(
        out.status.success(),
        "cc failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    bin
}

#[test]
fn header_robot_size_matches_the_library() {
    let header = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../robot-avr/kilopolicy/include/kilopolicy.h"),
    )
    .expect("the header");
    let line = format!("#define KP_ROBOT_SIZE {}u", kilopolicy_host::KP_ROBOT_SIZE);
    assert!(header.contains(&line), "the header lacks `{line}`");
    assert!(kilopolicy_host::kp_robot_size() <= kilopolicy_host::KP_ROBOT_SIZE);
}

#[test]
fn ten_robots_in_one_process_act_as_ten_separate_firmware_robots() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    ten_robots(&root.join("../policies/graph-6-robot.kpol"), "dense");
}

/// The same with a streaming actor (format version 2): the library's robots keep codes in
/// their rings, each its own.
#[test]
fn ten_robots_run_a_streaming_image_as_the_firmware_does() {
    let bytes = policy_format::quant::builtin_streaming_image(
        policy_format::TaskKind::Graph,
        8,
        &policy_format::FIRMWARE_ACTOR_HIDDEN,
        21,
    )
    .expect("a streaming image");
    let dir = std::env::temp_dir().join(format!("kilopolicy-host-s-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("streaming.kpol");
    std::fs::write(&path, bytes).expect("write the image");
    ten_robots(&path, "streaming");
    let _ = std::fs::remove_dir_all(&dir);
}

fn ten_robots(image_path: &Path, name: &str) {
    let image: &'static [u8] = Box::leak(std::fs::read(image_path).expect("policy").into());
    let dir = std::env::temp_dir().join(format!("kilopolicy-host-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bin = compile_c(&dir);

    let mut reference: Vec<Reference> = Vec::new();
    let mut script = String::new();
    let mut want = Vec::new();
    for r in 0..ROBOTS {
        let id = 100 + r as u16 * 7;
        let seed = (r * 37) as u8;
        // The last robot gets a truncated image: it faults, the others must not notice.
        let len = if r == ROBOTS - 1 {
            image.len() - 1
        } else {
            image.len()
        };
        let mut c = Reference::empty(reference_config(id, seed));
        c.load(&image[..len]);
        let status = match c.status() {
            Status::Running => 0,
            Status::Fault(f) => f.code(),
        };
        script += &format!("init {r} {id} {seed} {len}\n");
        want.push(format!("init {r} {status}"));
        // Every third robot has its own speeds (Kilombo's 13 °/s and 7 mm/s), the next
        // implausible ones that must keep the nominal schedule.
        let rates = match r % 3 {
            1 => Some((13, 70)),
            2 => Some((0xFF, 3)),
            _ => None,
        };
        if let Some((turn, forward)) = rates {
            let before = c.config().motion;
            c.set_stored_rates(StoredRates {
                turn_deg_s: turn,
                forward_tenth_mm_s: forward,
            });
            assert_eq!(c.config().motion == before, r % 3 == 2, "robot {r}");
            script += &format!("rates {r} {turn} {forward}\n");
            want.push(format!("rates {r}"));
        }
        reference.push(c);
    }
    let mut running = 0;
    for tick in (0u32..1500).step_by(3) {
        for (r, c) in reference.iter_mut().enumerate() {
            // Robot r hears robots r+1 .. r+r%4 (robot 0 hears no one), at distances of its
            // own that drift over time, plus now and then a corrupted message.
            for k in 1..=(r % 4) {
                let sender = 100 + ((r + k) % ROBOTS) as u16 * 7;
                let mut msg = KiloMessage::encode(Payload { sender, flags: 0 });
                if (tick / 3 + k as u32).is_multiple_of(11) {
                    msg.0[3] ^= 0x10;
                }
                let dist = 35 + ((r * 13 + k * 17 + tick as usize / 30) % 60) as u16;
                let taken = c.on_raw_message(&msg, dist) as u8;
                script += &format!("rx {r} {dist} {}\n", hex(&msg.0));
                want.push(format!("rx {r} {taken}"));
            }
            let cmd = c.step(tick);
            let changed = c.take_outgoing_changed() as u8;
            let tx: [u8; MESSAGE_LEN] = c.outgoing().0;
            running += (cmd.left | cmd.right != 0) as usize;
            script += &format!("step {r} {tick}\n");
            want.push(format!(
                "step {r} {} {} {} {changed} {}",
                cmd.left,
                cmd.right,
                cmd.led.packed(),
                hex(&tx)
            ));
        }
    }
    assert!(
        running > 0,
        "the reference robots never drove: a useless test"
    );

    let mut child = Command::new(&bin)
        .arg(image_path)
        .arg(ROBOTS.to_string())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("run the C test");
    let mut stdin = child.stdin.take().expect("stdin");
    let writer = std::thread::spawn(move || stdin.write_all(script.as_bytes()));
    let out = child.wait_with_output().expect("C test output");
    writer.join().expect("writer").expect("write commands");
    assert!(out.status.success(), "the C test failed: {:?}", out.status);
    let got: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_string)
        .collect();
    assert_eq!(got.len(), want.len(), "answers");
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(g, w, "answer {i} differs");
    }
    // Robots differ from each other (so equal answers are not one shared robot's).
    let first_steps: std::collections::BTreeSet<&String> = want
        .iter()
        .filter(|l| l.starts_with("step"))
        .take(ROBOTS)
        .collect();
    assert!(first_steps.len() == ROBOTS);
    let _ = std::fs::remove_dir_all(&dir);
}
