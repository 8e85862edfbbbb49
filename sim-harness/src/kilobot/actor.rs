//! The float reference in the firmware's place: [`FloatActor`] runs a float network (the
//! checkpoint an image was exported from) on the history the firmware itself built, through
//! the firmware's [`Actor`] seam.
//!
//! Everything else stays the robot's: the IR channel, neighbour table, histogram, history ring,
//! action encoding and motor schedule. Two Kilobot-world runs from the same seed, one with the
//! image's int8 network and one with its float checkpoint, therefore differ by int8 inference
//! alone; that is the comparison a firmware-in-the-loop regression test wants.

use super::hal::SharedImage;
use crate::rng::{RngCore, WorldRng};
use firmware::inference::{Actor, Scratch};
use firmware::ActionQ;
use policy_format::quant::{float_action, FloatMlp};
use policy_format::{ImageMeta, PolicyView};

/// A float network acting on the firmware's history: its input is the int8 frames
/// dequantized element by element (`q × feature_scale`, what the trainer's actor sees), its
/// output is clipped to the image's bounds and encoded as the firmware encodes an action.
#[derive(Debug, Clone)]
pub struct FloatActor {
    mlp: FloatMlp,
    input: Vec<f32>,
    /// For a streaming image, whose ring holds codes: each robot's last η frames, oldest
    /// first (all zeros at the start, as the trainer's history is).
    frames: Vec<Vec<i8>>,
    robot: usize,
}

impl FloatActor {
    /// `mlp` for images with `meta`; refused unless it reads the image's input (η frames of
    /// the image's frame) and writes a 2-element action.
    pub fn new(mlp: FloatMlp, meta: &ImageMeta) -> Result<Self, String> {
        let input = meta.obs.input_len();
        let (Some(_), Some(last)) = (mlp.layers.first(), mlp.layers.last()) else {
            return Err("the float network has no layers".into());
        };
        let reads = mlp.input_len(meta.obs.history as usize);
        if reads != input || mlp.layout != meta.layout {
            return Err(format!(
                "the float network ({}) reads {reads} inputs but the image's history ({}) has \
                 {input}",
                mlp.layout.name(),
                meta.layout.name()
            ));
        }
        if last.outputs != 2 {
            return Err(format!(
                "the float network writes {} outputs, not the 2 of an action",
                last.outputs
            ));
        }
        Ok(FloatActor {
            mlp,
            input: Vec::with_capacity(input),
            frames: Vec::new(),
            robot: 0,
        })
    }

    /// The robot the next step is for (a streaming image's frames are kept per robot).
    pub fn select_robot(&mut self, robot: usize) {
        self.robot = robot;
    }

    fn act_on_frames(&mut self, meta: &ImageMeta, (older, newer): (&[i8], &[i8])) -> ActionQ {
        self.input.clear();
        self.input.extend(
            older
                .iter()
                .chain(newer)
                .enumerate()
                .map(|(j, &q)| q as f32 * meta.obs.feature_scale(j, &meta.action)),
        );
        let [a_r, a_phi] = float_action(&self.mlp, &meta.action, &self.input);
        ActionQ::from_real(a_r, a_phi, &meta.action)
    }

    /// The network.
    pub fn mlp(&self) -> &FloatMlp {
        &self.mlp
    }
}

impl Actor<SharedImage> for FloatActor {
    fn act<const W: usize>(
        &mut self,
        view: &PolicyView<SharedImage>,
        (older, newer): (&[i8], &[i8]),
        _scratch: &mut Scratch<W>,
    ) -> ActionQ {
        self.act_on_frames(view.meta(), (older, newer))
    }

    /// A streaming image's ring holds int8 codes; the float network reads the frames, so
    /// this robot's last η frames are kept here, from `frame` at each step.
    fn act_on_codes<const W: usize>(
        &mut self,
        view: &PolicyView<SharedImage>,
        _codes: (&[i8], &[i8]),
        frame: &[i8],
        first: bool,
        _scratch: &mut Scratch<W>,
    ) -> ActionQ {
        let meta = view.meta();
        let len = meta.obs.input_len();
        if self.frames.len() <= self.robot {
            self.frames.resize(self.robot + 1, Vec::new());
        }
        let mut frames = std::mem::take(&mut self.frames[self.robot]);
        if first || frames.len() != len {
            frames.clear();
            frames.resize(len, 0);
        }
        frames.rotate_left(frame.len().min(len));
        let newest = len - frame.len().min(len);
        frames[newest..].copy_from_slice(&frame[..len - newest]);
        let action = self.act_on_frames(meta, (&frames, &[]));
        self.frames[self.robot] = frames;
        action
    }
}

/// A reference policy in the network's place, for the baselines a policy must beat: robots
/// that stand still (every action zero), or that act uniformly at random over the encoded
/// actions (`r` in `0..=127`, `phi` in `-127..=127`, the whole bounded action space).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Baseline {
    /// Every action `[0, 0]`: the firmware re-decides once per period and never moves.
    Still,
    /// Uniform random actions.
    Random,
}

impl Baseline {
    /// The name reports use (`still`, `random`).
    pub fn name(self) -> &'static str {
        match self {
            Baseline::Still => "still",
            Baseline::Random => "random",
        }
    }
}

/// What acts in the int8 network's place on every robot of a world.
#[derive(Debug, Clone)]
pub enum StandIn {
    /// A float network ([`FloatActor`]).
    Float(FloatActor),
    /// A baseline, random draws from the world's own stream (robots in id order).
    Baseline(Baseline, WorldRng),
}

