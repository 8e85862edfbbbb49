//! Project automation (`cargo xtask ...`). It owns the host-side build, checks and artifacts
//! of the robot targets and must not contain robot logic or build anything but through cargo
//! and the AVR tools.
//!
//! - `cargo xtask avr-build` builds `robot-avr/` in release (nightly + build-std, with the
//!   outer stable cargo's environment removed so `robot-avr/rust-toolchain.toml` applies) and
//!   writes what a user flashes or links to `target/robot/`: `robot.elf` and `robot.hex` (the
//!   firmware, which reads its policy from the policy region at 0x4800),
//!   `robot-default-policy.hex` (firmware and a built-in policy in one file),
//!   `libkilopolicy.a` and `kilopolicy.h` (the C library for kilolib programs).
//! - `cargo xtask avr-report [--json]` builds, runs the `kernel` and `bench` ELFs in simavr,
//!   links the kilolib example, reads sizes and symbols, and checks the budgets (exit code 1,
//!   with the reasons on stderr, when one is broken; see `report.rs`).
//! - `cargo xtask avr-test` runs the robot firmware in libsimavr with good and bad policy
//!   images and checks what its motors and LED do (see `avr_test.rs`).
//! - `cargo xtask cortexm-report [--json]` builds the same firmware core for a Cortex-M0
//!   (`robot-cortexm/`, `thumbv6m-none-eabi`, with and without defmt logging) and reports its
//!   flash and RAM (see `cortexm.rs`).
//!
//! Missing tools exit with code 2 and name the apt packages.

mod artifacts;
mod avr_test;
mod cortexm;
mod kilolib;
mod report;

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// Both programs halt in well under a second of host time; a crashed one waits for gdb.
const SIMAVR_TIMEOUT: Duration = Duration::from_secs(30);

const USAGE: &str =
    "usage: cargo xtask (avr-build | avr-report [--json] | avr-test | cortexm-report [--json])";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().skip(1).any(|a| a == "--json");
    let result = match args.first().map(String::as_str) {
        Some("avr-build") => artifacts::avr_build().map(|a| {
            a.print();
            true
        }),
        Some("avr-report") => report::avr_report(json),
        Some("avr-test") => avr_test::avr_test(),
        Some("cortexm-report") => cortexm::cortexm_report(json).map_err(Failure::Other),
        _ => {
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(Failure::Tools(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
        Err(Failure::Other(msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(1)
        }
    }
}

pub(crate) enum Failure {
    Tools(String),
    Other(String),
}

pub(crate) fn other(msg: impl Into<String>) -> Failure {
    Failure::Other(msg.into())
}

pub(crate) fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

pub(crate) fn check_tools() -> Result<(), Failure> {
    let missing: Vec<&str> = ["avr-gcc", "simavr", "avr-size", "avr-nm", "avr-ar"]
        .into_iter()
        .filter(|tool| {
            Command::new(tool)
                .arg("--version")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_err()
        })
        .collect();
    if missing.is_empty() {
        Ok(())
    } else {
        Err(Failure::Tools(format!(
            "missing {}: install with `apt-get install gcc-avr avr-libc binutils-avr simavr`",
            missing.join(", ")
        )))
    }
}

/// A cargo command for `robot-avr/` with the outer cargo's settings removed, so that
/// `robot-avr/rust-toolchain.toml` and `robot-avr/.cargo/config.toml` take effect.
pub(crate) fn robot_cargo(dir: &Path) -> Command {
    let mut cmd = Command::new("cargo");
    cmd.current_dir(dir);
    for var in [
        "RUSTUP_TOOLCHAIN",
        "RUSTC",
        "RUSTC_WRAPPER",
        "RUSTC_WORKSPACE_WRAPPER",
        "RUSTDOC",
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_TARGET",
    ] {
        cmd.env_remove(var);
    }
    for (key, _) in std::env::vars_os() {
        let key = key.to_string_lossy().into_owned();
        if key.starts_with("CARGO_") && key != "CARGO_HOME" {
            cmd.env_remove(key);
        }
    }
    cmd
}

/// Where (inside `robot-avr/`) the streaming kilolib archive is built.
pub(crate) const STREAMING_LIB_TARGET: &str = "target/kilopolicy-streaming";

pub(crate) fn build(dir: &Path) -> Result<(), Failure> {
    // Check the toolchain file took effect: rustup's proxy, in this directory, with this
    // environment, must pick nightly.
    let version = Command::new("rustc")
        .current_dir(dir)
        .env_remove("RUSTUP_TOOLCHAIN")
        .arg("--version")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .unwrap_or_default();
    if !version.contains("nightly") {
        return Err(other(format!(
            "robot-avr/rust-toolchain.toml did not select nightly (rustc says {:?}); \
             install it with `rustup toolchain install nightly --component rust-src`",
            version.trim()
        )));
    }
    // Separate builds: one `--workspace` build would unify robot-avr's features, giving the
    // kilolib library the firmware's `two-row-dot` kernel its flash budget cannot spare.
    for args in [
        &[
            "build",
            "--release",
            "--workspace",
            "--exclude",
            "kilopolicy",
        ][..],
        &["build", "--release", "-p", "kilopolicy"][..],
        // libkilopolicy-streaming.a: the same crate with streaming images, in its own
        // target folder so that neither archive overwrites the other.
        &[
            "build",
            "--release",
            "-p",
            "kilopolicy",
            "--features",
            "streaming",
            "--target-dir",
            STREAMING_LIB_TARGET,
        ][..],
    ] {
        let status = robot_cargo(dir)
            .args(args)
            .status()
            .map_err(|e| other(format!("cannot run cargo in {}: {e}", dir.display())))?;
        if !status.success() {
            return Err(other("robot-avr build failed (see cargo's output above)"));
        }
    }
    Ok(())
}

/// Runs an ELF in simavr until it halts (or the timeout) and returns its UART output.
pub(crate) fn simavr(elf: &Path) -> Result<String, Failure> {
    let mut child = Command::new("simavr")
        .args(["-m", "atmega328p", "-f", "8000000"])
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| other(format!("cannot start simavr: {e}")))?;
    let mut out_pipe = child.stdout.take();
    let mut err_pipe = child.stderr.take();
    let out_reader = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(p) = out_pipe.as_mut() {
            let _ = p.read_to_string(&mut s);
        }
        s
    });
    let err_reader = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(p) = err_pipe.as_mut() {
            let _ = p.read_to_string(&mut s);
        }
        s
    });
    let start = Instant::now();
    let mut timed_out = false;
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if start.elapsed() > SIMAVR_TIMEOUT => {
                let _ = child.kill();
                let _ = child.wait();
                timed_out = true;
                break;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => return Err(other(format!("simavr: {e}"))),
        }
    }
    let text = out_reader.join().unwrap_or_default() + &err_reader.join().unwrap_or_default();
    if timed_out {
        eprintln!(
            "warning: {} did not halt within {:?} (a crash makes simavr wait for gdb)",
            elf.display(),
            SIMAVR_TIMEOUT
        );
    }
    Ok(strip_ansi(&text))
}

