//! Rendering an episode of the paper world: the image runs on the int8 firmware path
//! (`firmware::inference::forward` on every agent's int8 history, as
//! [`run_episodes_i8`](crate::paper::run_episodes_i8) does), one [`PaperEnv`] on stream 0 of
//! the seed, and each scheduled step becomes a [`Scene`] in world units.

use super::scene::{Mark, Scene, Tint};
use super::{FrameStats, Recorder, RenderError, RenderOptions};
use crate::paper::{AgentView, PaperEnv, TaskKind, Torus, WorldSpec, HISTORY_CAP};
use firmware::inference::{forward, Scratch};
use policy_format::{Capacity, PolicyView, MAX_LAYERS};

/// Widest layer the renderer's int8 path runs (the paper's actor is 1024 wide).
pub const INT8_WIDTH: usize = 1024;
/// Drawn radius of an agent (the paper's agents are points; this is only a marker).
const BODY_RADIUS: f64 = 0.3;
/// Heading arrow length, units.
const ARROW_LEN: f64 = 1.0;

/// Parses the image and checks it can run here for `task`.
pub fn check_image(bytes: &[u8], task: TaskKind) -> Result<PolicyView<&[u8]>, RenderError> {
    let view = PolicyView::parse(bytes).map_err(|e| RenderError::Input(e.to_string()))?;
    view.check_capacity(&Capacity {
        layers: MAX_LAYERS,
        input: HISTORY_CAP,
        width: INT8_WIDTH,
        frame: HISTORY_CAP,
    })
    .map_err(|e| RenderError::Input(e.to_string()))?;
    if view.meta().task != task {
        return Err(RenderError::Input(format!(
            "the image is for the {:?} task, not {:?}",
            view.meta().task,
            task
        )));
    }
    Ok(view)
}

/// The valid edges of `view` as segments, the second end at the nearest image; the same test
/// as the world's edge count (`lo² ≤ d² ≤ hi²` on the f32 torus offsets).
pub fn edge_segments(
    view: &AgentView<'_>,
    torus: &Torus,
    band: (f32, f32),
) -> Vec<[(f64, f64); 2]> {
    let (lo2, hi2) = (band.0 * band.0, band.1 * band.1);
    let n = view.x.len();
    let mut out = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let dx = torus.fold(view.x[j], view.x[i]);
            let dy = torus.fold(view.y[j], view.y[i]);
            let d2 = dx * dx + dy * dy;
            if (lo2..=hi2).contains(&d2) {
                let a = (view.x[i] as f64, view.y[i] as f64);
                out.push([a, (a.0 + dx as f64, a.1 + dy as f64)]);
            }
        }
    }
    out
}

fn scene(env: &PaperEnv, spec: &WorldSpec, step: usize, seed: u64) -> (Scene, FrameStats) {
    let view = env.view();
    let torus = Torus::new(spec.side);
    let edges = edge_segments(&view, &torus, spec.edge_band);
    let localized = view.localized.iter().filter(|&&l| l).count();
    let graph = spec.task == TaskKind::Graph;
    let robots = (0..view.x.len())
        .map(|i| Mark {
            pos: (view.x[i] as f64, view.y[i] as f64),
            heading: view.phi[i] as f64,
            tint: match (graph, view.localized[i]) {
                (true, _) => Tint::Agent,
                (false, true) => Tint::Found,
                (false, false) => Tint::Searching,
            },
        })
        .collect();
    let m = view.x.len();
    let status = if graph {
        format!("t = {step}   edges: {}", edges.len())
    } else {
        format!("t = {step}   localized: {localized}/{m}")
    };
    let half = spec.side as f64 / 2.0;
    let s = Scene {
        lo: -half,
        hi: half,
        torus: true,
        walls: false,
        unit: "units (torus)",
        comm_radius: spec.obs.comm_radius_q8 as f64 / 256.0,
        band: graph.then_some((spec.edge_band.0 as f64, spec.edge_band.1 as f64)),
        body_radius: BODY_RADIUS,
        arrow_len: ARROW_LEN,
        robots,
        edges: if graph { edges.clone() } else { Vec::new() },
        links: Vec::new(),
        target: view.target.map(|t| ((t[0] as f64, t[1] as f64), 0.45)),
        title: format!(
            "paper world, {}, {m} agents, seed {seed}",
            if graph { "graph" } else { "localization" }
        ),
        status,
        note: None,
    };
    let stats = FrameStats {
        step,
        edges: edges.len(),
        localized: (!graph).then_some(localized),
    };
    (s, stats)
}

/// Runs the episode and records its scheduled frames; returns the steps run.
pub fn run(
    bytes: &[u8],
    opts: &RenderOptions,
    rec: &mut Recorder,
    on_step: &mut dyn FnMut(),
) -> Result<usize, RenderError> {
    let view = check_image(bytes, opts.task)?;
    let meta = view.meta().clone();
    let base = WorldSpec::paper(opts.task, opts.agents);
    let spec = WorldSpec {
        obs: meta.obs,
        action: meta.action,
        horizon: opts.steps.unwrap_or(base.horizon),
        ..base
    };
    spec.validate()
        .map_err(|e| RenderError::Input(e.to_string()))?;
    let mut env = PaperEnv::new(spec, opts.seed).map_err(|e| RenderError::Input(e.to_string()))?;
    let steps = spec.horizon;
    rec.schedule(steps);
    let len = spec.input_len();
    let mut scratch = Scratch::<INT8_WIDTH>::new();
    let mut inputs = vec![0i8; spec.agents * len];
    let mut actions = vec![0.0f32; spec.agents * 2];
    if rec.wants(0) {
        let (s, st) = scene(&env, &spec, 0, opts.seed);
        rec.record(&s, st)?;
    }
    for t in 1..=steps {
        env.batch().write_histories_i8(&mut inputs);
        for (x, a) in inputs.chunks_exact(len).zip(actions.chunks_exact_mut(2)) {
            let q = forward(&view, (x, &[]), &mut scratch);
            a.copy_from_slice(&q.to_real(&meta.action));
        }
        env.step(&actions);
        on_step();
        if rec.wants(t) {
            let (s, st) = scene(&env, &spec, t, opts.seed);
            rec.record(&s, st)?;
        }
    }
    Ok(steps)
}
