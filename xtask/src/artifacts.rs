//! `avr-build`: the robot build and the files users flash or link, in `target/robot/`.

use crate::{build, check_tools, other, root, Failure};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Seed of the built-in policy the checks flash (a random network of the default size: it
/// exercises the firmware, it is not a trained policy).
const DEFAULT_POLICY_SEED: u64 = 0x4B50_4F4C_0001;

/// What `avr-build` produced.
pub struct Artifacts {
    /// `target/robot/`.
    pub dir: PathBuf,
    /// The robot firmware (no policy inside: it reads the policy region).
    pub robot_elf: PathBuf,
    /// The same as Intel HEX, for flashing.
    pub robot_hex: PathBuf,
    /// The firmware-in-the-loop build (mailbox instead of hardware) and its HEX.
    pub fitl_elf: PathBuf,
    /// See `fitl_elf`.
    pub fitl_hex: PathBuf,
    /// The cycle benchmark (firmware with a built-in image).
    pub bench_elf: PathBuf,
    /// The bench over the streaming built-in image.
    pub bench_streaming_elf: PathBuf,
    /// The turn-rate self-calibration run on scripted inputs.
    pub bench_calibration_elf: PathBuf,
    /// The dot-kernel self-test.
    pub kernel_elf: PathBuf,
    /// The C library for kilolib programs (dense images).
    pub kilopolicy_lib: PathBuf,
    /// The same library that also runs streaming images (format version 2).
    pub kilopolicy_streaming_lib: PathBuf,
    /// Its header.
    pub kilopolicy_header: PathBuf,
    /// A policy image of the default firmware size (graph task), for the checks.
    pub default_policy: PathBuf,
}

impl Artifacts {
    /// Lists the files.
    pub fn print(&self) {
        for (what, path) in [
            ("firmware ELF", &self.robot_elf),
            ("firmware HEX (policy region empty)", &self.robot_hex),
            ("firmware-in-the-loop ELF (mailbox)", &self.fitl_elf),
            ("kilolib C library", &self.kilopolicy_lib),
            ("... with streaming images", &self.kilopolicy_streaming_lib),
            ("its header", &self.kilopolicy_header),
            ("built-in test policy", &self.default_policy),
        ] {
            println!("{what:<36} {}", path.display());
        }
    }
}

/// The kilopolicy sources (header, example, link-test stand-in).
pub fn kilopolicy_dir() -> PathBuf {
    root().join("robot-avr/kilopolicy")
}

/// A policy image of the default firmware size for `task` (seeded random weights).
pub fn default_policy_image(task: policy_format::TaskKind) -> Result<Vec<u8>, Failure> {
    sim_harness::kilobot::image::random_policy_image(
        task,
        &policy_format::FIRMWARE_ACTOR_HIDDEN,
        DEFAULT_POLICY_SEED,
    )
    .map_err(|e| other(format!("default policy image: {e}")))
}

fn copy(from: &Path, to: &Path) -> Result<(), Failure> {
    std::fs::copy(from, to)
        .map(|_| ())
        .map_err(|e| other(format!("copy {} to {}: {e}", from.display(), to.display())))
}

/// Intel HEX of an ELF's flash contents (`avr-objcopy`, as users flash it).
pub fn elf_to_hex(elf: &Path, hex: &Path) -> Result<(), Failure> {
    let status = Command::new("avr-objcopy")
        .args(["-O", "ihex", "-R", ".eeprom"])
        .arg(elf)
        .arg(hex)
        .status()
        .map_err(|e| other(format!("avr-objcopy: {e}")))?;
    if status.success() {
        Ok(())
    } else {
        Err(other(format!("avr-objcopy failed on {}", elf.display())))
    }
}

/// Copies the staticlib cargo built without its `compiler_builtins` member. That member
/// defines generic Rust versions of libgcc's and avr-libc's routines (division, float
/// arithmetic, memcpy...); left in, it answers whatever kilolib needs from them when the
/// archive comes first on the link line (kilolib's float code then costs 2 KB more), and a
/// C program needed link flags to keep it out. The library's own object needs only routines
/// libgcc and avr-libc provide (`__mulsi3`, `__udivmodsi4`, `__udivmodhi4`, `memcpy`,
/// `memset`), so without the member every program gets those, shared with kilolib.
fn library_without_runtime(from: &Path, to: &Path) -> Result<(), Failure> {
    copy(from, to)?;
    let members = Command::new("avr-ar")
        .arg("t")
        .arg(to)
        .output()
        .map_err(|e| other(format!("avr-ar: {e}")))?;
    let runtime: Vec<String> = String::from_utf8_lossy(&members.stdout)
        .lines()
        .filter(|m| m.starts_with("compiler_builtins-"))
        .map(str::to_string)
        .collect();
    if runtime.is_empty() {
        return Ok(());
    }
    let status = Command::new("avr-ar")
        .arg("d")
        .arg(to)
        .args(&runtime)
        .status()
        .map_err(|e| other(format!("avr-ar: {e}")))?;
    if status.success() {
        Ok(())
    } else {
        Err(other(format!("avr-ar d failed on {}", to.display())))
    }
}

/// Builds `robot-avr/` (firmware, benchmarks, C library) and collects the artifacts.
pub fn avr_build() -> Result<Artifacts, Failure> {
    check_tools()?;
    let src = root().join("robot-avr");
    build(&src)?;
    let out = src.join("target/avr-none/release");
    let dir = root().join("target/robot");
    std::fs::create_dir_all(&dir).map_err(|e| other(format!("{}: {e}", dir.display())))?;
    let artifacts = Artifacts {
        robot_elf: dir.join("robot.elf"),
        robot_hex: dir.join("robot.hex"),
        fitl_elf: dir.join("fitl.elf"),
        fitl_hex: dir.join("fitl.hex"),
        bench_elf: out.join("bench.elf"),
        bench_streaming_elf: out.join("bench_streaming.elf"),
        bench_calibration_elf: out.join("bench_calibration.elf"),
        kernel_elf: out.join("kernel.elf"),
        kilopolicy_lib: dir.join("libkilopolicy.a"),
        kilopolicy_streaming_lib: dir.join("libkilopolicy-streaming.a"),
        kilopolicy_header: dir.join("kilopolicy.h"),
        default_policy: dir.join("default-policy.kpol"),
        dir,
    };
    copy(&out.join("robot.elf"), &artifacts.robot_elf)?;
    elf_to_hex(&artifacts.robot_elf, &artifacts.robot_hex)?;
    copy(&out.join("fitl.elf"), &artifacts.fitl_elf)?;
    elf_to_hex(&artifacts.fitl_elf, &artifacts.fitl_hex)?;
    library_without_runtime(&out.join("libkilopolicy.a"), &artifacts.kilopolicy_lib)?;
    library_without_runtime(
        &src.join(crate::STREAMING_LIB_TARGET)
            .join("avr-none/release/libkilopolicy.a"),
        &artifacts.kilopolicy_streaming_lib,
    )?;
    copy(
        &kilopolicy_dir().join("include/kilopolicy.h"),
        &artifacts.kilopolicy_header,
    )?;
    let image = default_policy_image(policy_format::TaskKind::Graph)?;
    std::fs::write(&artifacts.default_policy, image)
        .map_err(|e| other(format!("{}: {e}", artifacts.default_policy.display())))?;
    Ok(artifacts)
}
