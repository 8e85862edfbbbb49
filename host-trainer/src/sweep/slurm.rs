//! `sweep --emit-slurm FILE`: a Slurm job-array script with one array task per run of the grid;
//! task `I` runs `host-trainer sweep --config FILE --out DIR --index I` (the same order as
//! `--dry-run` lists).

use super::grid::Plan;
use std::path::Path;

/// Minutes added to a run's `minutes` budget for its final evaluation, export and start-up.
pub const MARGIN_MINUTES: f64 = 15.0;

/// Quotes `s` for a POSIX shell (single quotes).
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@".contains(c))
    {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Slurm's `D-HH:MM:SS` for a whole number of minutes.
pub fn slurm_time(minutes: u64) -> String {
    let (d, h, m) = (minutes / 1440, minutes / 60 % 24, minutes % 60);
    format!("{d}-{h:02}:{m:02}:00")
}

/// The time limit of one array task: the largest run's `minutes` plus 25 % and
/// [`MARGIN_MINUTES`], or `None` when some run has no wall-time budget (`minutes = 0`).
pub fn time_limit(plan: &Plan) -> Option<String> {
    let mut most = 0.0f64;
    for r in &plan.runs {
        if r.config.minutes <= 0.0 {
            return None;
        }
        most = most.max(r.config.minutes);
    }
    Some(slurm_time((most * 1.25 + MARGIN_MINUTES).ceil() as u64))
}

/// The job-array script for `plan`, running `exe` on the grid `config` with results in `out`
/// (all three absolute), under the job name `name`.
pub fn script(plan: &Plan, exe: &Path, config: &Path, out: &Path, name: &str) -> String {
    let n = plan.runs.len();
    // One run per task, alone on its CPUs: it keeps its configured `threads`.
    let cpus = plan
        .runs
        .iter()
        .map(|r| r.config.threads)
        .max()
        .unwrap_or(1);
    let q = |p: &Path| shell_quote(&p.to_string_lossy());
    let mut s = String::from("#!/bin/bash\n");
    // `#SBATCH` lines are not shell words: the job name is kept to safe characters and the log
    // path is written as is (Slurm takes it up to the end of the line).
    let name: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '-'
            }
        })
        .collect();
    s += &format!("#SBATCH --job-name={name}\n");
    s += &format!("#SBATCH --array=0-{}\n", n - 1);
    s += "#SBATCH --ntasks=1\n";
    s += &format!("#SBATCH --cpus-per-task={cpus}\n");
    if let Some(t) = time_limit(plan) {
        s += &format!("#SBATCH --time={t}\n");
    }
    s += &format!(
        "#SBATCH --output={}\n",
        out.join("slurm-%A_%a.log").display()
    );
    s += &format!(
        "# {n} runs of {}; array task I trains run I of `sweep --dry-run`.\n",
        config.display()
    );
    s += "# Resubmitting after a time-out or a kill continues each run from its checkpoint\n";
    s += "# and skips the finished ones (run.json present).\n";
    s += "set -euo pipefail\n";
    s += &format!(
        "exec {} sweep --config {} --out {} --index \"$SLURM_ARRAY_TASK_ID\"\n",
        q(exe),
        q(config),
        q(out)
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::grid::expand;

    #[test]
    fn the_script_has_one_task_per_run_and_runs_its_index() {
        let plan = expand(
            "agents = [2, 3, 4]\ntrials = 2\nminutes = 10.0\n",
            Path::new("o"),
        )
        .unwrap();
        let s = script(
            &plan,
            Path::new("/opt/bin/host-trainer"),
            Path::new("/home/me/my grid.toml"),
            Path::new("/scratch/out"),
            "sweep grid",
        );
        assert!(s.starts_with("#!/bin/bash\n"), "{s}");
        assert!(s.contains("#SBATCH --array=0-5\n"), "{s}");
        assert!(s.contains("#SBATCH --job-name=sweep-grid\n"), "{s}");
        assert!(s.contains("#SBATCH --cpus-per-task=2\n"), "{s}");
        // 10 × 1.25 + 15 = 27.5 → 28 minutes.
        assert!(s.contains("#SBATCH --time=0-00:28:00\n"), "{s}");
        assert!(
            s.contains("#SBATCH --output=/scratch/out/slurm-%A_%a.log\n"),
            "{s}"
        );
        let exec = s.lines().last().unwrap();
        assert_eq!(
            exec,
            "exec /opt/bin/host-trainer sweep --config '/home/me/my grid.toml' \
             --out /scratch/out --index \"$SLURM_ARRAY_TASK_ID\""
        );
        // Every #SBATCH line comes before the first command.
        let first_cmd = s.lines().position(|l| l == "set -euo pipefail").unwrap();
        assert!(s.lines().skip(first_cmd).all(|l| !l.starts_with("#SBATCH")));
    }

    #[test]
    fn no_time_limit_without_a_budget_and_threads_set_the_cpus() {
        let plan = expand("minutes = 0.0\n[train]\nthreads = 1\n", Path::new("o")).unwrap();
        let s = script(
            &plan,
            Path::new("/b"),
            Path::new("/g.toml"),
            Path::new("/o"),
            "x",
        );
        assert!(s.contains("#SBATCH --array=0-0\n"), "{s}");
        assert!(s.contains("#SBATCH --cpus-per-task=1\n"), "{s}");
        assert!(!s.contains("--time"), "{s}");
        assert_eq!(slurm_time(1500), "1-01:00:00");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
    }
}
