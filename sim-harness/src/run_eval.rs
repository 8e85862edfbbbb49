//! `run` and `check`'s evaluation: the progress bar, the trace writer and, with
//! `--avr-robots`, the simulated AVRs, over every episode of a firmware-in-the-loop run.

use crate::{config_for, Failure, RunArgs};
use indicatif::{ProgressBar, ProgressStyle};
use policy_files::io::{read_policy_image, Outputs, Staged};
use policy_format::TaskKind;
use sim_harness::kilobot;
use sim_harness::kilobot::{EpisodeObserver, EpisodeReport, EvalError, EvalReport, World};
use sim_harness::testkit::TraceWriter;
use std::io::BufWriter;

/// The progress bar and, with `--trace`, the trace writer, over every episode.
struct CliObserver {
    bar: ProgressBar,
    trace: Option<TraceWriter<BufWriter<Staged>>>,
    #[cfg(feature = "avr")]
    avr: Option<kilobot::avr::AvrInTheLoop>,
}

impl EpisodeObserver for CliObserver {
    fn start(&mut self, episode: usize, seed: u64, world: &mut World) {
        #[cfg(feature = "avr")]
        if let Some(a) = &mut self.avr {
            a.attach(world);
        }
        if let Some(t) = &mut self.trace {
            t.start(episode, seed, world);
        }
    }

    fn step(&mut self, _step: u32, _world: &World) {
        self.bar.inc(1);
    }

    fn tick(&mut self, world: &mut World) {
        #[cfg(feature = "avr")]
        if let Some(a) = &mut self.avr {
            a.observe(world);
        }
        if let Some(t) = &mut self.trace {
            t.tick(world);
        }
    }

    fn end(&mut self, report: &EpisodeReport) {
        if let Some(t) = &mut self.trace {
            t.end(report);
        }
    }
}

/// What the AVR robots did (`--avr-robots`), as JSON; `None` without them.
pub(crate) type AvrReport = Option<serde_json::Value>;

#[cfg(feature = "avr")]
fn avr_observer(args: &RunArgs, bytes: &[u8]) -> Option<kilobot::avr::AvrInTheLoop> {
    (!args.avr_robots.is_empty()).then(|| {
        let files = kilobot::avr::AvrFiles::default_build();
        kilobot::avr::AvrInTheLoop::new(files, bytes, args.avr_robots.clone())
    })
}

#[cfg(feature = "avr")]
fn avr_report(avr: &mut Option<kilobot::avr::AvrInTheLoop>) -> Result<AvrReport, Failure> {
    let Some(a) = avr else {
        return Ok(None);
    };
    let s = a.summary();
    eprintln!(
        "avr robots {:?}: {} passes, {} receptions, {} mismatches{}",
        s.robots,
        s.passes,
        s.receptions,
        s.mismatch_count,
        s.error
            .as_deref()
            .map(|e| format!(", error: {e}"))
            .unwrap_or_default()
    );
    if let Some(e) = &s.error {
        // The chips could not run (a missing or bad firmware build): not a gate's verdict.
        return Err(Failure(2, format!("AVR in the loop: {e}")));
    }
    if s.mismatch_count > 0 {
        return Err(Failure(
            1,
            format!(
                "AVR firmware differs from the host firmware: {}",
                s.mismatches.join("; ")
            ),
        ));
    }
    Ok(serde_json::to_value(&s).ok())
}

/// Why the world of a run could not be built: the flags that shape it, not the image.
fn world_failure(args: &RunArgs, e: impl std::fmt::Display) -> Failure {
    let arena = args
        .arena_mm
        .map(|mm| format!(" --arena-mm {mm}"))
        .unwrap_or_default();
    Failure(2, format!("--agents {}{arena}: {e}", args.agents))
}

/// Reads and checks the image, evaluates it (with a progress bar and, if asked, the trace,
/// staged in `outputs`: it appears only when the caller commits them).
pub(crate) fn evaluate(
    args: &RunArgs,
    outputs: &mut Outputs,
) -> Result<(EvalReport, Vec<EpisodeReport>, AvrReport), Failure> {
    let bytes =
        read_policy_image(&args.policy).map_err(|e| Failure(2, format!("cannot read {e}")))?;
    let task = TaskKind::from(args.task);
    let config = config_for(args);
    let image_error = |e: EvalError| match e {
        EvalError::World(e) => world_failure(args, e),
        e => Failure(2, format!("{}: {e}", args.policy.display())),
    };
    kilobot::eval::check_image(&bytes, task).map_err(image_error)?;
    #[cfg(not(feature = "avr"))]
    if !args.avr_robots.is_empty() {
        return Err(Failure(
            2,
            "--avr-robots needs the AVR build: cargo run --release -p sim-harness --features avr"
                .into(),
        ));
    }
    if let Some(&i) = args.avr_robots.iter().find(|&&i| i >= args.agents as usize) {
        return Err(Failure(
            2,
            format!(
                "--avr-robots {i}: no such robot (the swarm is robots 0..{})",
                args.agents
            ),
        ));
    }
    let trace = match &args.trace {
        Some(p) => Some(TraceWriter::new(
            BufWriter::new(Staged::new(p).map_err(|e| Failure(2, format!("--trace {e}")))?),
            args.seed,
            config.episode_steps,
        )),
        None => None,
    };
    let total = args.episodes as u64 * config.episode_steps as u64;
    let bar = ProgressBar::new(total);
    if let Ok(style) = ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} control steps (eta {eta})",
    ) {
        bar.set_style(style);
    }
    let mut observer = CliObserver {
        bar,
        trace,
        #[cfg(feature = "avr")]
        avr: avr_observer(args, &bytes),
    };
    let run = (args.agents as usize, args.episodes as usize, args.seed);
    let result = kilobot::evaluate_observed(&bytes, &config, task, run, &mut observer)
        .map_err(image_error)?;
    observer.bar.finish_and_clear();
    #[cfg(feature = "avr")]
    let avr = avr_report(&mut observer.avr)?;
    #[cfg(not(feature = "avr"))]
    let avr = None;
    if let (Some(t), Some(p)) = (observer.trace, &args.trace) {
        let write_error =
            |e: &dyn std::fmt::Display| Failure(2, format!("--trace {}: {e}", p.display()));
        let (n, out) = t.finish_into().map_err(|e| write_error(&e))?;
        let staged = out.into_inner().map_err(|e| write_error(e.error()))?;
        outputs.add(staged).map_err(|e| Failure(2, e.to_string()))?;
        eprintln!("trace: {} ({n} bytes)", p.display());
    }
    Ok((result.0, result.1, avr))
}
