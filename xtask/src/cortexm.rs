//! `cargo xtask cortexm-report [--json]`: the Cortex-M0 robot target (`robot-cortexm/`,
//! `thumbv6m-none-eabi`, stable toolchain) built in release with and without the `defmt`
//! feature, and its flash and static RAM read from the ELFs (compare `avr-report`'s
//! `flash_bytes`, `code_bytes` and `ram_static_bytes`).
//!
//! Sizes come from the ELF section headers (parsed with `object`, no external tools), counted
//! as `size`'s Berkeley format does: allocated sections only; NOBITS ones are bss, writable
//! ones data, the rest text. `flash = text + data` (data's initial values live in flash) and
//! `ram_static = data + bss` (bss includes cortex-m-rt's `.uninit`, where defmt-rtt keeps its
//! buffer). The ELF carries the built-in policy image in flash; `policy_bytes` is the size of
//! its symbol and `code_bytes = flash - policy_bytes`.
//!
//! Budgets (`Ok(false)`, with the reasons on stderr, when one is broken), for both variants:
//! - `flash` ≤ 65536: the modelled part's (STM32F051x8) whole flash; no bootloader modelled;
//! - `ram_static` ≤ 6144: its 8 KB SRAM less 2 KB kept for the stack (the AVR runs the same
//!   control step in what its 1 KB budget leaves after ~700 B of statics; 2 KB leaves a
//!   32-bit core's wider frames several times that);
//! - no symbol containing "panic" in the build without defmt (as on the AVR). The defmt build
//!   links defmt-rtt's reentrancy guards, which are panics by design; they are counted only.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Bytes of flash either variant may use.
pub const FLASH_BUDGET: u64 = 64 * 1024;
/// Bytes of static RAM either variant may use (8 KB less a 2 KB stack reserve).
pub const RAM_BUDGET: u64 = 6 * 1024;
const TARGET: &str = "thumbv6m-none-eabi";

