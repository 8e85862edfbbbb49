//! Building one frame `[task features, histogram, previous action]`: the single place that
//! decides what the network sees at a control step, for the robot and the paper world alike.

use crate::histogram::HistogramSpec;
use crate::inference::ActionQ;
use policy_format::ObservationSpec;

/// The localization task's inputs at one step (absent for the graph task).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TargetSense {
    /// `l`: the robot has seen the target at some point (latched by the caller).
    pub localized: bool,
    /// Distance to the target in Q8 world units, if within the communication radius.
    pub target_q8: Option<u16>,
    /// `b`: a neighbour in range currently sees the target.
    pub neighbour_sees: bool,
}

/// Writes the frame for `obs` into `out[..obs.frame_len()]` (shorter `out` is filled as far as
/// it goes). `neighbours_q8` are the in-range-or-not distances to swarm members, Q8 world units.
pub fn build_frame(
    obs: &ObservationSpec,
    histogram: &HistogramSpec,
    neighbours_q8: impl IntoIterator<Item = u16>,
    target: Option<&TargetSense>,
    previous: ActionQ,
    out: &mut [i8],
) {
    out.fill(0);
    let hist_at = obs.histogram_offset();
    let act_at = obs.action_offset();
    if let Some(bins) = out.get_mut(hist_at..act_at) {
        histogram.fill(neighbours_q8, bins);
    }
    if let (Some(t), Some(features)) = (target, out.get_mut(..3)) {
        if obs.task_features >= 3 {
            features[0] = if t.localized { 127 } else { 0 };
            features[1] = match t.target_q8 {
                Some(d) => target_q(d, obs.comm_radius_q8),
                None => obs.target_absent_q(),
            };
            features[2] = if t.neighbour_sees { 127 } else { 0 };
        }
    }
    if let Some(a) = out.get_mut(act_at..act_at + 2) {
        a[0] = previous.r;
        a[1] = previous.phi;
    }
}

/// `d_T` in the frame encoding: `127 * d / radius`, saturating.
pub fn target_q(distance_q8: u16, radius_q8: u16) -> i8 {
    let q = (distance_q8 as u32 * 127 + radius_q8 as u32 / 2)
        .checked_div(radius_q8 as u32)
        .unwrap_or(127);
    q.min(127) as i8
}