impl StandIn {
    /// The robot the next step is for (see [`FloatActor::select_robot`]).
    pub fn select_robot(&mut self, robot: usize) {
        if let StandIn::Float(actor) = self {
            actor.select_robot(robot);
        }
    }

    fn baseline(baseline: Baseline, rng: &mut WorldRng) -> ActionQ {
        match baseline {
            Baseline::Still => ActionQ { r: 0, phi: 0 },
            Baseline::Random => ActionQ {
                r: (rng.next_u32() % 128) as i8,
                phi: ((rng.next_u32() % 255) as i32 - 127) as i8,
            },
        }
    }
}

impl Actor<SharedImage> for StandIn {
    fn act_on_codes<const W: usize>(
        &mut self,
        view: &PolicyView<SharedImage>,
        codes: (&[i8], &[i8]),
        frame: &[i8],
        first: bool,
        scratch: &mut Scratch<W>,
    ) -> ActionQ {
        match self {
            StandIn::Float(actor) => actor.act_on_codes(view, codes, frame, first, scratch),
            StandIn::Baseline(baseline, rng) => Self::baseline(*baseline, rng),
        }
    }

    fn act<const W: usize>(
        &mut self,
        view: &PolicyView<SharedImage>,
        history: (&[i8], &[i8]),
        scratch: &mut Scratch<W>,
    ) -> ActionQ {
        match self {
            StandIn::Float(actor) => actor.act(view, history, scratch),
            StandIn::Baseline(baseline, rng) => Self::baseline(*baseline, rng),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware::inference::{forward, Int8Network};
    use policy_format::quant::{dequantize_input, random_mlp};
    use policy_format::{ObservationSpec, TaskKind};

    fn image_and_mlp() -> (SharedImage, FloatMlp) {
        let obs = ObservationSpec::paper(TaskKind::Graph);
        let mlp = random_mlp(&obs, &[32, 16], 7);
        let bytes = crate::kilobot::image::image_from_mlp(&mlp, TaskKind::Graph, 3).unwrap();
        (SharedImage::new(&bytes), mlp)
    }

    #[test]
    fn refuses_a_network_of_the_wrong_shape() {
        let (image, mlp) = image_and_mlp();
        let view = PolicyView::parse(image.clone()).unwrap();
        let meta = view.meta().clone();
        assert!(FloatActor::new(mlp.clone(), &meta).is_ok());
        let mut narrow = mlp.clone();
        narrow.layers[0].inputs -= 1;
        let err = FloatActor::new(narrow, &meta).unwrap_err();
        assert!(err.contains("inputs"), "{err}");
        let mut wide = mlp.clone();
        wide.layers.last_mut().unwrap().outputs = 3;
        assert!(FloatActor::new(wide, &meta)
            .unwrap_err()
            .contains("outputs"));
        assert!(FloatActor::new(
            FloatMlp {
                layout: policy_format::ActorLayout::Dense,
                layers: vec![]
            },
            &meta
        )
        .is_err());
    }

    #[test]
    fn baselines_stand_still_or_cover_the_action_space() {
        let (image, _) = image_and_mlp();
        let view = PolicyView::parse(image).unwrap();
        let mut scratch = Scratch::<64>::new();
        let mut still = StandIn::Baseline(Baseline::Still, crate::rng::stream(1, 0));
        let mut random = StandIn::Baseline(Baseline::Random, crate::rng::stream(1, 0));
        let (mut lo, mut hi, mut r_max) = (0i8, 0i8, 0i8);
        for _ in 0..2_000 {
            assert_eq!(
                still.act(&view, (&[], &[]), &mut scratch),
                ActionQ { r: 0, phi: 0 }
            );
            let a = random.act(&view, (&[], &[]), &mut scratch);
            assert!((0..=127).contains(&a.r) && (-127..=127).contains(&a.phi));
            (lo, hi, r_max) = (lo.min(a.phi), hi.max(a.phi), r_max.max(a.r));
        }
        assert_eq!((lo, hi, r_max), (-127, 127, 127));
    }

    /// On the same history the float actor returns the float network's action, encoded, and
    /// that action is close to the int8 network's (same weights, quantized).
    #[test]
    fn acts_as_the_float_network_on_the_dequantized_history() {
        let (image, mlp) = image_and_mlp();
        let view = PolicyView::parse(image.clone()).unwrap();
        let meta = view.meta().clone();
        let mut actor = FloatActor::new(mlp.clone(), &meta).unwrap();
        let n = meta.obs.input_len();
        let mut scratch = Scratch::<64>::new();
        let mut worst = 0i32;
        for k in 0..50u32 {
            let q: Vec<i8> = (0..n)
                .map(|j| ((j as u32 * 37 + k * 101) % 128) as i8)
                .collect();
            let (older, newer) = q.split_at(k as usize % n);
            let got = actor.act(&view, (older, newer), &mut scratch);
            let x = dequantize_input(&meta.obs, &meta.action, &q);
            let [r, phi] = float_action(&mlp, &meta.action, &x);
            assert_eq!(got, ActionQ::from_real(r, phi, &meta.action));
            let int8 = Int8Network.act(&view, (older, newer), &mut scratch);
            assert_eq!(int8, forward(&view, (older, newer), &mut scratch));
            worst = worst.max((int8.phi as i32 - got.phi as i32).abs());
        }
        // A random network's int8 image stays within a few encoding steps of its float.
        assert!(worst <= 16, "int8 and float differ by {worst} steps");
    }
}
