//! The real AVR firmware in the loop (feature `avr`): a robot of the Kilobot world runs the
//! `fitl` ELF of `robot-avr` (the robot's controller, int8 kernel and flash reads, driven
//! through `firmware::mailbox` instead of timers, motors and IR) in libsimavr, instruction by
//! instruction, as an [`ExternalFirmware`].
//!
//! Build the firmware with `cargo xtask avr-build`; it writes `target/robot/fitl.hex` (the
//! flash contents) and `fitl.elf` (read here only for the `FITL_MAILBOX` symbol).

use super::external::{ExternalFirmware, ExternalOutput};
use firmware::mailbox as mb;
use firmware::message::{KiloMessage, MESSAGE_LEN};
use firmware::ControllerConfig;
use object::{Object, ObjectSymbol};
use std::ffi::{c_char, c_int, CString};
use std::path::{Path, PathBuf};
use std::ptr::NonNull;

#[repr(C)]
struct AvrT {
    _opaque: [u8; 0],
}

extern "C" {
    fn fitl_create(frequency: u32) -> *mut AvrT;
    fn fitl_load_hex(avr: *mut AvrT, path: *const c_char) -> c_int;
    fn fitl_write_flash(avr: *mut AvrT, addr: u32, bytes: *const u8, len: u32) -> c_int;
    fn fitl_data(avr: *mut AvrT, len: *mut u32) -> *mut u8;
    fn fitl_run_until(avr: *mut AvrT, addr: u16, value: u8, max_cycles: u64) -> c_int;
    fn fitl_cycles(avr: *mut AvrT) -> u64;
    fn fitl_destroy(avr: *mut AvrT);
}

/// The Kilobot's clock.
const CPU_HZ: u32 = 8_000_000;
/// AVR ELF data addresses are offset by this (avr-gcc's convention).
const DATA_SPACE: u64 = 0x80_0000;
/// Longest a request may take: boot validates the image's CRC (about 3 M cycles); a
/// control step takes under 200 k.
const MAX_CYCLES: u64 = 20_000_000;

/// The firmware files.
#[derive(Debug, Clone)]
pub struct AvrFiles {
    /// Flash contents (Intel HEX).
    pub hex: PathBuf,
    /// The same build as ELF, for its symbols.
    pub elf: PathBuf,
}

impl AvrFiles {
    /// `target/robot/fitl.{hex,elf}` of this checkout (what `cargo xtask avr-build` writes).
    pub fn default_build() -> AvrFiles {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/robot");
        AvrFiles {
            hex: dir.join("fitl.hex"),
            elf: dir.join("fitl.elf"),
        }
    }
}

/// One simulated ATmega328P running the `fitl` firmware.
pub struct AvrFirmware {
    avr: NonNull<AvrT>,
    mailbox: u16,
    request: u8,
    boot_outgoing: KiloMessage,
    status: u8,
    name: String,
}

// SAFETY: the simulator instance is owned by this value alone and libsimavr keeps no
// thread-bound state for it; it moves between threads, it is never shared.
unsafe impl Send for AvrFirmware {}

impl Drop for AvrFirmware {
    fn drop(&mut self) {
        // SAFETY: created by fitl_create, destroyed once.
        unsafe { fitl_destroy(self.avr.as_ptr()) }
    }
}

fn mailbox_address(elf: &Path) -> Result<u16, String> {
    let bytes = std::fs::read(elf).map_err(|e| format!("{}: {e}", elf.display()))?;
    let file = object::File::parse(&*bytes).map_err(|e| format!("{}: {e}", elf.display()))?;
    let sym = file
        .symbols()
        .find(|s| s.name() == Ok("FITL_MAILBOX"))
        .ok_or_else(|| {
            format!(
                "{}: no FITL_MAILBOX symbol (not the fitl build?)",
                elf.display()
            )
        })?;
    let addr = sym.address().checked_sub(DATA_SPACE).unwrap_or(u64::MAX);
    u16::try_from(addr).map_err(|_| format!("FITL_MAILBOX at {:#x} is not in SRAM", sym.address()))
}

