//! The controller: messages in, motor commands out.
//!
//! Between control steps it only records what it hears. When the previous action's motor
//! schedule is over it runs a control step: expire stale neighbours, build the frame
//! `[task features, histogram, previous action]`, push it into the history, run the network,
//! and plan the new action's schedule. A missing or invalid image puts it in [`Status::Fault`]:
//! motors off and a red LED blinking the fault code, forever.

use crate::frame::{build_frame, TargetSense};
use crate::hal::{Led, MotorCommand};
use crate::histogram::{mm_to_q8, HistogramSpec, MAX_BINS};
use crate::history::History;
use crate::inference::{ActionQ, Actor, Int8Network, Scratch, WeightStore};
use crate::message::{KiloMessage, Payload, FLAG_LOCALIZED, FLAG_SEES_TARGET, FLAG_TARGET_BEACON};
use crate::motion::{MotionConfig, MotorSchedule};
use crate::neighbours::NeighbourTable;
use crate::streaming;
use policy_format::{Capacity, FormatError, PolicyView, TaskKind};

/// Longest frame the controller builds (3 task features + bins + 2 action features).
const MAX_FRAME: usize = MAX_BINS + 5;

/// Settings that are the robot's, not the policy's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerConfig {
    /// This robot's id (kilolib's `kilo_uid`).
    pub robot_id: u16,
    /// Neighbours not heard for this many ticks are forgotten (default: 3 tx periods).
    pub neighbour_max_age: u32,
    /// How actions become motor phases.
    pub motion: MotionConfig,
    /// Seed of the controller's small generator (start-up delay).
    pub seed: u16,
    /// Longest random delay before the first control step, in ticks (desynchronises a swarm
    /// switched on together).
    pub start_jitter: u8,
}

impl ControllerConfig {
    /// Every field zero: the initial value of a controller built in a `static` (an all-zero
    /// controller lands in `.bss` rather than costing its size twice, in flash and in SRAM),
    /// which [`Controller::configure`] then gives its real configuration before
    /// [`Controller::load`].
    pub const ZERO: ControllerConfig = ControllerConfig {
        robot_id: 0,
        neighbour_max_age: 0,
        motion: MotionConfig {
            turn_ticks_per_step_q8: 0,
            forward_ticks_per_step_q8: 0,
            spinup_ticks: 0,
            min_period_ticks: 0,
            calibration: crate::motion::Calibration {
                turn_left: 0,
                turn_right: 0,
                straight_left: 0,
                straight_right: 0,
            },
        },
        seed: 0,
        start_jitter: 0,
    };

    /// The defaults, usable in a `static` initializer.
    pub const DEFAULT: ControllerConfig = ControllerConfig {
        robot_id: 0,
        neighbour_max_age: 48,
        motion: MotionConfig::DEFAULT,
        seed: 1,
        start_jitter: 31,
    };
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Why the robot will not run its policy. The LED blinks red `code()` times, then pauses.
///
/// `repr(C, u8)`: an explicit tag, so [`Fault::MissingImage`] is a zero byte (rather than a
/// niche value inside `FormatError`) and an empty controller is all zeros.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(C, u8)]
pub enum Fault {
    /// No image at all (empty or erased region).
    MissingImage,
    /// The image was refused.
    BadImage(FormatError),
}

impl Fault {
    /// Blink count shown on the LED.
    pub fn code(&self) -> u8 {
        match self {
            Fault::MissingImage => 1,
            Fault::BadImage(FormatError::BadMagic) => 2,
            Fault::BadImage(FormatError::UnsupportedVersion { .. }) => 3,
            Fault::BadImage(FormatError::CrcMismatch { .. }) => 4,
            Fault::BadImage(FormatError::Truncated { .. } | FormatError::TrailingBytes { .. }) => 5,
            Fault::BadImage(FormatError::CapacityExceeded { .. }) => 6,
            Fault::BadImage(FormatError::ShapeMismatch { .. } | FormatError::MalformedMeta) => 7,
        }
    }
}

/// Whether the controller runs its policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Running the policy.
    Running,
    /// Stopped for good.
    Fault(Fault),
}

