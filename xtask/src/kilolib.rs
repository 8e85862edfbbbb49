//! The C library beside kilolib: `libkilopolicy.a`'s symbols (no interrupt vector, none of
//! kilolib's names), the kilolib link-test stand-in (its footprint against kilolib's, its
//! vectors refusing a clashing program), and the example (`robot-avr/kilopolicy/example/`)
//! built by its own `build.sh` against the stand-in, with the default policy and with every
//! shipped one.

use crate::artifacts::{kilopolicy_dir, Artifacts};
use crate::{other, root, simavr, sizes, Failure};
use std::path::{Path, PathBuf};
use std::process::Command;

/// kilolib's blank.c program, built from kilolib's source with its Makefile (avr-gcc 5.4.0,
/// -O3): text, data and bss. The stand-in is padded to exactly these.
pub const KILOLIB_BLANK: (u64, u64, u64) = (7042, 12, 98);

/// kilolib's Makefile flags (the stand-in is compiled as kilolib is).
const KILOLIB_CFLAGS: &[&str] = &[
    "-mmcu=atmega328p",
    "-Wall",
    "-O3",
    "-funsigned-char",
    "-funsigned-bitfields",
    "-fpack-struct",
    "-fshort-enums",
    "-DF_CPU=8000000",
];

/// Every name kilolib.a defines (kilolib.c, message_crc.c, message_send.S; `avr-nm` of the
/// archive built from acornejo/kilolib): a library defining one would clash with it.
pub const KILOLIB_NAMES: &[&str] = &[
    "delay",
    "estimate_distance",
    "get_ambientlight",
    "get_temperature",
    "get_voltage",
    "kilo_init",
    "kilo_irhigh",
    "kilo_irlow",
    "kilo_message_rx",
    "kilo_message_tx",
    "kilo_message_tx_success",
    "kilo_start",
    "kilo_straight_left",
    "kilo_straight_right",
    "kilo_ticks",
    "kilo_turn_left",
    "kilo_turn_right",
    "kilo_tx_period",
    "kilo_uid",
    "message_crc",
    "message_rx_dummy",
    "message_send",
    "message_tx_dummy",
    "message_tx_success_dummy",
    "rand_hard",
    "rand_seed",
    "rand_soft",
    "rx_busy",
    "rx_byteindex",
    "rx_bytevalue",
    "rx_dist",
    "rx_leadingbit",
    "rx_leadingbyte",
    "rx_msg",
    "set_color",
    "set_motors",
    "spinup_motors",
    "tx_clock",
    "tx_increment",
    "tx_mask",
    "wdt_init",
];

/// The archive's defined symbols, checked.
pub struct ArchiveCheck {
    /// Defined symbols listed (`avr-nm --defined-only`).
    pub symbols: usize,
    /// `__vector_*` or kilolib names among them.
    pub forbidden: Vec<String>,
}

/// Lists the symbols `lib` defines and picks out interrupt vectors and kilolib's names.
pub fn check_archive(lib: &Path) -> Result<ArchiveCheck, Failure> {
    let out = Command::new("avr-nm")
        .arg("--defined-only")
        .arg(lib)
        .output()
        .map_err(|e| other(format!("avr-nm: {e}")))?;
    if !out.status.success() {
        return Err(other(format!("avr-nm failed on {}", lib.display())));
    }
    Ok(forbidden_symbols(&String::from_utf8_lossy(&out.stdout)))
}

/// The defined symbols in `avr-nm --defined-only` output, and the interrupt vectors and
/// kilolib names among them.
fn forbidden_symbols(nm_output: &str) -> ArchiveCheck {
    let names: Vec<&str> = nm_output
        .lines()
        .filter_map(|l| {
            let mut parts = l.split_whitespace();
            let (_addr, _kind, name) = (parts.next()?, parts.next()?, parts.next()?);
            Some(name)
        })
        .collect();
    let forbidden = names
        .iter()
        .filter(|n| n.starts_with("__vector_") || KILOLIB_NAMES.contains(n))
        .map(|n| n.to_string())
        .collect();
    ArchiveCheck {
        symbols: names.len(),
        forbidden,
    }
}

/// The stand-in, built as kilolib builds itself: `<dir>/build/kilolib.a`.
pub struct Standin {
    /// The folder that plays kilolib's (its header is the stand-in's).
    pub include: PathBuf,
    /// The archive.
    pub archive: PathBuf,
    /// text, data, bss of its blank.c program (must be [`KILOLIB_BLANK`]).
    pub blank: (u64, u64, u64),
}

