//! Export: a trained float actor becomes a calibrated int8 policy image and the files that put
//! it on a robot, with the figures that say what quantization and the robot cost.
//!
//! [`export`] runs these steps (all deterministic from the options' seed `S`):
//! 1. **Calibration.** Noise-free float episodes of the paper world (world streams
//!    `0..calibration_episodes` of seed `S ^` [`CALIBRATION_SALT`]) record the histories the
//!    actor sees; [`Calibration::record`] takes each layer's activation range over them.
//! 2. **Quantization.** [`quantize`]: int8 weights, symmetric per output channel, int32 bias,
//!    integer requantization, ELU tables (the TFLM scheme, see `policy_format::quant`).
//! 3. **Held-out figures.** Noise-free float episodes on world streams `0..eval_episodes` of
//!    seed `S` (disjoint from the calibration streams) give the float return and a held-out
//!    sample of histories; the int8 image runs the same episodes through
//!    `firmware::inference::forward` for the int8 return; float and int8 actions are compared
//!    on the held-out histories. `eval --checkpoint C --seed S --episodes N` and
//!    `eval --policy P.kpol --seed S --episodes N` reproduce the two returns.
//! 4. **Firmware in the loop.** The image runs as firmware on every robot of the Kilobot world
//!    (`sim_harness::kilobot::evaluate`, [`ExportOptions::kilobot`], default
//!    `KilobotConfig::default()` with its episode length set to the paper world's horizon),
//!    `kilobot_episodes` episodes from seed `S` (`sim-harness run --seed S` gives the same).
//! 5. **Files** ([`ExportFiles`]), built in memory first so a refusal (image too large for the
//!    Kilobot region, firmware overlapping it) writes nothing.
//!
//! The export's goals are checked and reported as pass/fail ([`outcome::Goal`]): the int8
//! return at least 98 % of the float return in the paper world, and the firmware's return in
//! the Kilobot world at least 95 % of the float paper-world return ("at least `p` of `f`" is
//! `x >= f - (1 - p)|f|`, which is the plain ratio test for positive returns).

pub mod inspect;
pub mod measure;
pub use policy_files::{header, hex};
pub mod manifest;
pub mod outcome;
pub mod select;
mod table;

#[cfg(test)]
mod tests;

use crate::nn::Mlp;
use crate::train::config::TrainConfig;
use crate::train::policy::{input_mask, ActorPolicy};
use crate::BadInput;
use policy_format::quant::{quantize, quantize_bias_corrected, Calibration};
use policy_format::{ActionSpec, PolicyView};
use serde::Serialize;
use sim_harness::kilobot::{Acting, KilobotConfig};
use sim_harness::paper::WorldSpec;
use std::path::{Path, PathBuf};

pub use outcome::{ExportFigures, ExportOutcome, Goal};

/// Mixed into the seed for the calibration episodes, so they never coincide with the
/// held-out episodes of the same seed.
pub const CALIBRATION_SALT: u64 = 0xCA1B_0000_0000_0000;
/// Default calibration episodes (64 × 500 steps × 4 agents, sampled down to about
/// [`SAMPLE_HISTORIES`] histories): the activation ranges' extremes come from rare histories,
/// and more episodes see them.
pub const DEFAULT_CALIBRATION_EPISODES: usize = 64;
/// The calibrations a default export tries (episode counts; the best int8 return on the
/// validation episodes wins). Which calibration quantizes a policy best is a property of each
/// quantized network, not of the evaluation episodes, so choosing on separate episodes
/// carries over to the held-out ones.
pub const DEFAULT_CALIBRATION_SEARCH: [usize; 3] = [16, 64, 256];
/// Validation episodes per calibration candidate (int8, paper world).
pub const DEFAULT_VALIDATION_EPISODES: usize = 100;
/// Mixed into the seed for the validation episodes (distinct from the calibration and the
/// held-out episodes).
pub const VALIDATION_SALT: u64 = 0x7A11_0000_0000_0000;
/// Default held-out paper-world episodes (the paper's cross-evaluation count). Returns vary
/// widely between episodes and float and int8 trajectories part ways within an episode, so
/// the paper's 50 evaluation episodes would leave the int8/float ratio too noisy for the
/// 98 % goal; 500 pair the two returns closely enough to test it.
/// The firmware preset's export takes a few seconds; the paper preset's int8 path is scalar
/// on the host and takes many minutes: lower the counts for a quick look.
pub const DEFAULT_EVAL_EPISODES: usize = 500;
/// Default Kilobot-world episodes.
pub const DEFAULT_KILOBOT_EPISODES: usize = 100;
/// Histories kept for calibration and for the action-error figure (at most, each): every
/// `k`-th control step is kept, `k` chosen so the episodes yield about this many.
pub const SAMPLE_HISTORIES: usize = 16_384;

