//! Runs the planned runs as child processes of this binary (`train ... --json`), up to `jobs`
//! at once, with one progress line per running child and a total bar on stderr.

use super::grid::PlannedRun;
use super::record::{self, Machine, Status, SWEEP_CONFIG, TRAIN_LOG};
use anyhow::Context;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde::Serialize;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Lines of `train.log` shown when a run fails.
const TAIL_LINES: usize = 8;

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct RunnerOptions {
    /// Runs at once.
    pub jobs: usize,
    /// The `host-trainer` binary the children run.
    pub exe: PathBuf,
}

/// What happened to one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// Already done: not run.
    Skipped,
    /// Trained (fresh or resumed) and recorded in `run.json`.
    Trained,
    /// Failed (or stale): see `error`.
    Failed,
}

/// One run's result in the sweep's report.
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    /// Grid index.
    pub index: usize,
    /// Folder name.
    pub name: String,
    /// Run directory.
    pub dir: PathBuf,
    /// Status before the sweep touched it.
    pub before: Status,
    /// What happened.
    pub outcome: Outcome,
    /// The child's exit code (absent when it was not run or died by a signal).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exit_code: Option<i32>,
    /// Why it failed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Seconds the child ran.
    pub wall_s: f64,
}

struct Active<'a> {
    run: &'a PlannedRun,
    before: Status,
    child: Child,
    stdout: JoinHandle<String>,
    command: Vec<String>,
    started: Instant,
    bar: ProgressBar,
}

/// The child's argv (`argv[0]` is the binary) for `run` in state `before`; for a fresh run it
/// first writes the resolved config (`threads` lowered to 1 when `share` and the grid leaves
/// `threads` alone) to `<run>/sweep-config.toml`.
pub fn child_command(
    run: &PlannedRun,
    before: Status,
    exe: &std::path::Path,
    share: bool,
) -> anyhow::Result<Vec<String>> {
    let dir = run.dir.to_string_lossy().into_owned();
    let mut argv = vec![exe.to_string_lossy().into_owned(), "train".into()];
    argv.extend(["--out".into(), dir]);
    if before == Status::Partial {
        // `train --resume` takes the run's own config.toml; only the budget may change.
        argv.extend([
            "--resume".into(),
            "--episodes".into(),
            run.config.episodes.to_string(),
            "--minutes".into(),
            run.config.minutes.to_string(),
        ]);
    } else {
        let mut cfg = run.config.clone();
        if share && !run.threads_set {
            cfg.threads = 1;
        }
        std::fs::create_dir_all(&run.dir)
            .with_context(|| format!("creating {}", run.dir.display()))?;
        let path = run.dir.join(SWEEP_CONFIG);
        std::fs::write(&path, cfg.to_toml()?)
            .with_context(|| format!("writing {}", path.display()))?;
        argv.extend(["--config".into(), path.to_string_lossy().into_owned()]);
    }
    if !run.export {
        argv.push("--no-export".into());
    }
    argv.push("--json".into());
    Ok(argv)
}

fn say(mp: &MultiProgress, msg: &str) {
    if mp.is_hidden() {
        eprintln!("{msg}");
    } else {
        let _ = mp.println(msg);
    }
}

fn start<'a>(
    run: &'a PlannedRun,
    before: Status,
    opts: &RunnerOptions,
    share: bool,
    mp: &MultiProgress,
    total: &ProgressBar,
) -> anyhow::Result<Active<'a>> {
    let command = child_command(run, before, &opts.exe, share)?;
    let log_path = run.dir.join(TRAIN_LOG);
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .with_context(|| format!("opening {}", log_path.display()))?;
    writeln!(log, "--- sweep: {}", command.join(" "))?;
    let mut child = Command::new(&command[0])
        .args(&command[1..])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(log)
        .spawn()
        .with_context(|| format!("starting {}", command[0]))?;
    let mut out = child.stdout.take().expect("piped stdout");
    let stdout = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let bar = mp.insert_before(total, ProgressBar::new_spinner());
    bar.set_style(
        ProgressStyle::with_template("  {spinner} {prefix} [{elapsed}] {wide_msg}")
            .context("progress template")?,
    );
    bar.set_prefix(format!("#{} {}", run.index, run.name));
    let verb = if before == Status::Partial {
        "resuming"
    } else {
        "starting"
    };
    bar.set_message(verb);
    Ok(Active {
        run,
        before,
        child,
        stdout,
        command,
        started: Instant::now(),
        bar,
    })
}

fn failed(
    run: &PlannedRun,
    before: Status,
    code: Option<i32>,
    error: String,
    wall_s: f64,
) -> RunResult {
    RunResult {
        index: run.index,
        name: run.name.clone(),
        dir: run.dir.clone(),
        before,
        outcome: Outcome::Failed,
        exit_code: code,
        error: Some(error),
        wall_s,
    }
}