fn strip_ansi(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for c in chars.by_ref() {
                if c.is_ascii_alphabetic() {
                    break;
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// `key=value` fields of the program's lines (simavr adds colour codes and a trailing dot).
pub(crate) fn fields(text: &str) -> BTreeMap<String, String> {
    text.split_whitespace()
        .filter_map(|tok| tok.split_once('='))
        .map(|(k, v)| (k.to_string(), v.trim_end_matches('.').to_string()))
        .collect()
}

pub(crate) fn number(f: &BTreeMap<String, String>, key: &str) -> Option<u64> {
    f.get(key).and_then(|v| v.parse().ok())
}

/// (text, data, bss) from `avr-size` (Berkeley format).
pub(crate) fn sizes(elf: &Path) -> Result<(u64, u64, u64), Failure> {
    let out = Command::new("avr-size")
        .arg(elf)
        .output()
        .map_err(|e| other(format!("avr-size: {e}")))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let nums: Vec<u64> = text
        .lines()
        .nth(1)
        .unwrap_or("")
        .split_whitespace()
        .take(3)
        .filter_map(|n| n.parse().ok())
        .collect();
    match nums[..] {
        [t, d, b] => Ok((t, d, b)),
        _ => Err(other(format!("cannot read avr-size output: {text}"))),
    }
}

pub(crate) fn panic_symbols(elf: &Path) -> Result<Vec<String>, Failure> {
    let out = Command::new("avr-nm")
        .arg(elf)
        .output()
        .map_err(|e| other(format!("avr-nm: {e}")))?;
    Ok(String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.to_ascii_lowercase().contains("panic"))
        .map(|l| l.split_whitespace().last().unwrap_or("").to_string())
        .collect())
}

/// True when `elf` defines `symbol` (`avr-nm --defined-only`).
pub(crate) fn defines_symbol(elf: &Path, symbol: &str) -> Result<bool, Failure> {
    let out = Command::new("avr-nm")
        .arg("--defined-only")
        .arg(elf)
        .output()
        .map_err(|e| other(format!("avr-nm: {e}")))?;
    Ok(String::from_utf8_lossy(&out.stdout)
        .lines()
        .any(|l| l.split_whitespace().last() == Some(symbol)))
}