/// What [`export`] does.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    /// The image file (`policy.kpol`); the other files go beside it ([`ExportFiles`]).
    pub out: PathBuf,
    /// Also write `<stem>.hex`: the image at [`policy_format::KILOBOT_POLICY_ADDR`].
    pub hex: bool,
    /// Also write `<stem>.h`: the image as a C array in program memory.
    pub c_header: bool,
    /// A firmware HEX to merge with the policy into `<stem>.combined.hex` (implies `hex`).
    pub firmware_hex: Option<PathBuf>,
    /// Paper-world episodes recorded for calibration (at least 1), when `calibration_search`
    /// is empty.
    pub calibration_episodes: usize,
    /// Calibration episode counts to try, keeping the image with the best int8 return on
    /// `validation_episodes` separate episodes (empty: just `calibration_episodes`).
    pub calibration_search: Vec<usize>,
    /// Validation episodes per candidate of the search.
    pub validation_episodes: usize,
    /// Whether the int8 biases absorb the mean int8 error each layer shows on the
    /// calibration histories ([`BiasCorrection`]).
    pub bias_correction: BiasCorrection,
    /// Held-out paper-world episodes for the float and int8 returns (at least 1).
    pub eval_episodes: usize,
    /// Kilobot-world episodes of the firmware (0 skips the Kilobot figures and goal).
    pub kilobot_episodes: usize,
    /// Seed of the held-out and Kilobot episodes (calibration uses `seed ^ CALIBRATION_SALT`).
    pub seed: u64,
    /// Agents in both worlds (default: the run's).
    pub agents: Option<usize>,
    /// The Kilobot world. Its `episode_steps` is replaced by the paper world's horizon so the
    /// two returns sum over the same number of control steps.
    pub kilobot: KilobotConfig,
    /// The checkpoint the actor came from (named and hashed in the manifest).
    pub source: Option<PathBuf>,
    /// Draw progress bars on stderr.
    pub progress: bool,
}

/// Bias correction in the export.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BiasCorrection {
    /// Each calibration with and without the correction, keeping the image that validates
    /// best: on some policies the correction, fitted to the mean error, costs return.
    #[default]
    Search,
    /// Always correct (the images shipped before the search tried plain ones were made so).
    On,
    /// Plain quantization only, for comparison.
    Off,
}

impl ExportOptions {
    /// The defaults, writing the image to `out`.
    pub fn new(out: impl Into<PathBuf>) -> Self {
        ExportOptions {
            out: out.into(),
            hex: false,
            c_header: false,
            firmware_hex: None,
            calibration_episodes: DEFAULT_CALIBRATION_EPISODES,
            calibration_search: DEFAULT_CALIBRATION_SEARCH.to_vec(),
            validation_episodes: DEFAULT_VALIDATION_EPISODES,
            bias_correction: BiasCorrection::Search,
            eval_episodes: DEFAULT_EVAL_EPISODES,
            kilobot_episodes: DEFAULT_KILOBOT_EPISODES,
            seed: 0,
            agents: None,
            kilobot: KilobotConfig::default(),
            source: None,
            progress: false,
        }
    }

    /// What `train` exports at the end of a run: every file, the defaults for a real run,
    /// and small counts (2 calibration, 4 held-out, 1 Kilobot episode) for a smoke run of
    /// fewer than [`QUICK_RUN_EPISODES`] episodes, so `train --episodes 2` stays quick.
    pub fn after_training(run_dir: &Path, cfg: &TrainConfig, source: PathBuf) -> Self {
        let mut o = ExportOptions::new(run_dir.join("policy.kpol"));
        o.hex = true;
        o.c_header = true;
        o.source = Some(source);
        o.progress = true;
        if cfg.episodes < QUICK_RUN_EPISODES {
            (o.calibration_episodes, o.eval_episodes, o.kilobot_episodes) = (2, 4, 1);
            o.calibration_search.clear();
        }
        o
    }
}

/// Runs of fewer episodes than this are smoke runs: `train` exports them with small counts.
pub const QUICK_RUN_EPISODES: usize = 200;