/// Builds both variants, prints the figures (a table, or one JSON object with `json`) and
/// says whether they are within the budgets.
pub fn cortexm_report(json: bool) -> Result<bool, String> {
    let dir = crate::root().join("robot-cortexm");
    check_target(&dir)?;
    let plain = build(&dir, false)?;
    let defmt = build(&dir, true)?;
    let (p, d) = (measure(&plain)?, measure(&defmt)?);

    let mut broken = Vec::new();
    for (name, m) in [("", &p), (" (defmt)", &d)] {
        if m.sizes.flash() > FLASH_BUDGET {
            broken.push(format!(
                "flash{name} {} B > {FLASH_BUDGET} B",
                m.sizes.flash()
            ));
        }
        if m.sizes.ram_static() > RAM_BUDGET {
            broken.push(format!(
                "static RAM{name} {} B > {RAM_BUDGET} B",
                m.sizes.ram_static()
            ));
        }
    }
    if p.panics > 0 {
        broken.push(format!("{} panic symbols linked", p.panics));
    }
    let ok = broken.is_empty();
    let report = json!({
        "target": TARGET,
        "flash_bytes": p.sizes.flash(),
        "ram_static_bytes": p.sizes.ram_static(),
        "flash_bytes_defmt": d.sizes.flash(),
        "ram_static_bytes_defmt": d.sizes.ram_static(),
        "panic_symbols": p.panics,
        "panic_symbols_defmt": d.panics,
        "code_bytes": p.sizes.flash().saturating_sub(p.policy),
        "code_bytes_defmt": d.sizes.flash().saturating_sub(d.policy),
        "policy_bytes": p.policy,
        "flash_budget": FLASH_BUDGET,
        "ram_static_budget": RAM_BUDGET,
        "elf": plain.display().to_string(),
        "elf_defmt": defmt.display().to_string(),
        "budgets_ok": ok,
        "budget_failures": broken,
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

/// The stable toolchain `robot-cortexm/rust-toolchain.toml` selects must have the target.
fn check_target(dir: &Path) -> Result<(), String> {
    let libdir = std::process::Command::new("rustc")
        .current_dir(dir)
        .env_remove("RUSTUP_TOOLCHAIN")
        .args(["--print", "target-libdir", "--target", TARGET])
        .output()
        .map_err(|e| format!("cannot run rustc in {}: {e}", dir.display()))?;
    let libdir = String::from_utf8_lossy(&libdir.stdout).trim().to_string();
    if !libdir.is_empty() && Path::new(&libdir).is_dir() {
        Ok(())
    } else {
        Err(format!(
            "the {TARGET} standard library is not installed for robot-cortexm's toolchain: \
             run `rustup target add {TARGET}` (looked in {libdir:?})"
        ))
    }
}

/// `cargo build --release` in `robot-cortexm/` (the defmt variant in its own target dir, so
/// both stay cached) and the path of the robot ELF.
fn build(dir: &Path, defmt: bool) -> Result<PathBuf, String> {
    let target_dir = if defmt {
        dir.join("target/defmt")
    } else {
        dir.join("target")
    };
    let mut cmd = crate::robot_cargo(dir);
    cmd.args(["build", "--release", "--target-dir"])
        .arg(&target_dir);
    if defmt {
        cmd.args(["--features", "defmt"]);
    }
    let status = cmd
        .status()
        .map_err(|e| format!("cannot run cargo in {}: {e}", dir.display()))?;
    if !status.success() {
        let variant = if defmt { " --features defmt" } else { "" };
        return Err(format!(
            "robot-cortexm build{variant} failed (see cargo's output above)"
        ));
    }
    Ok(target_dir.join(TARGET).join("release/robot"))
}

struct Measured {
    sizes: Sizes,
    panics: usize,
    /// Size of the built-in image's symbol (`robot_cortexm::IMAGE`).
    policy: u64,
}

fn measure(elf: &Path) -> Result<Measured, String> {
    let bytes = std::fs::read(elf).map_err(|e| format!("{}: {e}", elf.display()))?;
    let sizes = berkeley(&bytes).map_err(|e| format!("{}: {e}", elf.display()))?;
    let (panics, policy) = symbols(&bytes).map_err(|e| format!("{}: {e}", elf.display()))?;
    Ok(Measured {
        sizes,
        panics,
        policy,
    })
}

/// Berkeley-format section totals, as `size` prints them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sizes {
    /// Allocated, read-only, with contents (vectors, code, constants).
    pub text: u64,
    /// Allocated, writable, with contents (initial values in flash, copied to RAM).
    pub data: u64,
    /// Allocated without contents (zeroed or uninitialised RAM).
    pub bss: u64,
}

impl Sizes {
    /// Bytes the image occupies in flash.
    pub fn flash(&self) -> u64 {
        self.text + self.data
    }
    /// Bytes of RAM taken before the stack.
    pub fn ram_static(&self) -> u64 {
        self.data + self.bss
    }
}

/// Reads the section headers of a 32- or 64-bit ELF of either byte order.
pub fn berkeley(bytes: &[u8]) -> Result<Sizes, String> {
    use object::read::elf::{ElfFile32, ElfFile64};
    match ElfFile32::<object::Endianness>::parse(bytes) {
        Ok(f) => Ok(sum_sections(f.elf_section_table().iter(), f.endian())),
        Err(_) => ElfFile64::<object::Endianness>::parse(bytes)
            .map(|f| sum_sections(f.elf_section_table().iter(), f.endian()))
            .map_err(|e| format!("not an ELF file: {e}")),
    }
}

fn sum_sections<'a, S: object::read::elf::SectionHeader + 'a>(
    headers: impl Iterator<Item = &'a S>,
    endian: S::Endian,
) -> Sizes {
    use object::elf::{SHF_ALLOC, SHF_WRITE, SHT_NOBITS};
    let mut s = Sizes::default();
    for h in headers {
        let flags: u64 = h.sh_flags(endian).into();
        let size: u64 = h.sh_size(endian).into();
        if flags & u64::from(SHF_ALLOC) == 0 {
            continue;
        }
        if h.sh_type(endian) == SHT_NOBITS {
            s.bss += size;
        } else if flags & u64::from(SHF_WRITE) != 0 {
            s.data += size;
        } else {
            s.text += size;
        }
    }
    s
}

/// The number of symbols whose name contains "panic" (mangled Rust names contain the plain
/// ones) and the size of the policy image's symbol.
fn symbols(bytes: &[u8]) -> Result<(usize, u64), String> {
    use object::{Object, ObjectSymbol};
    let file = object::File::parse(bytes).map_err(|e| format!("not an object file: {e}"))?;
    let (mut panics, mut policy) = (0, 0);
    for s in file.symbols() {
        let name = s.name().unwrap_or("");
        if name.to_ascii_lowercase().contains("panic") {
            panics += 1;
        }
        if name.contains("robot_cortexm5IMAGE") {
            policy = s.size();
        }
    }
    Ok((panics, policy))
}

fn print_table(report: &Value) {
    let show = |key: &str| match &report[key] {
        Value::Null => "-".to_string(),
        v => v.to_string(),
    };
    println!("{:<18} {:>10} {:>10}", TARGET, "", "+ defmt");
    for (key, note) in [
        ("flash_bytes", format!("budget {FLASH_BUDGET}")),
        ("code_bytes", "flash less the policy image".to_string()),
        ("ram_static_bytes", format!("budget {RAM_BUDGET}")),
        ("panic_symbols", "none allowed without defmt".to_string()),
    ] {
        let defmt = format!("{key}_defmt");
        println!("{key:<18} {:>10} {:>10}   {note}", show(key), show(&defmt));
    }
    println!("{:<18} {:>10}", "policy_bytes", show("policy_bytes"));
    println!("{:<18} {:>10}", "budgets_ok", show("budgets_ok"));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A little-endian ELF32 with the given (name, type, flags, size) sections after the null
    /// one and a trailing `.shstrtab`; contents are zeros.
    fn tiny_elf(sections: &[(&str, u32, u32, u32)]) -> Vec<u8> {
        let mut names = vec![0u8];
        let mut name_at = Vec::new();
        for (n, ..) in sections.iter().chain([&(".shstrtab", 3, 0, 0)]) {
            name_at.push(names.len() as u32);
            names.extend_from_slice(n.as_bytes());
            names.push(0);
        }
        let mut body = Vec::new();
        let mut headers = vec![[0u32; 10]];
        for (i, &(_, ty, flags, size)) in sections.iter().enumerate() {
            let offset = 52 + body.len() as u32;
            if ty != object::elf::SHT_NOBITS {
                body.resize(body.len() + size as usize, 0);
            }
            headers.push([name_at[i], ty, flags, 0, offset, size, 0, 0, 4, 0]);
        }
        let strtab_at = 52 + body.len() as u32;
        body.extend_from_slice(&names);
        headers.push([
            name_at[sections.len()],
            object::elf::SHT_STRTAB,
            0,
            0,
            strtab_at,
            names.len() as u32,
            0,
            0,
            1,
            0,
        ]);
        while body.len() % 4 != 0 {
            body.push(0);
        }
        let shoff = 52 + body.len() as u32;
        let mut elf = vec![0x7F, b'E', b'L', b'F', 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0];
        elf.extend_from_slice(&2u16.to_le_bytes()); // ET_EXEC
        elf.extend_from_slice(&40u16.to_le_bytes()); // EM_ARM
        elf.extend_from_slice(&1u32.to_le_bytes());
        elf.extend_from_slice(&0u32.to_le_bytes()); // entry
        elf.extend_from_slice(&0u32.to_le_bytes()); // phoff
        elf.extend_from_slice(&shoff.to_le_bytes());
        elf.extend_from_slice(&0u32.to_le_bytes()); // flags
        for half in [
            52u16,
            32,
            0,
            40,
            headers.len() as u16,
            sections.len() as u16 + 1,
        ] {
            elf.extend_from_slice(&half.to_le_bytes());
        }
        elf.extend_from_slice(&body);
        for h in headers {
            for w in h {
                elf.extend_from_slice(&w.to_le_bytes());
            }
        }
        elf
    }

    #[test]
    fn berkeley_counts_as_size_does() {
        use object::elf::{SHF_ALLOC, SHF_EXECINSTR, SHF_WRITE, SHT_NOBITS, SHT_PROGBITS};
        let (a, w, x) = (SHF_ALLOC, SHF_WRITE, SHF_EXECINSTR);
        let elf = tiny_elf(&[
            (".vector_table", SHT_PROGBITS, a, 192),
            (".text", SHT_PROGBITS, a | x, 1000),
            (".rodata", SHT_PROGBITS, a, 300),
            (".data", SHT_PROGBITS, a | w, 56),
            (".bss", SHT_NOBITS, a | w, 640),
            (".uninit", SHT_NOBITS, a | w, 1024),
            (".defmt", SHT_PROGBITS, 0, 11),
            (".comment", SHT_PROGBITS, 0, 20),
        ]);
        let s = berkeley(&elf).expect("parses");
        assert_eq!(
            s,
            Sizes {
                text: 1492,
                data: 56,
                bss: 1664
            }
        );
        assert_eq!((s.flash(), s.ram_static()), (1548, 1720));
        assert!(berkeley(b"not an elf").is_err());
    }
}
