//! The kilolib example (`robot-avr/kilopolicy/example/policy_bot.c`) linked with
//! `libkilopolicy.a`, a default-size policy compiled in, and the kilolib link-test stand-in:
//! proof that a kilolib user's bot compiles, links and fits beside kilolib.

use crate::artifacts::{kilopolicy_dir, Artifacts, KILOPOLICY_LINK_FLAGS};
use crate::{other, simavr, sizes, Failure};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The linked example.
pub struct Example {
    /// Its ELF.
    pub elf: PathBuf,
    /// text + data.
    pub flash: u64,
    /// data + bss.
    pub ram_static: u64,
    /// text + data of the variant that reads the policy region (`-DKP_POLICY_IN_REGION`):
    /// with kilolib it must end below the region at 0x4800.
    pub region_variant_flash: u64,
}

/// Writes `policy.h` (the default test policy) into `target/robot/kilolib-example/`.
fn policy_header_dir(art: &Artifacts) -> Result<PathBuf, Failure> {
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

/// Compiles and links C `sources` with the library into `elf`.
fn link_c(
    art: &Artifacts,
    sources: &[PathBuf],
    includes: &[PathBuf],
    defines: &[&str],
    elf: &Path,
) -> Result<(), Failure> {
    let out = Command::new("avr-gcc")
        .args([
            "-mmcu=atmega328p",
            "-Os",
            "-DF_CPU=8000000",
            "-Wall",
            "-Werror",
        ])
        .args(defines)
        .args(includes.iter().map(|i| format!("-I{}", i.display())))
        .args(sources)
        // libgcc's and avr-libc's small routines before the Rust library's generic ones.
        .args(KILOPOLICY_LINK_FLAGS)
        .arg(&art.kilopolicy_lib)
        .args(["-Wl,--gc-sections", "-o"])
        .arg(elf)
        .output()
        .map_err(|e| other(format!("avr-gcc: {e}")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(other(format!(
            "linking {} failed:\n{}",
            elf.display(),
            String::from_utf8_lossy(&out.stderr)
        )))
    }
}

/// Links the example against the kilolib stand-in and measures it.
pub fn link_example(art: &Artifacts) -> Result<Example, Failure> {
    let dir = policy_header_dir(art)?;
    let src = kilopolicy_dir();
    let elf = dir.join("policy_bot.elf");
    let sources = [
        src.join("example/policy_bot.c"),
        src.join("standin/kilolib_standin.c"),
    ];
    let includes = [src.join("standin"), src.join("include"), dir.clone()];
    link_c(art, &sources, &includes, &[], &elf)?;
    let region_elf = dir.join("policy_bot_region.elf");
    link_c(
        art,
        &sources,
        &includes,
        &["-DKP_POLICY_IN_REGION"],
        &region_elf,
    )?;
    let (text, data, bss) = sizes(&elf)?;
    let (rt, rd, _) = sizes(&region_elf)?;
    Ok(Example {
        elf,
        flash: text + data,
        ram_static: data + bss,
        region_variant_flash: rt + rd,
    })
}

/// Links `test/abi_test.c` (the C ABI's behaviour, checked on the simulated chip) and runs it
/// in simavr; returns its `key=value` output, which ends with `abi_test=PASS` or `FAIL`.
pub fn run_abi_test(art: &Artifacts) -> Result<String, Failure> {
    let dir = policy_header_dir(art)?;
    let src = kilopolicy_dir();
    let elf = dir.join("abi_test.elf");
    link_c(
        art,
        &[src.join("test/abi_test.c")],
        &[src.join("include"), dir],
        &[],
        &elf,
    )?;
    simavr(&elf)
}
