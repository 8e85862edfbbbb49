//! `bench --avr-robots N` (feature `avr`): robots `0..N` run the real AVR firmware in
//! simavr; each chip is wrapped to count the cycles simavr simulated and the wall time spent
//! (and CPU time) spent inside it, so the bench reports simavr's speed in cycles per second
//! and, divided by the Kilobot's 8 MHz, how many chips it runs at real time on one core.

use super::{BenchArgs, Failure, SharedImage, World};
use firmware::message::KiloMessage;
use sim_harness::kilobot::avr::{AvrFiles, AvrFirmware};
use sim_harness::kilobot::{ExternalFirmware, ExternalOutput};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// The ATmega328P's clock on a Kilobot.
const CHIP_HZ: f64 = 8_000_000.0;

/// Cycles and nanoseconds spent in simavr by every wrapped chip.
#[derive(Default)]
pub(super) struct Chips {
    cycles: AtomicU64,
    nanos: AtomicU64,
    cpu_nanos: AtomicU64,
    robots: usize,
}

struct Timed {
    chip: AvrFirmware,
    totals: Arc<Chips>,
}

impl ExternalFirmware for Timed {
    fn describe(&self) -> String {
        self.chip.describe()
    }
    fn boot_outgoing(&self) -> KiloMessage {
        self.chip.boot_outgoing()
    }
    fn pass(
        &mut self,
        now: u32,
        received: &[(KiloMessage, u16)],
    ) -> Result<ExternalOutput, String> {
        let (before, started, cpu) = (self.chip.cycles(), Instant::now(), thread_cpu_nanos());
        let out = self.chip.pass(now, received);
        let nanos = started.elapsed().as_nanos() as u64;
        self.totals.nanos.fetch_add(nanos, Ordering::Relaxed);
        let cpu = thread_cpu_nanos().saturating_sub(cpu);
        self.totals.cpu_nanos.fetch_add(cpu, Ordering::Relaxed);
        let cycles = self.chip.cycles().saturating_sub(before);
        self.totals.cycles.fetch_add(cycles, Ordering::Relaxed);
        out
    }
}

/// CPU time of the calling thread, nanoseconds (0 where unknown): simavr's speed on a core,
/// whatever else the machine is running.
fn thread_cpu_nanos() -> u64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid out-pointer for the duration of the call.
    if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) } == 0 {
        t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
    } else {
        0
    }
}

pub(super) fn attach(
    args: &BenchArgs,
    image: &SharedImage,
    world: &mut World,
) -> Result<Option<Arc<Chips>>, Failure> {
    if args.avr_robots == 0 {
        return Ok(None);
    }
    if args.avr_robots > world.robots().len() {
        return Err(Failure(
            2,
            format!(
                "--avr-robots {} exceeds the {} robots",
                args.avr_robots,
                world.robots().len()
            ),
        ));
    }
    let files = AvrFiles::default_build();
    let totals = Arc::new(Chips {
        robots: args.avr_robots,
        ..Chips::default()
    });
    for r in 0..args.avr_robots {
        let config = world
            .robot_config(r)
            .ok_or_else(|| Failure(2, format!("no robot {r}")))?;
        let chip = AvrFirmware::boot(&files, image.bytes(), &config)
            .map_err(|e| Failure(2, format!("{}: {e}", files.hex.display())))?;
        let timed = Timed {
            chip,
            totals: totals.clone(),
        };
        world
            .attach_external(r, Box::new(timed))
            .map_err(|e| Failure(2, format!("--avr-robots: robot {r}: {e}")))?;
    }
    Ok(Some(totals))
}

pub(super) fn report(
    chips: Option<Arc<Chips>>,
    wall_s: f64,
    world: &World,
) -> Result<Option<serde_json::Value>, Failure> {
    let Some(chips) = chips else {
        return Ok(None);
    };
    let stats = world.external_stats();
    if stats.mismatch_count > 0 || stats.error.is_some() {
        return Err(Failure(
            1,
            format!(
                "AVR firmware differs from the host firmware ({} mismatches{})",
                stats.mismatch_count,
                stats
                    .error
                    .as_deref()
                    .map(|e| format!(", {e}"))
                    .unwrap_or_default()
            ),
        ));
    }
    let cycles = chips.cycles.load(Ordering::Relaxed) as f64;
    let in_simavr_s = chips.nanos.load(Ordering::Relaxed) as f64 * 1e-9;
    let cycles_per_s = cycles / in_simavr_s.max(1e-12);
    let cpu_s = chips.cpu_nanos.load(Ordering::Relaxed) as f64 * 1e-9;
    let cycles_per_cpu_s = cycles / cpu_s.max(1e-12);
    let simulated_s = world.now() as f64 / sim_harness::kilobot::TICKS_PER_SECOND;
    Ok(Some(serde_json::json!({
        "robots": chips.robots,
        "cycles": cycles,
        "simavr_s": in_simavr_s,
        "simavr_cpu_s": cpu_s,
        "simavr_cycles_per_s": cycles_per_s,
        "simavr_cycles_per_cpu_s": cycles_per_cpu_s,
        "chips_at_real_time": cycles_per_s / CHIP_HZ,
        "chips_at_real_time_per_core": cycles_per_cpu_s / CHIP_HZ,
        "busy_fraction": cycles / (chips.robots as f64 * simulated_s * CHIP_HZ),
        "world_real_time_factor": simulated_s / wall_s,
        "mismatches": stats.mismatch_count,
    })))
}