fn run_avr(cmd: &mut Command, what: &str) -> Result<(), Failure> {
    let out = cmd.output().map_err(|e| other(format!("{what}: {e}")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(other(format!(
            "{what} failed:\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )))
    }
}

/// Compiles the stand-in into an archive and measures its blank program.
pub fn build_standin(art: &Artifacts) -> Result<Standin, Failure> {
    let src = kilopolicy_dir().join("standin");
    let dir = art.dir.join("kilolib-standin");
    std::fs::create_dir_all(&dir).map_err(|e| other(format!("{}: {e}", dir.display())))?;
    let object = dir.join("kilolib_standin.o");
    let archive = dir.join("kilolib.a");
    run_avr(
        Command::new("avr-gcc")
            .args(KILOLIB_CFLAGS)
            .arg("-c")
            .arg(src.join("kilolib_standin.c"))
            .arg("-o")
            .arg(&object),
        "compiling the kilolib stand-in",
    )?;
    let _ = std::fs::remove_file(&archive);
    run_avr(
        Command::new("avr-ar").arg("rcs").arg(&archive).arg(&object),
        "avr-ar",
    )?;
    let blank = dir.join("blank.elf");
    run_avr(
        Command::new("avr-gcc")
            .args(KILOLIB_CFLAGS)
            .arg(format!("-I{}", src.display()))
            .arg(src.join("blank.c"))
            .arg(&archive)
            .arg("-o")
            .arg(&blank),
        "linking the stand-in's blank program",
    )?;
    Ok(Standin {
        include: src,
        blank: sizes(&blank)?,
        archive,
    })
}

/// True when `test/vector_clash.c` (a program defining kilolib's Timer0 vector) fails to
/// link against the stand-in because of that vector, as it does against kilolib.
pub fn standin_refuses_vector_clash(art: &Artifacts, standin: &Standin) -> Result<bool, Failure> {
    let elf = art.dir.join("kilolib-standin/vector_clash.elf");
    let out = Command::new("avr-gcc")
        .args(["-mmcu=atmega328p", "-Os"])
        .arg(format!("-I{}", standin.include.display()))
        .arg(kilopolicy_dir().join("test/vector_clash.c"))
        .arg(&standin.archive)
        .arg("-o")
        .arg(&elf)
        .output()
        .map_err(|e| other(format!("avr-gcc: {e}")))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    Ok(!out.status.success() && stderr.contains("multiple definition of `__vector_14'"))
}

/// One build of the example.
pub struct Example {
    /// Its ELF.
    pub elf: PathBuf,
    /// text + data.
    pub flash: u64,
    /// data + bss.
    pub ram_static: u64,
}

/// Runs the example's `build.sh` against the stand-in with `policy.h` from `policy_dir`.
pub fn build_example(
    art: &Artifacts,
    standin: &Standin,
    policy_dir: &Path,
    name: &str,
    cflags: &str,
) -> Result<Example, Failure> {
    build_example_with(art, standin, policy_dir, name, cflags, "libkilopolicy.a")
}

/// Builds the example's `calibrate_bot.c` (the turn-rate self-calibration) by the same
/// `build.sh` against the stand-in.
pub fn build_calibrate_bot(art: &Artifacts, standin: &Standin) -> Result<Example, Failure> {
    let dir = art.dir.join("kilolib-example");
    build_bot(
        art,
        standin,
        (&dir, "calibrate_bot", ""),
        "calibrate_bot",
        "libkilopolicy.a",
    )
}

/// [`build_example`] linking the archive `lib` of `target/robot/` (`KILOPOLICY_LIB`).
fn build_example_with(
    art: &Artifacts,
    standin: &Standin,
    policy_dir: &Path,
    name: &str,
    cflags: &str,
    lib: &str,
) -> Result<Example, Failure> {
    build_bot(art, standin, (policy_dir, name, cflags), "policy_bot", lib)
}

/// Runs `build.sh` for the example program `bot` (`BOT`): `(policy_dir, name, cflags)` as
/// [`build_example`] takes them.
fn build_bot(
    art: &Artifacts,
    standin: &Standin,
    (policy_dir, name, cflags): (&Path, &str, &str),
    bot: &str,
    lib: &str,
) -> Result<Example, Failure> {
    let out_dir = art.dir.join("kilolib-example");
    std::fs::create_dir_all(&out_dir).map_err(|e| other(format!("{}: {e}", out_dir.display())))?;
    let script = kilopolicy_dir().join("example/build.sh");
    run_avr(
        Command::new("sh")
            .arg(&script)
            .env("KILOLIB", &standin.include)
            .env("KILOLIB_A", &standin.archive)
            .env("KILOPOLICY", &art.dir)
            .env("POLICY", policy_dir)
            .env("OUT", &out_dir)
            .env("NAME", name)
            .env("BOT", bot)
            .env("KILOPOLICY_LIB", lib)
            .env("CFLAGS", format!("-Werror {cflags}")),
        &format!("{} ({name})", script.display()),
    )?;
    let elf = out_dir.join(format!("{name}.elf"));
    let (text, data, bss) = sizes(&elf)?;
    Ok(Example {
        elf,
        flash: text + data,
        ram_static: data + bss,
    })
}

/// Writes `policy.h` for the default test policy into `target/robot/kilolib-example/`.
pub fn default_policy_header(art: &Artifacts) -> Result<PathBuf, Failure> {
    let dir = art.dir.join("kilolib-example");
    std::fs::create_dir_all(&dir).map_err(|e| other(format!("{}: {e}", dir.display())))?;
    let image = std::fs::read(&art.default_policy)
        .map_err(|e| other(format!("{}: {e}", art.default_policy.display())))?;
    let header = dir.join("policy.h");
    let summary = policy_files::summary::summarize(&image)
        .map_err(|e| other(format!("{}: {e}", art.default_policy.display())))?;
    std::fs::write(&header, policy_files::header::c_header(&image, &summary))
        .map_err(|e| other(format!("{}: {e}", header.display())))?;
    Ok(dir)
}

/// A shipped policy (`policies/<name>.kpol` and its exported `policies/<name>.h`).
pub struct ShippedPolicy {
    /// Its name.
    pub name: String,
    /// Image bytes.
    pub bytes: u64,
    /// Its C header, copied as `policy.h` into a folder of its own.
    pub header_dir: PathBuf,
}

/// Every shipped policy that has an exported header, largest image first.
pub fn shipped_policies(art: &Artifacts) -> Result<Vec<ShippedPolicy>, Failure> {
    let dir = root().join("policies");
    let entries = std::fs::read_dir(&dir).map_err(|e| other(format!("{}: {e}", dir.display())))?;
    let mut found = Vec::new();
    for entry in entries.flatten() {
        let path = entry.path();
        if path.extension().and_then(|e| e.to_str()) != Some("kpol") {
            continue;
        }
        let Some(name) = path.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        let header = path.with_extension("h");
        if !header.exists() {
            continue;
        }
        let bytes = std::fs::metadata(&path)
            .map_err(|e| other(format!("{}: {e}", path.display())))?
            .len();
        let header_dir = art.dir.join("kilolib-example/shipped").join(name);
        std::fs::create_dir_all(&header_dir)
            .map_err(|e| other(format!("{}: {e}", header_dir.display())))?;
        std::fs::copy(&header, header_dir.join("policy.h"))
            .map_err(|e| other(format!("{}: {e}", header.display())))?;
        found.push(ShippedPolicy {
            name: name.to_string(),
            bytes,
            header_dir,
        });
    }
    found.sort_by(|a, b| b.bytes.cmp(&a.bytes).then(a.name.cmp(&b.name)));
    Ok(found)
}

/// `libkilopolicy-streaming.a`, checked as `libkilopolicy.a` is.
pub struct StreamingLibrary {
    /// Its defined symbols.
    pub archive: ArchiveCheck,
    /// The example linked with it and the largest streaming image the firmware preset makes
    /// (localization's frame, the default code width).
    pub example: Example,
    /// That image's bytes.
    pub image_bytes: usize,
    /// The C ABI test (its dense default policy) linked with it: `PASS` or `FAIL`.
    pub abi_test: Option<String>,
}

impl StreamingLibrary {
    /// Prints the figures and adds what breaks a budget to `broken`: the example must leave
    /// `room_budget` bytes below `bootloader`, the archive define no vector or kilolib name, and
    /// the C ABI test pass. Returns the bytes left.
    pub fn check(&self, bootloader: u64, room_budget: u64, broken: &mut Vec<String>) -> u64 {
        let room = bootloader.saturating_sub(self.example.flash);
        eprintln!(
            "kilolib example with libkilopolicy-streaming.a and a streaming image ({} B): {} B \
             text+data, {room} B free below {bootloader:#x} (budget: {room_budget} B); {} \
             symbols checked, C ABI test {}",
            self.image_bytes,
            self.example.flash,
            self.archive.symbols,
            self.abi_test.as_deref().unwrap_or("no result"),
        );
        if room < room_budget {
            broken.push(format!(
                "kilolib example with libkilopolicy-streaming.a leaves {room} B below \
                 {bootloader:#x} (< {room_budget} B)"
            ));
        }
        if !self.archive.forbidden.is_empty() {
            broken.push(format!(
                "libkilopolicy-streaming.a defines {}",
                self.archive.forbidden.join(", ")
            ));
        }
        if self.abi_test.as_deref() != Some("PASS") {
            broken.push("the C ABI test with libkilopolicy-streaming.a did not pass".into());
        }
        room
    }
}

/// Checks the streaming archive's symbols, links the example with it and a streaming image,
/// and runs the C ABI test on it in simavr.
pub fn streaming_library(art: &Artifacts, standin: &Standin) -> Result<StreamingLibrary, Failure> {
    let archive = check_archive(&art.kilopolicy_streaming_lib)?;
    let image = policy_format::quant::builtin_streaming_image(
        policy_format::TaskKind::Localization,
        policy_format::FIRMWARE_STREAMING_CODE_WIDTH,
        &policy_format::FIRMWARE_ACTOR_HIDDEN,
        0x4B50_4F4C_0002,
    )
    .map_err(|e| other(format!("streaming test image: {e}")))?;
    let dir = art.dir.join("kilolib-example/streaming");
    std::fs::create_dir_all(&dir).map_err(|e| other(format!("{}: {e}", dir.display())))?;
    let summary = policy_files::summary::summarize(&image)
        .map_err(|e| other(format!("streaming test image: {e}")))?;
    let header = dir.join("policy.h");
    std::fs::write(&header, policy_files::header::c_header(&image, &summary))
        .map_err(|e| other(format!("{}: {e}", header.display())))?;
    let example = build_example_with(
        art,
        standin,
        &dir,
        "policy_bot_streaming",
        "",
        "libkilopolicy-streaming.a",
    )?;
    let abi = crate::fields(&run_abi_test_with(art, &art.kilopolicy_streaming_lib)?);
    Ok(StreamingLibrary {
        archive,
        example,
        image_bytes: image.len(),
        abi_test: abi.get("abi_test").cloned(),
    })
}

/// Links `test/abi_test.c` (the C ABI's behaviour, checked on the simulated chip) and runs it
/// in simavr; returns its `key=value` output, which ends with `abi_test=PASS` or `FAIL`.
pub fn run_abi_test(art: &Artifacts) -> Result<String, Failure> {
    run_abi_test_with(art, &art.kilopolicy_lib)
}

/// [`run_abi_test`] with the archive `lib`.
fn run_abi_test_with(art: &Artifacts, lib: &Path) -> Result<String, Failure> {
    let dir = default_policy_header(art)?;
    let src = kilopolicy_dir();
    let elf = dir.join("abi_test.elf");
    run_avr(
        Command::new("avr-gcc")
            .args(["-mmcu=atmega328p", "-Os", "-mrelax", "-DF_CPU=8000000"])
            .args(["-Wall", "-Werror"])
            .arg(format!("-I{}", src.join("include").display()))
            .arg(format!("-I{}", dir.display()))
            .arg(src.join("test/abi_test.c"))
            .arg(lib)
            .args(["-Wl,--gc-sections", "-o"])
            .arg(&elf),
        "linking the C ABI test",
    )?;
    simavr(&elf)
}

#[cfg(test)]
mod tests {
    use super::forbidden_symbols;

    #[test]
    fn vectors_and_kilolib_names_are_caught_and_others_counted() {
        let nm = "\nkilopolicy-1.o:\n00000000 T kp_step\n00000000 T __vector_14\n\
                  00000000 B kilo_ticks\n00000000 t _RNvNtCs1_9robot_avr7kilobot5TICKS\n\
                  00000000 W memcpy\n";
        let check = forbidden_symbols(nm);
        assert_eq!(check.symbols, 5);
        assert_eq!(check.forbidden, vec!["__vector_14", "kilo_ticks"]);
    }

    #[test]
    fn a_clean_archive_passes() {
        let check = forbidden_symbols("x.o:\n00000000 T kp_init\n00000010 T kp_status\n");
        assert_eq!(check.symbols, 2);
        assert!(check.forbidden.is_empty());
    }
}