/// The files of an export, all beside the image: for `--out DIR/policy.kpol` they are
/// `DIR/policy.kpol`, `policy.report.json` (the [`ExportOutcome`]), `policy.manifest.json`
/// ([`manifest::Manifest`]), and when asked `policy.hex`, `policy.combined.hex`, `policy.h`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExportFiles {
    /// The image.
    pub policy: PathBuf,
    /// The export report (JSON).
    pub report: PathBuf,
    /// The manifest (JSON).
    pub manifest: PathBuf,
    /// Intel HEX of the image at the Kilobot policy region.
    pub hex: Option<PathBuf>,
    /// The firmware's HEX merged with the policy's.
    pub combined_hex: Option<PathBuf>,
    /// The C header.
    pub header: Option<PathBuf>,
}

impl ExportFiles {
    /// The file names for `opts`.
    pub fn for_options(opts: &ExportOptions) -> Self {
        let out = &opts.out;
        let hex = opts.hex || opts.firmware_hex.is_some();
        ExportFiles {
            policy: out.clone(),
            report: sibling(out, "report.json"),
            manifest: sibling(out, "manifest.json"),
            hex: hex.then(|| sibling(out, "hex")),
            combined_hex: opts
                .firmware_hex
                .as_ref()
                .map(|_| sibling(out, "combined.hex")),
            header: opts.c_header.then(|| sibling(out, "h")),
        }
    }
}

/// `dir/stem.kpol` → `dir/stem.<ext>`.
fn sibling(out: &Path, ext: &str) -> PathBuf {
    out.with_extension(ext)
}

/// The world calibration and both paper-world evaluations use: the paper's task and swarm
/// with the run's horizon, without the robot model a `world = "robot-model"` run trained with
/// (the export's goals compare against the paper world; the Kilobot world is measured apart).
pub fn export_world(cfg: &TrainConfig, agents: usize) -> WorldSpec {
    WorldSpec {
        robot: sim_harness::paper::RobotModel::NONE,
        ..cfg.world_spec(agents)
    }
}

/// `base` with its episode length set to `spec`'s horizon, so a Kilobot-world return sums over
/// as many control steps as the paper-world return it is compared with.
pub fn kilobot_for(base: KilobotConfig, spec: &WorldSpec) -> anyhow::Result<KilobotConfig> {
    Ok(KilobotConfig {
        episode_steps: u32::try_from(spec.horizon)?,
        ..base
    })
}

/// Calibrates `actor` on `histories` (`[n][input_len]`, the float inputs) and quantizes it into
/// image bytes for `spec`'s observation and the paper's action bounds, with the biases
/// corrected on the same histories when `bias_correction`
/// ([`policy_format::quant::quantize_bias_corrected`]).
pub fn quantize_actor(
    actor: &Mlp,
    spec: &WorldSpec,
    histories: &[f32],
    bias_correction: bool,
) -> anyhow::Result<Vec<u8>> {
    let mut images = quantize_actor_each(actor, spec, histories, &[bias_correction])?;
    Ok(images.remove(0))
}

/// [`quantize_actor`] once per entry of `corrections`, on one calibration of `histories`.
fn quantize_actor_each(
    actor: &Mlp,
    spec: &WorldSpec,
    histories: &[f32],
    corrections: &[bool],
) -> anyhow::Result<Vec<Vec<u8>>> {
    let float = actor.to_float_mlp();
    let len = spec.input_len();
    let reads = float.input_len(spec.obs.history as usize);
    anyhow::ensure!(
        reads == len,
        "the actor takes {reads} inputs, the world's history has {len}"
    );
    let calibration = Calibration::record(&float, histories.chunks_exact(len));
    corrections
        .iter()
        .map(|&bias_correction| {
            let image = if bias_correction {
                quantize_bias_corrected(
                    &float,
                    spec.task,
                    (spec.obs, ActionSpec::PAPER),
                    &calibration,
                    histories.chunks_exact(len),
                )
            } else {
                quantize(&float, spec.task, spec.obs, ActionSpec::PAPER, &calibration)
            }
            .map_err(|e| anyhow::anyhow!("quantizing the actor: {e}"))?;
            image
                .to_bytes()
                .map_err(|e| anyhow::anyhow!("writing the image: {e}"))
        })
        .collect()
}

