//! `avr-test`: the robot firmware, built once, runs in libsimavr with each policy image a user
//! might flash, and its outputs are checked: a good image drives the motors; a missing,
//! corrupted, wrong-version or too-large image leaves them off and blinks the red LED.
//!
//! The probe (`c/avr_probe.c`) loads the firmware's Intel HEX exactly as it is flashed (alone,
//! with the exporter's policy HEX over it, or the exporter's combined HEX), or writes a raw
//! image into the policy region, runs three simulated seconds and samples the motor PWM
//! registers and the LED pins. It is compiled here with the host C compiler against
//! libsimavr (Debian: `libsimavr-dev`), so the host workspace itself never links libsimavr.

use crate::artifacts::{avr_build, default_policy_image, Artifacts};
use crate::{fields, number, other, root, Failure};
use policy_format::{crc32_of_store, TaskKind, CRC_LEN};
use std::path::{Path, PathBuf};
use std::process::Command;

/// What a case expects of the robot.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Expect {
    /// Motors driven at some point (the LED shows task state: red is "not localized yet" in
    /// the localization task, so it is not checked).
    Drives,
    /// Motors never driven, the red LED blinking.
    Refuses,
}

/// What is flashed.
enum Region {
    /// The firmware HEX, and these bytes written raw at the policy region.
    Image(Vec<u8>),
    /// The firmware HEX with the region erased.
    Erased,
    /// Only this HEX (the exporter's `policy.combined.hex`: firmware and policy in one file).
    Combined(String),
    /// The firmware HEX, then this one over it (the exporter's `policy.hex`: an update).
    PolicyHex(String),
}

struct Case {
    name: &'static str,
    region: Region,
    expect: Expect,
}

