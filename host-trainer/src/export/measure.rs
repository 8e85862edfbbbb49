//! The measurements of an export: float episodes that also sample the histories the actor
//! saw, the same episodes on the int8 path, float-vs-int8 action errors, and the image as
//! firmware in the Kilobot world.

use super::outcome::{ActionError, ComponentError, KilobotFigures};
use crate::train::policy::ActorPolicy;

use firmware::inference::{forward, Scratch};
use indicatif::ProgressBar;
use policy_format::PolicyView;
use sim_harness::kilobot::{evaluate_acting, Acting, KilobotConfig};
use sim_harness::paper::{
    run_episodes_i8, run_episodes_spec, EvalReport, WorldSpec, EVAL_BATCH_ENVS,
};

/// Widest layer the host's int8 path runs (the paper preset's 1024).
pub const INT8_WIDTH: usize = 1024;
/// Rows per float forward call when measuring action errors.
const CHUNK_ROWS: usize = 1024;

/// Progress bars on stderr (or hidden ones).
#[derive(Debug, Clone, Copy)]
pub struct Bars {
    show: bool,
}

impl Bars {
    /// Visible bars when `show`.
    pub fn new(show: bool) -> Self {
        Bars { show }
    }

    fn bar(&self, len: u64, template: &str) -> anyhow::Result<ProgressBar> {
        crate::progress::bar(len, template, self.show)
    }

    /// A bar over the policy calls of `episodes` paper-world episodes.
    pub fn paper(
        &self,
        what: &str,
        spec: WorldSpec,
        episodes: usize,
    ) -> anyhow::Result<ProgressBar> {
        let calls = episodes.div_ceil(EVAL_BATCH_ENVS) * spec.horizon;
        self.bar(
            calls as u64,
            &format!("export {what:<9} {{bar:30}} {{pos}}/{{len}} steps [{{elapsed_precise}}]"),
        )
    }

    /// A bar over the swarm control steps of `episodes` Kilobot-world episodes.
    pub fn kilobot(&self, what: &str, episodes: usize, steps: u32) -> anyhow::Result<ProgressBar> {
        self.bar(
            episodes as u64 * steps as u64,
            &format!(
                "export {what:<9} {{bar:30}} {{pos}}/{{len}} swarm steps [{{elapsed_precise}}]"
            ),
        )
    }
}

/// Every `k`-th policy call's rows, `k` chosen so `calls × rows` histories shrink to about
/// `target`.
fn stride(spec: &WorldSpec, episodes: usize, target: usize) -> usize {
    let total = episodes * spec.horizon * spec.agents;
    total.div_ceil(target.max(1)).max(1)
}

