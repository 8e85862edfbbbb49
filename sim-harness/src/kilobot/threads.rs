//! Threads and timing for the Kilobot world: the robots' firmware passes and motor steps on
//! a thread pool (each robot's step touches only that robot, so any thread count gives the
//! same bits), and wall-time counters per part of a tick for `sim-harness bench`.

use super::world::World;
use std::sync::Arc;
use std::time::Instant;

/// Wall time a world spent in each part of its ticks, seconds (see
/// [`World::measure_step_times`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct StepTimes {
    /// The robots' firmware main-loop passes (with their message handlers' bookkeeping).
    pub firmware_s: f64,
    /// The IR channel: contention, receptions, handing messages to the firmware.
    pub channel_s: f64,
    /// Motion, collisions, contacts, ground truth and the neighbour index.
    pub physics_s: f64,
}

impl World {
    /// Whether every robot runs the host firmware as it ships (no external robot, no float
    /// actor): then robots are independent within a pass and may run on threads.
    pub(super) fn runs_plain_firmware(&self) -> bool {
        self.stand_in.is_none() && self.externals.stats().robots.is_empty()
    }

    pub(super) fn add_times(
        &mut self,
        started: Option<Instant>,
        mid: Option<Instant>,
        firmware: bool,
    ) {
        let (Some(t), Some(started), Some(mid)) = (self.step_times.as_mut(), started, mid) else {
            return;
        };
        let end = Instant::now();
        if firmware {
            t.channel_s += (mid - started).as_secs_f64();
            t.firmware_s += (end - mid).as_secs_f64();
        } else {
            t.physics_s += (end - started).as_secs_f64();
        }
    }

    /// Runs the firmware and motor steps on `threads` threads (1: on the caller's thread).
    /// Each robot's step reads and writes only that robot, so the results are the same for
    /// any thread count.
    pub fn set_threads(&mut self, threads: usize) -> Result<(), String> {
        self.pool = match threads {
            0 => return Err("at least one thread is needed".into()),
            1 => None,
            n => Some(Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map_err(|e| format!("cannot start {n} threads: {e}"))?,
            )),
        };
        Ok(())
    }

    /// Starts (or stops, clearing them) the wall-time counters of [`step_times`](Self::step_times).
    pub fn measure_step_times(&mut self, on: bool) {
        self.step_times = on.then(StepTimes::default);
    }

    /// Wall time spent per part of the ticks since [`measure_step_times`](Self::measure_step_times).
    pub fn step_times(&self) -> Option<StepTimes> {
        self.step_times
    }

    /// Times the neighbour index was rebuilt so far (it is rebuilt when a body drifted half
    /// its skin since the last build).
    pub fn neighbor_builds(&self) -> u64 {
        self.neighbors.builds()
    }
}
