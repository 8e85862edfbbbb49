//! Project automation (`cargo xtask ...`). It owns the host-side checks of the robot build and
//! must not contain robot logic or build anything but through cargo and the AVR tools.
//!
//! `cargo xtask avr-report [--json]` builds `robot-avr/` in release (nightly + build-std, with
//! the outer stable cargo's environment removed so `robot-avr/rust-toolchain.toml` applies),
//! runs its `kernel` and `bench` ELFs in simavr, reads `avr-size` and `avr-nm` of the ELFs,
//! and prints the figures (a table, or one JSON object with `--json`).
//!
//! Budgets (exit code 1, with the reasons on stderr, when one is broken):
//! - `flash_bytes` (text + data of the robot ELF, code plus built-in policy) ≤ 20480;
//! - `ram_static_bytes + stack_peak_bytes` ≤ 1024;
//! - no symbol containing "panic" in any ELF;
//! - the kernel self-test passed and the bench reported its figures;
//! - `step_cycles` (the worst control step of the bench, everything included) ≤ 200000;
//! - `cycles_per_mac` ≤ 12.
//!
//! `cycles_per_mac` is the cycles spent inside the dot products of one control step (each
//! `WeightStore::dot2_i8` call timed with Timer1, the timer's own cost taken out) divided by
//! that step's MACs: the kernel, its per-row call and range checks included; requantization,
//! activation and the rest of the step excluded (they are in `step_cycles`).
//!
//! Missing tools (avr-gcc, simavr, binutils-avr) exit with code 2 and name the apt packages.

use serde_json::{json, Map, Value};
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

const FLASH_BUDGET: u64 = 20480;
const RAM_BUDGET: u64 = 1024;
const STEP_CYCLES_BUDGET: u64 = 200_000;
const CYCLES_PER_MAC_BUDGET: f64 = 12.0;
/// Both programs halt in well under a second of host time; a crashed one waits for gdb.
const SIMAVR_TIMEOUT: Duration = Duration::from_secs(30);

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("avr-report") => {
            let json = args.iter().skip(1).any(|a| a == "--json");
            match avr_report(json) {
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
        _ => {
            eprintln!("usage: cargo xtask avr-report [--json]");
            ExitCode::from(2)
        }
    }
}

enum Failure {
    Tools(String),
    Other(String),
}