/// Exports `actor` (trained with `cfg`) as `opts` says: calibrates, quantizes, measures, writes
/// the files and returns the report (also written as JSON beside the image).
pub fn export(
    actor: &Mlp,
    cfg: &TrainConfig,
    opts: &ExportOptions,
) -> anyhow::Result<ExportOutcome> {
    if opts.calibration_episodes == 0
        || opts.eval_episodes == 0
        || opts.agents == Some(0)
        || opts.calibration_search.contains(&0)
        || (opts.calibration_search.len() > 1 && opts.validation_episodes == 0)
    {
        return Err(BadInput(
            "calibration, validation and evaluation episodes and agents must be at least 1".into(),
        )
        .into());
    }
    for (what, n) in [
        ("calibration episodes", opts.calibration_episodes),
        ("--validation-episodes", opts.validation_episodes.max(1)),
        ("--eval-episodes", opts.eval_episodes),
        ("--kilobot-episodes", opts.kilobot_episodes.max(1)),
    ]
    .into_iter()
    .chain(
        opts.calibration_search
            .iter()
            .map(|&n| ("calibration episodes", n)),
    ) {
        crate::limits::check_count(what, n, crate::limits::MAX_EPISODES)?;
    }
    let agents = opts.agents.unwrap_or(cfg.agents);
    crate::limits::check_agents("--agents", agents)?;
    refuse_untrained(actor)?;
    let spec = export_world(cfg, agents);
    spec.validate()
        .map_err(|e| BadInput(format!("the world of {agents} agents: {e}")))?;
    let firmware_hex = match &opts.firmware_hex {
        Some(p) => Some(read_firmware_hex(p)?),
        None => None,
    };
    let mut policy = ActorPolicy::new(actor.clone(), input_mask(&spec.obs, cfg.observation));
    let bars = measure::Bars::new(opts.progress);

    let calibration_seed = opts.seed ^ CALIBRATION_SALT;
    let candidates = match opts.calibration_search.as_slice() {
        [] => vec![opts.calibration_episodes],
        c => c.to_vec(),
    };
    // Corrected first, so a tie keeps the correction.
    let corrections: &[bool] = match opts.bias_correction {
        BiasCorrection::Search => &[true, false],
        BiasCorrection::On => &[true],
        BiasCorrection::Off => &[false],
    };
    let searching = candidates.len() * corrections.len() > 1;
    // (episodes, correction, image, histories, validation return) of the best so far.
    let mut chosen: Option<(usize, bool, Vec<u8>, usize, f64)> = None;
    let mut search = Vec::new();
    for &n in &candidates {
        let (_, calib) = measure::float_episodes(
            spec,
            &mut policy,
            (n, calibration_seed),
            SAMPLE_HISTORIES,
            &bars.paper("calibrate", spec, n)?,
        )?;
        let histories = calib.len() / spec.input_len();
        let images = quantize_actor_each(actor, &spec, &calib, corrections)?;
        for (&bias_correction, bytes) in corrections.iter().zip(images) {
            let score = if searching {
                let view =
                    PolicyView::parse(bytes.as_slice()).map_err(|e| anyhow::anyhow!("{e}"))?;
                let r = measure::int8_episodes(
                    spec,
                    &view,
                    (opts.validation_episodes, opts.seed ^ VALIDATION_SALT),
                    &bars.paper("validate", spec, opts.validation_episodes)?,
                )?;
                search.push(outcome::CalibrationTrial {
                    calibration_episodes: n,
                    bias_correction,
                    validation_int8_return: r.mean_return(),
                });
                r.mean_return()
            } else {
                0.0
            };
            if chosen.as_ref().is_none_or(|c| score > c.4) {
                chosen = Some((n, bias_correction, bytes, histories, score));
            }
        }
    }
    let (chosen_episodes, chosen_correction, bytes, calibration_histories, _) =
        chosen.expect("at least one calibration candidate");
    let view = PolicyView::parse(bytes.as_slice()).map_err(|e| anyhow::anyhow!("{e}"))?;

    let (float_report, held_out) = measure::float_episodes(
        spec,
        &mut policy,
        (opts.eval_episodes, opts.seed),
        SAMPLE_HISTORIES,
        &bars.paper("float", spec, opts.eval_episodes)?,
    )?;
    let int8_report = measure::int8_episodes(
        spec,
        &view,
        (opts.eval_episodes, opts.seed),
        &bars.paper("int8", spec, opts.eval_episodes)?,
    )?;
    let action_error = measure::action_error(&mut policy, &view, &held_out)?;
    let kilobot_cfg = kilobot_for(opts.kilobot, &spec)?;
    let kilobot = match opts.kilobot_episodes {
        0 => None,
        n => {
            let steps = kilobot_cfg.episode_steps;
            let run = |acting, what| {
                let bar = bars.kilobot(what, n, steps)?;
                measure::kilobot_episodes(&bytes, acting, &kilobot_cfg, spec, (n, opts.seed), &bar)
            };
            let mut k = run(Acting::Firmware, "kilobot")?;
            let float = run(Acting::Float(&actor.to_float_mlp()), "float kb")?;
            k.float_return = Some((float.mean_return, float.std_return));
            k.to_float_kilobot = outcome::ratio(k.mean_return, float.mean_return);
            Some(k)
        }
    };
    let calibration = outcome::CalibrationChoice {
        episodes: chosen_episodes,
        seed: calibration_seed,
        histories: calibration_histories,
        bias_correction: chosen_correction,
        search,
    };
    let figures = ExportFigures::new(
        cfg,
        agents,
        opts,
        calibration,
        action_error,
        (&float_report, &int8_report),
        kilobot,
    );
    let files = ExportFiles::for_options(opts);
    let summary = inspect::summarize(&bytes).map_err(|e| anyhow::anyhow!("{e}"))?;
    let report = ExportOutcome {
        files: files.clone(),
        image: summary.clone(),
        figures,
    };

    // Every output in memory first: a refusal writes nothing.
    let mut outputs: Vec<(PathBuf, Vec<u8>)> = vec![(files.policy.clone(), bytes.clone())];
    if let Some(path) = &files.hex {
        outputs.push((path.clone(), hex::image_hex(&bytes)?.into_bytes()));
    }
    if let (Some(path), Some(text)) = (&files.combined_hex, &firmware_hex) {
        let source = opts
            .firmware_hex
            .as_deref()
            .unwrap_or(Path::new("firmware"));
        let merged = hex::combine(text, &bytes)
            .map_err(|e| BadInput(format!("{}: {e}", source.display())))?;
        outputs.push((path.clone(), merged.into_bytes()));
    }
    if let Some(path) = &files.header {
        outputs.push((
            path.clone(),
            header::c_header(&bytes, &summary).into_bytes(),
        ));
    }
    let manifest = manifest::Manifest::new(summary, opts.source.as_deref(), &report)?;
    outputs.push((
        files.manifest.clone(),
        serde_json::to_string_pretty(&manifest)?.into_bytes(),
    ));
    outputs.push((
        files.report.clone(),
        serde_json::to_string_pretty(&report)?.into_bytes(),
    ));
    if let Some(dir) = opts.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("{}: creating the folder: {e}", dir.display()))?;
    }
    write_all_or_nothing(outputs)?;
    Ok(report)
}