fn probe_binary(dir: &Path) -> Result<PathBuf, Failure> {
    let source = root().join("xtask/c/avr_probe.c");
    let binary = dir.join("avr_probe");
    if !Path::new("/usr/include/simavr/sim_avr.h").exists() {
        return Err(Failure::Tools(
            "libsimavr headers missing: install with `apt-get install libsimavr-dev`".into(),
        ));
    }
    let out = Command::new("cc")
        .args(["-O2", "-o"])
        .arg(&binary)
        .arg(&source)
        .arg("-lsimavr")
        .output()
        .map_err(|e| Failure::Tools(format!("no host C compiler (cc): {e}")))?;
    if !out.status.success() {
        return Err(other(format!(
            "compiling {}: {}",
            source.display(),
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    Ok(binary)
}

/// Rewrites the version field and the CRC, so only the version is wrong.
fn with_version(mut image: Vec<u8>, version: u16) -> Vec<u8> {
    image[4..6].copy_from_slice(&version.to_le_bytes());
    let body = image.len() - CRC_LEN;
    let crc = crc32_of_store(&image.as_slice(), 0, body);
    image[body..].copy_from_slice(&crc.to_le_bytes());
    image
}

fn cases(art: &Artifacts) -> Result<Vec<Case>, Failure> {
    let graph = default_policy_image(TaskKind::Graph)?;
    let firmware_hex = std::fs::read_to_string(&art.robot_hex)
        .map_err(|e| other(format!("{}: {e}", art.robot_hex.display())))?;
    let hex_error = |e: policy_files::hex::HexError| other(format!("policy HEX: {e}"));
    let combined = policy_files::hex::combine(&firmware_hex, &graph).map_err(hex_error)?;
    let mut bad_crc_graph = graph.clone();
    let last = bad_crc_graph.len() - 1;
    bad_crc_graph[last] ^= 0x01;
    let bad_combined =
        policy_files::hex::combine(&firmware_hex, &bad_crc_graph).map_err(hex_error)?;
    let localization = default_policy_image(TaskKind::Localization)?;
    let localization_hex = policy_files::hex::image_hex(&localization).map_err(hex_error)?;
    let mut bad_crc = graph.clone();
    let mid = bad_crc.len() / 2;
    bad_crc[mid] ^= 0x10;
    let wide = sim_harness::kilobot::image::random_policy_image(TaskKind::Graph, &[64, 16], 7)
        .map_err(|e| other(format!("wide image: {e}")))?;
    let mut oversized = graph.clone();
    // A blob length past the region: the firmware must not read beyond it.
    oversized[8..12].copy_from_slice(&0x0001_0000u32.to_le_bytes());
    Ok(vec![
        Case {
            name: "graph policy",
            region: Region::Image(graph.clone()),
            expect: Expect::Drives,
        },
        Case {
            name: "localization policy",
            region: Region::Image(localization),
            expect: Expect::Drives,
        },
        Case {
            name: "combined HEX (firmware + graph policy)",
            region: Region::Combined(combined),
            expect: Expect::Drives,
        },
        Case {
            name: "policy HEX flashed over the firmware",
            region: Region::PolicyHex(localization_hex),
            expect: Expect::Drives,
        },
        Case {
            name: "combined HEX with a bad CRC",
            region: Region::Combined(bad_combined),
            expect: Expect::Refuses,
        },
        Case {
            name: "erased region (no policy)",
            region: Region::Erased,
            expect: Expect::Refuses,
        },
        Case {
            name: "one flipped bit (bad CRC)",
            region: Region::Image(bad_crc),
            expect: Expect::Refuses,
        },
        Case {
            name: "unsupported format version",
            region: Region::Image(with_version(graph.clone(), 2)),
            expect: Expect::Refuses,
        },
        Case {
            name: "layer wider than the firmware (64)",
            region: Region::Image(wide),
            expect: Expect::Refuses,
        },
        Case {
            name: "header larger than the region",
            region: Region::Image(oversized),
            expect: Expect::Refuses,
        },
    ])
}

struct Observed {
    samples: u64,
    motors_on: u64,
    red_on: u64,
    line: String,
}

fn run_probe(probe: &Path, art: &Artifacts, case: &Case) -> Result<Observed, Failure> {
    let mut cmd = Command::new(probe);
    let write = |name: &str, bytes: &[u8]| -> Result<PathBuf, Failure> {
        let file = art.dir.join(name);
        std::fs::write(&file, bytes).map_err(|e| other(format!("{}: {e}", file.display())))?;
        Ok(file)
    };
    match &case.region {
        Region::Image(bytes) => {
            cmd.arg("--kpol")
                .arg(write("avr-test-image.kpol", bytes)?)
                .arg(&art.robot_hex);
        }
        Region::Erased => {
            cmd.arg("--erase-region").arg(&art.robot_hex);
        }
        Region::Combined(hex) => {
            cmd.arg(write("avr-test-combined.hex", hex.as_bytes())?);
        }
        Region::PolicyHex(hex) => {
            cmd.arg(&art.robot_hex)
                .arg(write("avr-test-policy.hex", hex.as_bytes())?);
        }
    }
    let out = cmd.output().map_err(|e| other(format!("avr_probe: {e}")))?;
    let line = String::from_utf8_lossy(&out.stdout).trim().to_string();
    if !out.status.success() {
        return Err(other(format!(
            "avr_probe failed on {:?}: {}",
            case.name,
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    let f = fields(&line);
    let get = |k| number(&f, k).ok_or_else(|| other(format!("avr_probe said {line:?}")));
    Ok(Observed {
        samples: get("samples")?,
        motors_on: get("motors_on")?,
        red_on: get("red_on")?,
        line,
    })
}

/// Runs every case; prints one line each; true when all behave.
pub fn avr_test() -> Result<bool, Failure> {
    let art = avr_build()?;
    let probe = probe_binary(&art.dir)?;
    let mut all = true;
    for case in cases(&art)? {
        let seen = run_probe(&probe, &art, &case)?;
        let ok = match case.expect {
            Expect::Drives => seen.motors_on > 0,
            Expect::Refuses => seen.motors_on == 0 && seen.red_on > 0,
        };
        all &= ok;
        println!(
            "{} {:<38} expect {:<8} motors on in {:>5} of {} samples, red in {:>5}",
            if ok { "ok  " } else { "FAIL" },
            case.name,
            format!("{:?}", case.expect).to_lowercase(),
            seen.motors_on,
            seen.samples,
            seen.red_on,
        );
        if !ok {
            eprintln!("  probe: {}", seen.line);
        }
    }
    Ok(all)
}
