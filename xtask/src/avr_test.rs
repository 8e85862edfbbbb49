//! `avr-test`: the robot firmware, built once, runs in libsimavr with each policy image a user
//! might flash, and its outputs are checked: a good image drives the motors; a missing,
//! corrupted, wrong-version or too-large image leaves them off and blinks the red LED.
//!
//! The probe (`c/avr_probe.c`) loads the firmware's Intel HEX exactly as it is flashed, writes
//! the image into the policy region, runs three simulated seconds and samples the motor PWM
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

/// One policy-region content.
enum Region {
    Image(Vec<u8>),
    Erased,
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

fn cases() -> Result<Vec<Case>, Failure> {
    let graph = default_policy_image(TaskKind::Graph)?;
    let localization = default_policy_image(TaskKind::Localization)?;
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
    match &case.region {
        Region::Image(bytes) => {
            let file = art.dir.join("avr-test-image.kpol");
            std::fs::write(&file, bytes).map_err(|e| other(format!("{}: {e}", file.display())))?;
            cmd.arg("--kpol").arg(file);
        }
        Region::Erased => {
            cmd.arg("--erase-region");
        }
    }
    let out = cmd
        .arg(&art.robot_hex)
        .output()
        .map_err(|e| other(format!("avr_probe: {e}")))?;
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
    for case in cases()? {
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