/// Writes every output or none ([`policy_files::io::Outputs`]): a failure on any file (a full
/// disk, a folder in the way) removes the temporaries and the outputs already renamed.
pub fn write_all_or_nothing(outputs: Vec<(PathBuf, Vec<u8>)>) -> anyhow::Result<()> {
    let mut staged = policy_files::io::Outputs::new();
    for (path, data) in &outputs {
        staged.write(path, data)?;
    }
    Ok(staged.commit()?)
}

/// Refuses an actor with NaN or infinite parameters: it would quantize into a valid image
/// whose figures are NaN.
fn refuse_untrained(actor: &Mlp) -> anyhow::Result<()> {
    let bad = actor.params().iter().filter(|v| !v.is_finite()).count();
    if bad > 0 {
        return Err(BadInput(format!(
            "the actor holds {bad} NaN or infinite parameters of {}: not a trained network",
            actor.params().len()
        ))
        .into());
    }
    Ok(())
}

/// The text of the firmware HEX `path` for `--firmware-hex`, refused before the minutes of
/// measuring when it is not Intel HEX, holds no data, or reaches into the policy region.
fn read_firmware_hex(path: &Path) -> anyhow::Result<String> {
    let bad = |e: &dyn std::fmt::Display| BadInput(format!("{}: {e}", path.display()));
    let text = policy_files::io::read_input_text(path, policy_files::io::MAX_POLICY_FILE_BYTES)
        .map_err(|e| BadInput(e.to_string()))?;
    let memory = hex::Memory::parse(&text).map_err(|e| bad(&e))?;
    if memory.bytes.is_empty() {
        return Err(
            bad(&"holds no data records: not a firmware (give the firmware's .hex)").into(),
        );
    }
    hex::combine(&text, &[]).map_err(|e| bad(&e))?;
    Ok(text)
}