/// Finishes a child that has exited: `run.json` on success, the failure otherwise.
fn finish(a: Active<'_>, status: std::process::ExitStatus, machine: &Machine) -> RunResult {
    let wall_s = a.started.elapsed().as_secs_f64();
    let report = a.stdout.join().unwrap_or_default();
    a.bar.finish_and_clear();
    let (run, before) = (a.run, a.before);
    if !status.success() {
        let how = match status.code() {
            Some(c) => format!("exit {c}"),
            None => format!("{status}"),
        };
        let log = run.dir.join(TRAIN_LOG);
        let tail = record::tail(&log, TAIL_LINES);
        let error = format!(
            "{how}; last lines of {}:\n    {}",
            log.display(),
            tail.join("\n    ")
        );
        return failed(run, before, status.code(), error, wall_s);
    }
    match record::write_run_json(&run.dir, &report, machine, &a.command, wall_s) {
        Ok(()) => RunResult {
            index: run.index,
            name: run.name.clone(),
            dir: run.dir.clone(),
            before,
            outcome: Outcome::Trained,
            exit_code: status.code(),
            error: None,
            wall_s,
        },
        Err(e) => failed(run, before, status.code(), format!("{e:#}"), wall_s),
    }
}

fn describe(a: &Active<'_>) -> String {
    let verb = if a.before == Status::Partial {
        "resumed"
    } else {
        "new"
    };
    match record::latest_eval(&a.run.dir) {
        Some(r) => format!(
            "{verb} | episode {}/{} | last eval {:.3}",
            r.episode,
            a.run.config.episodes,
            r.eval.headline()
        ),
        None => format!("{verb} | no evaluation yet"),
    }
}

/// Runs `runs` (skipping the done ones) and returns one result per run, in the given order.
pub fn run_all(runs: &[&PlannedRun], opts: &RunnerOptions) -> anyhow::Result<Vec<RunResult>> {
    let machine = Machine::this();
    let mut results: Vec<Option<RunResult>> = vec![None; runs.len()];
    let mut queue = Vec::new();
    for (slot, run) in runs.iter().enumerate() {
        let before = record::status(run);
        let done = |outcome, error: Option<String>| RunResult {
            index: run.index,
            name: run.name.clone(),
            dir: run.dir.clone(),
            before,
            outcome,
            exit_code: None,
            error,
            wall_s: 0.0,
        };
        results[slot] = match before {
            Status::Done => Some(done(Outcome::Skipped, None)),
            Status::Stale => Some(done(
                Outcome::Failed,
                Some(format!(
                    "{}/config.toml differs from the grid's run (other than episodes, minutes, threads): restore the grid or delete the folder",
                    run.dir.display()
                )),
            )),
            Status::Partial | Status::New => {
                queue.push((slot, before));
                None
            }
        };
    }
    let skipped = runs.len() - queue.len();
    let jobs = opts.jobs.max(1).min(queue.len().max(1));
    let share = jobs > 1;
    let mp = MultiProgress::new();
    let queue_len = queue.len();
    let total = mp.add(ProgressBar::new(queue_len as u64));
    total.set_style(
        ProgressStyle::with_template(
            "sweep {bar:30} {pos}/{len} runs [{elapsed_precise}, ETA {eta_precise}] {msg}",
        )
        .context("progress template")?,
    );
    total.enable_steady_tick(Duration::from_millis(500));
    let mut failures = 0;
    let status_msg = |failures: usize| format!("{skipped} already done, {failures} failed");
    for r in results.iter().flatten() {
        if let Some(e) = &r.error {
            failures += 1;
            say(&mp, &format!("run #{} {} failed: {e}", r.index, r.name));
        }
    }
    total.set_message(status_msg(failures));
    let mut queue = queue.into_iter();
    let mut active: Vec<(usize, Active<'_>)> = Vec::new();
    let mut last_read: Option<Instant> = None;
    let mut last_log = Instant::now();
    loop {
        while active.len() < jobs {
            let Some((slot, before)) = queue.next() else {
                break;
            };
            let run = runs[slot];
            match start(run, before, opts, share, &mp, &total) {
                Ok(a) => active.push((slot, a)),
                Err(e) => {
                    failures += 1;
                    say(
                        &mp,
                        &format!("run #{} {} failed to start: {e:#}", run.index, run.name),
                    );
                    results[slot] = Some(failed(run, before, None, format!("{e:#}"), 0.0));
                    total.inc(1);
                }
            }
        }
        if active.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
        let mut i = 0;
        while i < active.len() {
            match active[i].1.child.try_wait()? {
                Some(status) => {
                    let (slot, a) = active.swap_remove(i);
                    let r = finish(a, status, &machine);
                    match &r.error {
                        Some(e) => {
                            failures += 1;
                            say(&mp, &format!("run #{} {} failed: {e}", r.index, r.name));
                        }
                        None => say(
                            &mp,
                            &format!("run #{} {} done in {:.1} s", r.index, r.name, r.wall_s),
                        ),
                    }
                    results[slot] = Some(r);
                    total.inc(1);
                    total.set_message(status_msg(failures));
                }
                None => i += 1,
            }
        }
        if last_read.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            last_read = Some(Instant::now());
            for (_, a) in &active {
                a.bar.set_message(describe(a));
                a.bar.tick();
            }
        }
        // Off a terminal the bars are hidden: the log gets the same news as plain lines.
        if mp.is_hidden() && last_log.elapsed() >= crate::progress::LOG_INTERVAL {
            last_log = Instant::now();
            eprintln!(
                "sweep {}/{} runs finished ({})",
                total.position(),
                queue_len,
                status_msg(failures)
            );
            for (_, a) in &active {
                eprintln!("  run #{} {}: {}", a.run.index, a.run.name, describe(a));
            }
        }
    }
    total.finish_and_clear();
    Ok(results
        .into_iter()
        .map(|r| r.expect("every run has a result"))
        .collect())
}
