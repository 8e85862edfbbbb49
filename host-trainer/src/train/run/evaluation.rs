//! Evaluations between batch-episodes: the noise-free evaluation, its record and figure, the
//! best checkpoint and the kept candidates.

use super::Run;
use crate::train::checkpoint::{self, BEST};
use crate::train::config::TrainConfig;
use crate::train::metrics::{self, BestBy, EvalRecord, EvalSummary};
use crate::train::plot;
use crate::train::policy::ActorPolicy;
use anyhow::Context;
use sim_harness::paper::{run_episodes_spec, WorldSpec};
use std::path::Path;

impl Run {
    /// The evaluation with the best figure by `best_by` (the first of equals).
    pub(super) fn best(&self) -> Option<&EvalRecord> {
        let by = self.cfg.best_by;
        self.state
            .evals
            .iter()
            .fold(None, |best: Option<&EvalRecord>, r| match best {
                Some(b) if b.eval.score(by) >= r.eval.score(by) => Some(b),
                _ => Some(r),
            })
    }

    /// Writes the learner as it stands (with its counters) to `path`.
    fn write_snapshot(&mut self, path: &Path) -> anyhow::Result<()> {
        let (a, c) = self.learner.optimisers();
        self.state.adam_steps = [a.steps(), c.steps()];
        self.state.updates = self.learner.updates();
        checkpoint::write_checkpoint(path, &self.learner, &self.state)
    }

    /// Saves this evaluation's checkpoint into `candidates/` if it ranks among the
    /// `robot_selection_candidates` best, and deletes those that no longer do (or that belong
    /// to evaluations lost to a kill).
    fn keep_candidates(&mut self) -> anyhow::Result<()> {
        let dir = self.dir.join(checkpoint::CANDIDATES);
        let keep = top_evaluations(
            &self.state.evals,
            self.cfg.robot_selection_candidates,
            self.cfg.best_by,
        );
        if keep.contains(&self.state.episodes) {
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            self.write_snapshot(&dir.join(checkpoint::candidate_file(self.state.episodes)))?;
        }
        for (episode, path) in checkpoint::candidates(&self.dir)? {
            if !keep.contains(&episode) {
                std::fs::remove_file(&path)
                    .with_context(|| format!("removing {}", path.display()))?;
            }
        }
        Ok(())
    }

    /// Evaluates the actor as it stands and records it: the evaluation record with the
    /// learner's statistics since the last one, `best.safetensors` when it is the best so far,
    /// the candidates, `metrics.jsonl` and the learning curve.
    pub(super) fn evaluate(&mut self, wall_s: f64) -> anyhow::Result<()> {
        let eval = evaluate(
            &self.cfg,
            self.eval_spec,
            self.learner.actor().clone(),
            &self.mask,
        )?;
        let n = self.stat_n.max(1) as f64;
        self.state.wall_s = wall_s;
        self.state.evals.push(EvalRecord {
            episode: self.state.episodes,
            updates: self.learner.updates(),
            transitions: self.state.transitions,
            wall_s,
            eval,
            critic_loss: self.loss_sum / n,
            mean_q: self.q_sum / n,
            noise: self.exploration.noise_at(self.state.episodes) as f64,
        });
        (self.loss_sum, self.q_sum, self.stat_n) = (0.0, 0.0, 0);
        if self.best().map(|b| b.episode) == Some(self.state.episodes) {
            self.write_snapshot(&self.dir.join(BEST))?;
        }
        if self.cfg.robot_selection_candidates > 0 {
            self.keep_candidates()?;
        }
        metrics::write_jsonl(&self.dir.join("metrics.jsonl"), &self.state.evals)?;
        let evaluated_on = match self.cfg.evaluation_agents() {
            a if a == self.cfg.agents => String::new(),
            a => format!(" (evaluated on {a})"),
        };
        let title = format!(
            "{} task, {} agents{evaluated_on}, {:?} preset, seed {}",
            self.cfg.task.name(),
            self.cfg.agents,
            self.cfg.preset,
            self.cfg.seed
        );
        plot::learning_curve(
            &self.dir.join("learning_curve.png"),
            self.cfg.task,
            &title,
            &self.state.evals,
            self.state.random_baseline,
        )
    }
}

/// Noise-free evaluation of `actor` on the run's evaluation episodes.
fn evaluate(
    cfg: &TrainConfig,
    spec: WorldSpec,
    actor: crate::nn::Mlp,
    mask: &Option<Vec<f32>>,
) -> anyhow::Result<EvalSummary> {
    let mut policy = ActorPolicy::new(actor, mask.clone());
    let report = run_episodes_spec(
        spec,
        cfg.eval_episodes,
        cfg.eval_seed,
        &mut |x, rows, out| policy.act(x, rows, out),
    )?;
    Ok(EvalSummary::from_report(cfg.task, &report))
}

/// The episodes of the `k` best evaluations by `by` (the earlier of equals first).
fn top_evaluations(evals: &[EvalRecord], k: usize, by: BestBy) -> Vec<u64> {
    let mut ranked: Vec<&EvalRecord> = evals.iter().collect();
    ranked.sort_by(|a, b| {
        b.eval
            .score(by)
            .total_cmp(&a.eval.score(by))
            .then(a.episode.cmp(&b.episode))
    });
    ranked.iter().take(k).map(|r| r.episode).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(episode: u64, fraction: f64, mean_return: f64) -> EvalRecord {
        EvalRecord {
            episode,
            updates: 0,
            transitions: 0,
            wall_s: 0.0,
            eval: EvalSummary {
                episodes: 50,
                mean_return,
                std_return: 0.0,
                edges_per_step_at: None,
                mean_edges_last_100: None,
                localized_fraction_at: None,
                localized_fraction_at_end: Some(fraction),
            },
            critic_loss: 0.0,
            mean_q: 0.0,
            noise: 0.0,
        }
    }

    #[test]
    fn checkpoints_rank_by_the_chosen_figure() {
        // A saturated localized fraction (0.99) against a faster search (a higher return).
        let evals = [
            record(20, 0.99, 4_000.0),
            record(40, 0.97, 5_900.0),
            record(60, 0.99, 5_000.0),
        ];
        assert_eq!(top_evaluations(&evals, 2, BestBy::Headline), [20, 60]);
        assert_eq!(top_evaluations(&evals, 2, BestBy::Return), [40, 60]);
        assert_eq!(
            top_evaluations(&evals, 0, BestBy::Return),
            Vec::<u64>::new()
        );
    }
}