impl AvrFirmware {
    /// Loads the firmware and `policy` (at the policy region), boots it with `config` (use
    /// `World::robot_config` for the robot it replaces) and waits until it has validated the
    /// policy.
    pub fn boot(
        files: &AvrFiles,
        policy: &[u8],
        config: &ControllerConfig,
    ) -> Result<Self, String> {
        let mailbox = mailbox_address(&files.elf)?;
        // SAFETY: plain constructor; null on failure.
        let avr = NonNull::new(unsafe { fitl_create(CPU_HZ) })
            .ok_or("libsimavr has no atmega328p core")?;
        let mut fw = AvrFirmware {
            avr,
            mailbox,
            request: 0,
            boot_outgoing: KiloMessage([0; MESSAGE_LEN]),
            status: 0,
            name: format!("avr {} in simavr", files.hex.display()),
        };
        let hex =
            CString::new(files.hex.to_string_lossy().as_bytes()).map_err(|e| e.to_string())?;
        // SAFETY: valid instance and NUL-terminated path.
        match unsafe { fitl_load_hex(fw.avr.as_ptr(), hex.as_ptr()) } {
            0 => {}
            _ => {
                return Err(format!(
                    "{}: not a loadable Intel HEX file",
                    files.hex.display()
                ))
            }
        }
        let addr = policy_format::KILOBOT_POLICY_ADDR;
        if policy.len() > policy_format::KILOBOT_POLICY_CAPACITY as usize {
            return Err(format!(
                "policy of {} B does not fit the region",
                policy.len()
            ));
        }
        // SAFETY: valid instance; the slice outlives the call.
        unsafe { fitl_write_flash(fw.avr.as_ptr(), addr, policy.as_ptr(), policy.len() as u32) };
        fw.run_until(mb::MAGIC_AT, mb::MAGIC as u8)?;
        let config = mb::encode_config(config);
        fw.write(mb::CONFIG_AT, &config);
        fw.write(mb::STATE_AT, &[mb::STATE_CONFIGURED]);
        fw.run_until(mb::STATE_AT, mb::STATE_BOOTED)?;
        fw.status = fw.read(mb::STATUS_AT, 1)[0];
        fw.boot_outgoing = KiloMessage(fw.read_array(mb::OUTGOING_AT));
        Ok(fw)
    }

    /// 0 while the policy runs, else the fault's blink code.
    pub fn status(&self) -> u8 {
        self.status
    }

    /// CPU cycles simulated so far.
    pub fn cycles(&self) -> u64 {
        // SAFETY: valid instance.
        unsafe { fitl_cycles(self.avr.as_ptr()) }
    }

    fn mailbox(&mut self) -> &mut [u8] {
        let mut len = 0u32;
        // SAFETY: valid instance; the data space lives as long as it and is only touched here
        // between `avr_run` calls.
        let data = unsafe {
            std::slice::from_raw_parts_mut(fitl_data(self.avr.as_ptr(), &mut len), len as usize)
        };
        let at = self.mailbox as usize;
        &mut data[at..at + mb::MAILBOX_LEN]
    }

    fn read(&mut self, at: usize, n: usize) -> Vec<u8> {
        self.mailbox()[at..at + n].to_vec()
    }

    fn read_array<const N: usize>(&mut self, at: usize) -> [u8; N] {
        let mut b = [0u8; N];
        b.copy_from_slice(&self.mailbox()[at..at + N]);
        b
    }

    fn write(&mut self, at: usize, bytes: &[u8]) {
        self.mailbox()[at..at + bytes.len()].copy_from_slice(bytes);
    }

    fn run_until(&mut self, at: usize, value: u8) -> Result<(), String> {
        let addr = self.mailbox + at as u16;
        // SAFETY: valid instance.
        match unsafe { fitl_run_until(self.avr.as_ptr(), addr, value, MAX_CYCLES) } {
            0 => Ok(()),
            1 => Err(format!(
                "no answer within {MAX_CYCLES} cycles (mailbox byte {at})"
            )),
            _ => Err("the simulated CPU stopped or crashed".into()),
        }
    }

    /// One request: up to `RX_SLOTS` receptions, optionally a main-loop pass.
    fn request(&mut self, now: u32, rx: &[(KiloMessage, u16)], tick: bool) -> Result<u32, String> {
        self.write(mb::NOW_AT, &now.to_le_bytes());
        self.write(mb::COMMAND_AT, &[if tick { mb::COMMAND_TICK } else { 0 }]);
        self.write(mb::RX_COUNT_AT, &[rx.len() as u8]);
        for (i, (msg, d)) in rx.iter().enumerate() {
            let at = mb::RX_AT + i * mb::RX_SLOT_LEN;
            self.write(at, &msg.0);
            self.write(at + MESSAGE_LEN, &d.to_le_bytes());
        }
        self.request = self.request.wrapping_add(1);
        self.write(mb::REQUEST_AT, &[self.request]);
        self.run_until(mb::DONE_AT, self.request)?;
        Ok(self.read(mb::ACCEPTED_AT, 1)[0] as u32)
    }
}

