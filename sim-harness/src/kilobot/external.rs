//! Robots whose firmware runs outside the harness process model: the real AVR binary in
//! libsimavr (`super::avr`, feature `avr`), or any [`ExternalFirmware`].
//!
//! An external robot keeps its host firmware instance as a shadow. Both see the same inputs
//! (every reception, every main-loop pass at the same kilo_tick); the external one's outputs
//! drive the robot's body and radio, and every output is compared with the shadow's. A
//! difference is a [`Mismatch`]: the firmware on the chip does not compute what the host
//! firmware computes. The shadow also answers state queries (control steps, localized).

use firmware::message::KiloMessage;
use firmware::{Led, MotorCommand};

/// What an external firmware produced in one pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExternalOutput {
    /// Left motor duty.
    pub left: u8,
    /// Right motor duty.
    pub right: u8,
    /// Packed LED colour (kilolib's `RGB`).
    pub led: u8,
    /// The message it broadcasts.
    pub outgoing: KiloMessage,
    /// Bit i: reception i of the pass was accepted.
    pub accepted: u32,
}

/// A firmware the world drives through its inputs and outputs only.
pub trait ExternalFirmware: Send {
    /// A short description for reports ("avr fitl.hex in simavr").
    fn describe(&self) -> String;
    /// The message it broadcasts after boot.
    fn boot_outgoing(&self) -> KiloMessage;
    /// Feeds `received` (message, distance mm) in order, then runs one main-loop pass at
    /// `now` kilo_ticks.
    fn pass(&mut self, now: u32, received: &[(KiloMessage, u16)])
        -> Result<ExternalOutput, String>;
}

/// One output where the external firmware and its host shadow differed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mismatch {
    /// Robot index.
    pub robot: usize,
    /// kilo_tick.
    pub tick: u32,
    /// Which output.
    pub field: &'static str,
    /// The host firmware's value.
    pub host: String,
    /// The external firmware's value.
    pub external: String,
}

/// How the external robots of a world did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ExternalStats {
    /// Robots running externally.
    pub robots: Vec<usize>,
    /// Passes run on external firmware.
    pub passes: u64,
    /// Receptions fed to external firmware.
    pub receptions: u64,
    /// Outputs that differed from the host shadow.
    pub mismatch_count: u64,
    /// The first few mismatches.
    pub mismatches: Vec<Mismatch>,
    /// The first error an external firmware reported (it is then driven by its shadow).
    pub error: Option<String>,
}

/// Mismatches kept in full.
const KEPT_MISMATCHES: usize = 16;

/// The external slots of a world.
#[derive(Default)]
pub(crate) struct Externals {
    slots: Vec<Option<Box<dyn ExternalFirmware>>>,
    pending: Vec<Vec<(KiloMessage, u16, bool)>>,
    stats: ExternalStats,
}

impl Externals {
    pub(crate) fn new(robots: usize) -> Self {
        Externals {
            slots: (0..robots).map(|_| None).collect(),
            pending: vec![Vec::new(); robots],
            stats: ExternalStats::default(),
        }
    }

    pub(crate) fn attach(
        &mut self,
        robot: usize,
        ext: Box<dyn ExternalFirmware>,
        host_outgoing: KiloMessage,
    ) -> Result<(), String> {
        let slot = self
            .slots
            .get_mut(robot)
            .ok_or_else(|| format!("no robot {robot}"))?;
        if ext.boot_outgoing() != host_outgoing {
            return Err(format!(
                "{} booted with message {:?}, the host firmware with {:?}",
                ext.describe(),
                ext.boot_outgoing().0,
                host_outgoing.0
            ));
        }
        *slot = Some(ext);
        self.stats.robots.push(robot);
        self.stats.robots.sort_unstable();
        Ok(())
    }

    pub(crate) fn stats(&self) -> &ExternalStats {
        &self.stats
    }

    /// Notes a reception the host shadow of `robot` handled (`accepted` by it).
    pub(crate) fn record_rx(&mut self, robot: usize, msg: KiloMessage, d: u16, accepted: bool) {
        if matches!(self.slots.get(robot), Some(Some(_))) {
            self.pending[robot].push((msg, d, accepted));
        }
    }

    fn mismatch(
        &mut self,
        robot: usize,
        tick: u32,
        field: &'static str,
        host: String,
        ext: String,
    ) {
        self.stats.mismatch_count += 1;
        if self.stats.mismatches.len() < KEPT_MISMATCHES {
            self.stats.mismatches.push(Mismatch {
                robot,
                tick,
                field,
                host,
                external: ext,
            });
        }
    }

    /// Runs `robot`'s external pass (if it has one), compares it with the host shadow's
    /// `command` and `outgoing`, and returns the outputs that drive the robot.
    pub(crate) fn pass(
        &mut self,
        robot: usize,
        now: u32,
        command: &MotorCommand,
        outgoing: &KiloMessage,
    ) -> Option<(MotorCommand, KiloMessage)> {
        let ext = self.slots.get_mut(robot)?.as_mut()?;
        let pending = core::mem::take(&mut self.pending[robot]);
        let received: Vec<(KiloMessage, u16)> = pending.iter().map(|&(m, d, _)| (m, d)).collect();
        let out = match ext.pass(now, &received) {
            Ok(out) => out,
            Err(e) => {
                let msg = format!("robot {robot} ({}): {e}", ext.describe());
                self.slots[robot] = None;
                self.stats.error.get_or_insert(msg);
                return None;
            }
        };
        self.stats.passes += 1;
        self.stats.receptions += received.len() as u64;
        let host_accepted = pending
            .iter()
            .enumerate()
            .fold(0u32, |acc, (i, &(_, _, a))| {
                acc | (a as u32).checked_shl(i as u32).unwrap_or(0)
            });
        let host = (command.left, command.right, command.led.packed());
        if host != (out.left, out.right, out.led) {
            let (h, e) = (
                format!("{host:?}"),
                format!("{:?}", (out.left, out.right, out.led)),
            );
            self.mismatch(robot, now, "motors and led", h, e);
        }
        if *outgoing != out.outgoing {
            let (h, e) = (format!("{:?}", outgoing.0), format!("{:?}", out.outgoing.0));
            self.mismatch(robot, now, "outgoing message", h, e);
        }
        if host_accepted != out.accepted {
            let (h, e) = (
                format!("{host_accepted:#b}"),
                format!("{:#b}", out.accepted),
            );
            self.mismatch(robot, now, "accepted receptions", h, e);
        }
        let led = Led {
            r: out.led & 3,
            g: out.led >> 2 & 3,
            b: out.led >> 4 & 3,
        };
        let cmd = MotorCommand {
            left: out.left,
            right: out.right,
            led,
        };
        Some((cmd, out.outgoing))
    }
}