fn other(msg: impl Into<String>) -> Failure {
    Failure::Other(msg.into())
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

fn check_tools() -> Result<(), Failure> {
    let missing: Vec<&str> = ["avr-gcc", "simavr", "avr-size", "avr-nm"]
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
fn robot_cargo(dir: &Path) -> Command {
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

fn build(dir: &Path) -> Result<(), Failure> {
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
    let status = robot_cargo(dir)
        .args(["build", "--release"])
        .status()
        .map_err(|e| other(format!("cannot run cargo in {}: {e}", dir.display())))?;
    if status.success() {
        Ok(())
    } else {
        Err(other("robot-avr build failed (see cargo's output above)"))
    }
}

/// Runs an ELF in simavr until it halts (or the timeout) and returns its UART output.
fn simavr(elf: &Path) -> Result<String, Failure> {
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
fn fields(text: &str) -> BTreeMap<String, String> {
    text.split_whitespace()
        .filter_map(|tok| tok.split_once('='))
        .map(|(k, v)| (k.to_string(), v.trim_end_matches('.').to_string()))
        .collect()
}

fn number(f: &BTreeMap<String, String>, key: &str) -> Option<u64> {
    f.get(key).and_then(|v| v.parse().ok())
}

/// (text, data, bss) from `avr-size` (Berkeley format).
fn sizes(elf: &Path) -> Result<(u64, u64, u64), Failure> {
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

fn panic_symbols(elf: &Path) -> Result<Vec<String>, Failure> {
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

fn avr_report(json: bool) -> Result<bool, Failure> {
    check_tools()?;
    let dir = root().join("robot-avr");
    build(&dir)?;
    let out = dir.join("target/avr-none/release");
    let (robot, bench, kernel) = (
        out.join("robot.elf"),
        out.join("bench.elf"),
        out.join("kernel.elf"),
    );
    let (text, data, bss) = sizes(&robot)?;
    let kernel_text = simavr(&kernel)?;
    let kernel_out = fields(&kernel_text);
    let bench_out = fields(&simavr(&bench)?);
    let mut panics = Vec::new();
    for elf in [&robot, &bench, &kernel] {
        panics.extend(panic_symbols(elf)?);
    }

    let flash = text + data;
    let ram_static = data + bss;
    let stack_peak = number(&bench_out, "stack_peak");
    let step_cycles = number(&bench_out, "step_cycles");
    let macs = number(&bench_out, "macs");
    let dot_cycles = number(&bench_out, "dot_cycles");
    let cycles_per_mac = match (dot_cycles, macs) {
        (Some(c), Some(m)) if m > 0 => Some((c as f64 / m as f64 * 100.0).round() / 100.0),
        _ => None,
    };
    let selftest = kernel_out.get("dot_selftest").cloned();

    let mut broken = Vec::new();
    if flash > FLASH_BUDGET {
        broken.push(format!("flash {flash} B > {FLASH_BUDGET} B"));
    }
    match stack_peak {
        Some(s) if ram_static + s > RAM_BUDGET => broken.push(format!(
            "RAM {ram_static} B static + {s} B stack = {} B > {RAM_BUDGET} B",
            ram_static + s
        )),
        Some(_) => {}
        None => broken.push(format!(
            "bench did not report its figures (output: {:?})",
            bench_out
        )),
    }
    if !panics.is_empty() {
        broken.push(format!("panic symbols linked: {}", panics.join(", ")));
    }
    if selftest.as_deref() != Some("PASS") {
        broken.push(format!(
            "kernel self-test: {}",
            selftest.as_deref().unwrap_or("no result")
        ));
    }
    match step_cycles {
        Some(c) if c > STEP_CYCLES_BUDGET => {
            broken.push(format!("step_cycles {c} > {STEP_CYCLES_BUDGET}"))
        }
        Some(_) => {}
        None => broken.push("bench did not report step_cycles".to_string()),
    }
    match cycles_per_mac {
        Some(c) if c > CYCLES_PER_MAC_BUDGET => {
            broken.push(format!("cycles_per_mac {c} > {CYCLES_PER_MAC_BUDGET}"))
        }
        Some(_) => {}
        None => broken.push("bench did not report dot_cycles and macs".to_string()),
    }
    let ok = broken.is_empty();

    // `kernel n=N cycles=C` lines: cycles of one dot product of N inputs, call included.
    let kernel_cycles: Map<String, Value> = kernel_text
        .lines()
        .filter(|l| l.trim_start().starts_with("kernel "))
        .filter_map(|l| {
            let f = fields(l);
            Some((f.get("n")?.clone(), json!(number(&f, "cycles")?)))
        })
        .collect();
    let report = json!({
        "flash_bytes": flash,
        "ram_static_bytes": ram_static,
        "stack_peak_bytes": stack_peak,
        "stack_peak_boot_bytes": number(&bench_out, "stack_peak_boot"),
        "step_cycles": step_cycles,
        "step_cycles_mean": number(&bench_out, "step_cycles_mean"),
        "macs": macs,
        "dot_cycles": dot_cycles,
        "cycles_per_mac": cycles_per_mac,
        "rx_cycles": number(&bench_out, "rx_cycles"),
        "boot_cycles": number(&bench_out, "boot_cycles"),
        "dot_selftest": selftest,
        "kernel_cycles_by_len": kernel_cycles,
        "elf": robot.display().to_string(),
        "bench_elf": bench.display().to_string(),
        "kernel_elf": kernel.display().to_string(),
        "panic_symbols": panics.len(),
        "budgets_ok": ok,
        "budget_failures": broken,
        // Kept for consumers of the JSON: the cycle goals are budgets now, so nothing is
        // ever only "missed".
        "goals_missed": Vec::<String>::new(),
    });
    if json {
        println!("{report}");
    } else {
        print_table(&report);
    }
    for b in &broken {
        eprintln!("budget exceeded: {b}");
    }
    Ok(ok)
}

fn print_table(report: &Value) {
    let show = |v: &Value| match v {
        Value::Null => "-".to_string(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    let rows = [
        ("flash_bytes", format!("budget {FLASH_BUDGET}")),
        (
            "ram_static_bytes",
            format!("with stack, budget {RAM_BUDGET}"),
        ),
        ("stack_peak_bytes", String::new()),
        ("stack_peak_boot_bytes", "during boot".to_string()),
        ("step_cycles", format!("budget {STEP_CYCLES_BUDGET}")),
        ("step_cycles_mean", String::new()),
        ("macs", String::new()),
        ("dot_cycles", "per step".to_string()),
        ("cycles_per_mac", format!("budget {CYCLES_PER_MAC_BUDGET}")),
        ("rx_cycles", "one message".to_string()),
        ("boot_cycles", "image check".to_string()),
        ("dot_selftest", String::new()),
        ("panic_symbols", "must be 0".to_string()),
        ("budgets_ok", String::new()),
        ("elf", String::new()),
        ("bench_elf", String::new()),
    ];
    for (key, note) in rows {
        println!("{key:<18} {:>12}  {note}", show(&report[key]));
    }
}