/// Noise-free float episodes `(episodes, seed)` of `policy`: the report and a sample of about
/// `target` histories (`[n][input_len]`, the actor's float inputs, unmasked).
pub fn float_episodes(
    spec: WorldSpec,
    policy: &mut ActorPolicy,
    (episodes, seed): (usize, u64),
    target: usize,
    bar: &ProgressBar,
) -> anyhow::Result<(EvalReport, Vec<f32>)> {
    let every = stride(&spec, episodes, target);
    let len = spec.input_len();
    let mut kept = Vec::with_capacity(target.min(1 << 16) * len);
    let mut call = 0usize;
    let report = run_episodes_spec(spec, episodes, seed, &mut |x, rows, out| {
        if call.is_multiple_of(every) {
            kept.extend_from_slice(&x[..rows * len]);
        }
        call += 1;
        policy.act(x, rows, out);
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    Ok((report, kept))
}

/// The same episodes on the int8 path: every agent's int8 history through
/// `firmware::inference::forward` over the image.
pub fn int8_episodes(
    spec: WorldSpec,
    view: &PolicyView<&[u8]>,
    (episodes, seed): (usize, u64),
    bar: &ProgressBar,
) -> anyhow::Result<EvalReport> {
    let len = spec.input_len();
    let action = view.meta().action;
    let mut scratch = Scratch::<INT8_WIDTH>::new();
    let report = run_episodes_i8(spec, episodes, seed, &mut |x, rows, out| {
        for r in 0..rows {
            let q = forward(view, (&x[r * len..(r + 1) * len], &[]), &mut scratch);
            out[2 * r..2 * r + 2].copy_from_slice(&q.to_real(&action));
        }
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    Ok(report)
}

/// The int8 history a float actor input encodes (`x_j = q_j · scale_j` exactly, so rounding
/// `x_j / scale_j` recovers `q_j`).
pub fn requantize_history(view: &PolicyView<&[u8]>, x: &[f32], out: &mut [i8]) {
    let meta = view.meta();
    for (j, (q, &v)) in out.iter_mut().zip(x).enumerate() {
        let scale = meta.obs.feature_scale(j, &meta.action);
        *q = (v / scale).round().clamp(-128.0, 127.0) as i8;
    }
}

/// Float (clamped, as executed) vs int8 actions on `histories` (`[n][input_len]`).
pub fn action_error(
    policy: &mut ActorPolicy,
    view: &PolicyView<&[u8]>,
    histories: &[f32],
) -> anyhow::Result<ActionError> {
    let meta = view.meta();
    let len = meta.obs.input_len();
    anyhow::ensure!(
        !histories.is_empty() && histories.len().is_multiple_of(len),
        "no held-out histories of {len} inputs"
    );
    let n = histories.len() / len;
    let mut float = vec![0.0f32; CHUNK_ROWS * 2];
    let mut q = vec![0i8; len];
    let mut scratch = Scratch::<INT8_WIDTH>::new();
    let mut errors = [Vec::with_capacity(n), Vec::with_capacity(n)];
    for chunk in histories.chunks(CHUNK_ROWS * len) {
        let rows = chunk.len() / len;
        policy.act(chunk, rows, &mut float);
        for (r, x) in chunk.chunks_exact(len).enumerate() {
            requantize_history(view, x, &mut q);
            let int8 = forward(view, (&q, &[]), &mut scratch).to_real(&meta.action);
            for (c, e) in errors.iter_mut().enumerate() {
                e.push((float[2 * r + c] - int8[c]).abs() as f64);
            }
        }
    }
    let ranges = [
        meta.action.r_max() as f64,
        2.0 * meta.action.phi_max() as f64,
    ];
    let [a_r, a_phi] = [0, 1].map(|c| ComponentError::new(&errors[c], ranges[c]));
    Ok(ActionError {
        histories: n,
        a_r,
        a_phi,
    })
}

/// The image on every robot of the Kilobot world, `(episodes, seed)` as `sim-harness run`
/// runs them: as firmware (`Acting::Firmware`), or with a float network in the int8 network's
/// place (`Acting::Float`, the same episodes: what int8 inference alone costs on the robot).
pub fn kilobot_episodes(
    image: &[u8],
    acting: Acting<'_>,
    config: &KilobotConfig,
    spec: WorldSpec,
    (episodes, seed): (usize, u64),
    bar: &ProgressBar,
) -> anyhow::Result<KilobotFigures> {
    let run = (spec.agents, episodes, seed);
    let (report, _) = evaluate_acting(image, acting, config, spec.task, run, &mut StepBar(bar))
        .map_err(|e| anyhow::anyhow!("Kilobot world: {e}"))?;
    bar.finish_and_clear();
    Ok(KilobotFigures::from_report(&report))
}

/// A progress bar as a Kilobot-world observer: one tick per completed swarm control step.
pub struct StepBar<'a>(pub &'a ProgressBar);

impl sim_harness::kilobot::EpisodeObserver for StepBar<'_> {
    fn step(&mut self, _step: u32, _world: &sim_harness::kilobot::World) {
        self.0.inc(1);
    }
}