impl ExternalFirmware for AvrFirmware {
    fn describe(&self) -> String {
        self.name.clone()
    }

    fn boot_outgoing(&self) -> KiloMessage {
        self.boot_outgoing
    }

    fn pass(
        &mut self,
        now: u32,
        received: &[(KiloMessage, u16)],
    ) -> Result<ExternalOutput, String> {
        let mut accepted = 0u32;
        let chunks: Vec<&[(KiloMessage, u16)]> = if received.is_empty() {
            vec![&[]]
        } else {
            received.chunks(mb::RX_SLOTS).collect()
        };
        let last = chunks.len() - 1;
        for (k, chunk) in chunks.into_iter().enumerate() {
            let bits = self.request(now, chunk, k == last)?;
            accepted |= bits.checked_shl((k * mb::RX_SLOTS) as u32).unwrap_or(0);
        }
        let [left, right, led] = self.read_array::<3>(mb::OUTPUT_AT);
        Ok(ExternalOutput {
            left,
            right,
            led,
            outgoing: KiloMessage(self.read_array(mb::OUTGOING_AT)),
            accepted,
        })
    }
}

/// Totals of an evaluation with AVR robots (what `sim-harness run --avr-robots` reports).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct AvrSummary {
    /// Robot indices run on simulated AVRs.
    pub robots: Vec<usize>,
    /// Episodes run.
    pub episodes: usize,
    /// Main-loop passes run on the simulated chips.
    pub passes: u64,
    /// Receptions fed to them.
    pub receptions: u64,
    /// Outputs that differed from the host firmware (0: bit for bit).
    pub mismatch_count: u64,
    /// The first differences, as text.
    pub mismatches: Vec<String>,
    /// The first error (a chip that failed to boot or stopped answering).
    pub error: Option<String>,
}

/// Puts chosen robots of every episode's world on simulated AVRs (use from an
/// `EpisodeObserver`: [`attach`](Self::attach) in `start`, [`observe`](Self::observe) in
/// `tick`).
pub struct AvrInTheLoop {
    files: AvrFiles,
    policy: Vec<u8>,
    robots: Vec<usize>,
    summary: AvrSummary,
    episode: super::external::ExternalStats,
}

impl AvrInTheLoop {
    /// Robots `robots` of each world run `files` with `policy` flashed.
    pub fn new(files: AvrFiles, policy: &[u8], robots: Vec<usize>) -> Self {
        AvrInTheLoop {
            files,
            policy: policy.to_vec(),
            summary: AvrSummary {
                robots: robots.clone(),
                ..AvrSummary::default()
            },
            robots,
            episode: Default::default(),
        }
    }

    fn close_episode(&mut self) {
        let e = std::mem::take(&mut self.episode);
        let s = &mut self.summary;
        s.passes += e.passes;
        s.receptions += e.receptions;
        s.mismatch_count += e.mismatch_count;
        for m in e
            .mismatches
            .iter()
            .take(16usize.saturating_sub(s.mismatches.len()))
        {
            s.mismatches.push(format!(
                "robot {} tick {}: {} host {} avr {}",
                m.robot, m.tick, m.field, m.host, m.external
            ));
        }
        if s.error.is_none() {
            s.error = e.error;
        }
    }

    /// Boots the chips for a new episode's world.
    pub fn attach(&mut self, world: &mut super::World) {
        self.close_episode();
        self.summary.episodes += 1;
        for &r in &self.robots {
            let Some(cfg) = world.robot_config(r) else {
                self.summary.error.get_or_insert(format!(
                    "no robot {r} in a world of {}",
                    world.robots().len()
                ));
                continue;
            };
            let booted = AvrFirmware::boot(&self.files, &self.policy, &cfg)
                .and_then(|avr| world.attach_external(r, Box::new(avr)));
            if let Err(e) = booted {
                self.summary.error.get_or_insert(format!("robot {r}: {e}"));
            }
        }
    }

    /// Records the world's external counters (call after each tick).
    pub fn observe(&mut self, world: &super::World) {
        self.episode.clone_from(world.external_stats());
    }

    /// The totals so far (the current episode included).
    pub fn summary(&mut self) -> AvrSummary {
        self.close_episode();
        self.summary.clone()
    }
}
