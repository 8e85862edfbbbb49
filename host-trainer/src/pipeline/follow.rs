//! Evaluations as they happen: a training session's `metrics.jsonl` (rewritten atomically
//! after every evaluation) read back while the session runs, so an observer hears of each
//! evaluation without the training loop knowing about observers.

use super::{PipelineObserver, Stage};
use crate::train::metrics::{read_jsonl, BestBy, EvalRecord};
use crate::train::{train_with_notes, TrainOptions, TrainOutcome};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How often the metrics file is looked at while a session runs.
const POLL: Duration = Duration::from_millis(250);

/// The metrics file of a run folder.
pub const METRICS_FILE: &str = "metrics.jsonl";

/// Trains `opts` and tells `observer` of every evaluation this session records, in order.
pub fn train_observed(
    opts: &TrainOptions,
    stage: Stage,
    observer: &dyn PipelineObserver,
) -> anyhow::Result<TrainOutcome> {
    let file = opts.out.join(METRICS_FILE);
    // A resumed session reports only its own evaluations.
    let mut seen = if opts.resume { records(&file).len() } else { 0 };
    let total = opts.config.episodes as u64;
    let by = opts.config.best_by;
    let done = AtomicBool::new(false);
    let outcome = std::thread::scope(|scope| {
        let follower = scope.spawn(|| {
            while !done.load(Ordering::Acquire) {
                report_new(&file, &mut seen, (stage, by), total, observer);
                std::thread::sleep(POLL);
            }
            report_new(&file, &mut seen, (stage, by), total, observer);
        });
        let outcome = train_with_notes(opts, &|text| observer.note(text));
        done.store(true, Ordering::Release);
        let _ = follower.join();
        outcome
    });
    outcome
}

fn records(file: &Path) -> Vec<EvalRecord> {
    // The file is replaced by a rename, so a read sees a whole file or the previous one; a
    // missing file (before the first evaluation) has no records yet.
    read_jsonl(file).unwrap_or_default()
}

fn report_new(
    file: &Path,
    seen: &mut usize,
    (stage, by): (Stage, BestBy),
    total: u64,
    observer: &dyn PipelineObserver,
) {
    let all = records(file);
    for i in *seen..all.len() {
        let mut best = &all[0];
        for r in &all[1..=i] {
            if r.eval.score(by) > best.eval.score(by) {
                best = r;
            }
        }
        observer.evaluated(stage, &all[i], best, total);
    }
    *seen = (*seen).max(all.len());
}