/// The validated policy, if any. `repr(C, u8)`: the empty state is a zero tag byte (an
/// `Option` would put `None` in a niche of the view, a non-zero byte), so
/// [`Controller::empty`] is all zero bytes and a `static` controller lands in `.bss`.
/// The inner `Option` is only there so the view can be parsed in place
/// ([`PolicyView::parse_into`]); `Loaded(None)` exists only during `load`.
#[repr(C, u8)]
enum Slot<S> {
    Empty,
    Loaded(Option<PolicyView<S>>),
}

/// A robot's logic: up to `N` neighbours, `HIST` bytes of history, layers up to `W` wide.
///
/// Built in place: [`Controller::empty`] is a `const fn` so the robot can keep the controller
/// in a `static`, and [`Controller::load`] validates an image without moving the controller
/// (on an AVR a by-value construction costs several copies of it on a 2 KB stack).
pub struct Controller<S, const N: usize, const HIST: usize, const W: usize> {
    config: ControllerConfig,
    policy: Slot<S>,
    fault: Fault,
    /// η frames (dense actor), or η frame codes and, past them, the newest frame (streaming).
    history: History<HIST>,
    scratch: Scratch<W>,
    histogram: HistogramSpec,
    neighbours: NeighbourTable<N>,
    now: u32,
    /// Tick the current schedule started at; `None` before the first control step.
    schedule_start: Option<u32>,
    first_step_at: u32,
    schedule: MotorSchedule,
    action: ActionQ,
    localized: bool,
    sees_target: bool,
    outgoing_changed: bool,
    steps: u32,
}

impl<S: WeightStore, const N: usize, const HIST: usize, const W: usize> Controller<S, N, HIST, W> {
    /// The capacity this build can run.
    pub const CAPACITY: Capacity = Capacity {
        layers: policy_format::MAX_LAYERS,
        input: HIST,
        width: W,
        frame: MAX_FRAME,
    };

    /// Validates `image`; an invalid one leaves the controller in [`Status::Fault`].
    pub fn new(image: S, config: ControllerConfig) -> Self {
        let mut c = Self::empty(config);
        c.load(image);
        c
    }

    /// A controller without a policy (faulted: [`Fault::MissingImage`]) until [`load`](Self::load).
    /// With [`ControllerConfig::ZERO`] it is all zero bytes (a `static` of it lands in `.bss`).
    pub const fn empty(config: ControllerConfig) -> Self {
        Controller {
            config,
            policy: Slot::Empty,
            fault: Fault::MissingImage,
            history: History::empty(),
            scratch: Scratch::new(),
            histogram: HistogramSpec::ZERO,
            neighbours: NeighbourTable::new(),
            now: 0,
            schedule_start: None,
            first_step_at: 0,
            schedule: MotorSchedule::IDLE,
            action: ActionQ { r: 0, phi: 0 },
            localized: false,
            sees_target: false,
            outgoing_changed: false,
            steps: 0,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Replaces the configuration (before [`load`](Self::load), which draws the start delay).
    pub fn configure(&mut self, config: ControllerConfig) {
        self.config = config;
    }

    /// Sizes the motion schedule for the robot's own speeds (a blank or implausible value
    /// keeps that rate as configured); takes effect from the next planned step.
    pub fn set_stored_rates(&mut self, rates: crate::motion::StoredRates) {
        self.config.motion = self.config.motion.with_stored_rates(rates);
    }

    /// Validates `image` and starts over with it, in place. An invalid image leaves the robot
    /// stopped with the fault's LED code.
    pub fn load(&mut self, image: S) {
        self.policy = Slot::Empty;
        self.neighbours.clear();
        self.schedule_start = None;
        self.schedule = MotorSchedule::IDLE;
        self.action = ActionQ::default();
        self.localized = false;
        self.sees_target = false;
        self.outgoing_changed = true;
        self.steps = 0;
        let mut seed = self.config.seed | 1;
        // xorshift16: one draw for the start-up delay.
        seed ^= seed << 7;
        seed ^= seed >> 9;
        seed ^= seed << 8;
        self.first_step_at = (seed as u32 * (self.config.start_jitter as u32 + 1)) >> 16;
        if image.is_empty() || (image.byte(0) == 0xFF && image.byte(1) == 0xFF) {
            self.fault = Fault::MissingImage;
            return;
        }
        if let Err(e) = self.validate(image) {
            self.policy = Slot::Empty;
            self.fault = Fault::BadImage(e);
        }
    }

    fn validate(&mut self, image: S) -> Result<(), FormatError> {
        self.policy = Slot::Loaded(None);
        let Slot::Loaded(slot) = &mut self.policy else {
            return Err(FormatError::MalformedMeta);
        };
        let view = PolicyView::parse_into(image, slot)?;
        view.check_capacity(&Self::CAPACITY)?;
        let obs = view.meta().obs;
        // A streaming image's slots hold codes; the capacity check counted them and the
        // newest frame past them.
        let code = streaming::code_len(view);
        let slot_len = if code == 0 { obs.frame_len() } else { code };
        self.history.reset(slot_len, obs.history as usize)?;
        if code > 0 {
            streaming::fill_with_zero_frame_code(view, &mut self.history);
        }
        self.histogram = HistogramSpec::new(&obs);
        Ok(())
    }

    /// Running or faulted.
    pub fn status(&self) -> Status {
        match &self.policy {
            Slot::Loaded(Some(_)) => Status::Running,
            _ => Status::Fault(self.fault),
        }
    }

    /// The validated policy, if any.
    pub fn policy(&self) -> Option<&PolicyView<S>> {
        match &self.policy {
            Slot::Loaded(Some(view)) => Some(view),
            _ => None,
        }
    }

    /// The history the network saw at the last control step (oldest first): frames, or for
    /// a streaming image the frames' codes.
    pub fn history(&self) -> Option<&History<HIST>> {
        self.policy().map(|_| &self.history)
    }

    /// The frame built at the last control step (zeros before the first).
    pub fn newest_frame(&self) -> Option<&[i8]> {
        let view = self.policy()?;
        if streaming::code_len(view) == 0 {
            return Some(self.history.newest());
        }
        self.history.spare().get(..view.meta().obs.frame_len())
    }

    /// The action of the last control step.
    pub fn action(&self) -> ActionQ {
        self.action
    }

    /// The current motor schedule.
    pub fn schedule(&self) -> &MotorSchedule {
        &self.schedule
    }

    /// Control steps run so far.
    pub fn control_steps(&self) -> u32 {
        self.steps
    }

    /// Localization: whether this robot has latched "target found".
    pub fn localized(&self) -> bool {
        self.localized
    }

    /// Neighbours currently known.
    pub fn neighbours(&self) -> &NeighbourTable<N> {
        &self.neighbours
    }

    /// Records a decoded message from `sender` at `distance_mm` (centre to centre); our own
    /// echo is ignored (`false`).
    pub fn on_message(&mut self, sender: u16, distance_mm: u16, flags: u8) -> bool {
        if sender == self.config.robot_id && flags & FLAG_TARGET_BEACON == 0 {
            return false;
        }
        self.neighbours.record(sender, distance_mm, flags, self.now);
        true
    }

    /// Decodes and records a raw message; a corrupted, foreign-type or own one is ignored
    /// (`false`).
    pub fn on_raw_message(&mut self, msg: &KiloMessage, distance_mm: u16) -> bool {
        match msg.decode() {
            Some(p) => self.on_message(p.sender, distance_mm, p.flags),
            None => false,
        }
    }

    /// The message this robot broadcasts.
    pub fn outgoing(&self) -> KiloMessage {
        let mut flags = 0;
        if self.localized {
            flags |= FLAG_LOCALIZED;
        }
        if self.sees_target {
            flags |= FLAG_SEES_TARGET;
        }
        KiloMessage::encode(Payload {
            sender: self.config.robot_id,
            flags,
        })
    }

    /// True once after the outgoing message changed.
    pub fn take_outgoing_changed(&mut self) -> bool {
        core::mem::take(&mut self.outgoing_changed)
    }

    /// Advances to `now` (kilo_ticks): runs a control step when the last schedule is over,
    /// and returns what the motors and LED should do.
    pub fn step(&mut self, now: u32) -> MotorCommand {
        self.step_with(now, &mut Int8Network)
    }

    /// [`step`](Self::step) with `actor` in place of the image's int8 network (a host running
    /// a reference policy inside the firmware; the robot uses `step`).
    pub fn step_with<A: Actor<S>>(&mut self, now: u32, actor: &mut A) -> MotorCommand {
        self.now = now;
        if self.policy().is_none() {
            return MotorCommand {
                left: 0,
                right: 0,
                led: fault_led(self.fault.code(), now),
            };
        }
        let elapsed = match self.schedule_start {
            Some(start) => now.wrapping_sub(start),
            None if now < self.first_step_at => return self.idle(),
            None => u32::MAX,
        };
        let period = self
            .schedule
            .duration()
            .max(self.config.motion.min_period_ticks as u32);
        if elapsed >= period {
            self.control_step(actor);
            self.schedule_start = Some(now);
        }
        let elapsed = now.wrapping_sub(self.schedule_start.unwrap_or(now));
        let (left, right) = self
            .schedule
            .motors_at(elapsed, &self.config.motion.calibration);
        MotorCommand {
            left,
            right,
            led: self.status_led(),
        }
    }

    fn idle(&self) -> MotorCommand {
        MotorCommand {
            left: 0,
            right: 0,
            led: self.status_led(),
        }
    }

    fn status_led(&self) -> Led {
        let Some(view) = self.policy() else {
            return Led::RED;
        };
        match view.meta().task {
            TaskKind::Localization if self.localized => Led::GREEN,
            TaskKind::Localization => Led::RED,
            TaskKind::Graph
                if self
                    .neighbours
                    .iter()
                    .any(|n| n.flags & FLAG_TARGET_BEACON == 0) =>
            {
                Led::GREEN
            }
            TaskKind::Graph => Led::BLUE,
        }
    }

    fn control_step<A: Actor<S>>(&mut self, actor: &mut A) {
        self.neighbours
            .expire(self.now, self.config.neighbour_max_age);
        let Slot::Loaded(Some(view)) = &self.policy else {
            return;
        };
        let obs = view.meta().obs;
        let swarm = self
            .neighbours
            .iter()
            .filter(|n| n.flags & FLAG_TARGET_BEACON == 0);
        let sense = if view.meta().task == TaskKind::Localization {
            let radius_mm = obs.comm_radius_mm;
            let target = self
                .neighbours
                .iter()
                .filter(|n| n.flags & FLAG_TARGET_BEACON != 0 && n.distance_mm <= radius_mm)
                .map(|n| n.distance_mm)
                .min();
            let neighbour_sees = swarm
                .clone()
                .filter(|n| n.distance_mm <= radius_mm)
                .any(|n| n.flags & FLAG_SEES_TARGET != 0);
            let was = (self.localized, self.sees_target);
            self.sees_target = target.is_some();
            self.localized |= self.sees_target;
            self.outgoing_changed |= was != (self.localized, self.sees_target);
            Some(TargetSense {
                localized: self.localized,
                target_q8: target.map(|mm| mm_to_q8(mm, &obs)),
                neighbour_sees,
            })
        } else {
            None
        };
        let distances = swarm.map(|n| mm_to_q8(n.distance_mm, &obs));
        // One path for both layouts (the robot's flash holds one copy of the frame builder).
        // A dense image's frame is built straight into the ring slot it will occupy; a
        // streaming image's past the ring, and only its code goes into the slot. Without the
        // `streaming` feature the reader refused streaming images: the branches compile away.
        let streaming = streaming::code_len(view) > 0;
        let frame_len = obs.frame_len();
        let (frame, code_slot) = if streaming {
            let (next, spare) = self.history.next_and_spare_mut();
            (spare.get_mut(..frame_len).unwrap_or(&mut []), Some(next))
        } else {
            (self.history.next_frame_mut(), None)
        };
        build_frame(
            &obs,
            &self.histogram,
            distances,
            sense.as_ref(),
            self.action,
            frame,
        );
        if let Some(slot) = code_slot {
            streaming::encode(view, frame, slot);
        }
        self.history.advance();
        let history = self.history.as_slices();
        self.action = if streaming {
            let frame = self.history.spare().get(..frame_len).unwrap_or(&[]);
            let first = self.steps == 0;
            actor.act_on_codes(view, history, frame, first, &mut self.scratch)
        } else {
            actor.act(view, history, &mut self.scratch)
        };
        self.schedule = MotorSchedule::plan(self.action, &self.config.motion);
        self.steps = self.steps.wrapping_add(1);
    }
}

/// Red blinks: `code` flashes of 8 ticks on / 8 off, then a 32-tick pause.
pub fn fault_led(code: u8, now: u32) -> Led {
    let period = 16 * code as u32 + 32;
    let t = now.checked_rem(period).unwrap_or(0);
    if t < 16 * code as u32 && (t / 8).is_multiple_of(2) {
        Led::RED
    } else {
        Led::OFF
    }
}
