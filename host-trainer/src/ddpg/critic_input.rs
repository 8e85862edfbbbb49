//! What the critic sees besides the joint action, and how a sampled batch is prepared for the
//! critic and the actor.
//!
//! - [`CriticInput::State`]: the guided critic `Q(s, a)` on the global state (poses): the
//!   paper's method. The state comes from the replay memory as the world wrote it.
//! - [`CriticInput::StateAndDistances`]: the guided critic on the global state with every
//!   pair's (and agent–target) distance added. The world writes those into the state too, so
//!   the batch is used as it is.
//! - [`CriticInput::Histories`]: the non-guided baseline `Q(h¹..hᴹ, a)` (Section 4.6): the
//!   critic's state is the concatenation of the agents' histories, `s ← [h¹ | … | hᴹ]`.
//!
//! The no-communication baseline masks the actor's input: every history in a batch is
//! multiplied by the mask before either network sees it.

use super::Batch;
use crate::train::policy::apply_mask;
use crate::train::CriticInput;

/// The critic's state size for `input`, in a world with `state_dim` global state values and
/// `agents` agents of `history_dim` history values each.
pub fn critic_state_dim(
    input: CriticInput,
    state_dim: usize,
    agents: usize,
    history_dim: usize,
) -> usize {
    match input {
        CriticInput::State | CriticInput::StateAndDistances => state_dim,
        CriticInput::Histories => agents * history_dim,
    }
}

/// Adapts a freshly sampled batch: masks the histories (`h` and `h'`) with `mask` when there
/// is one, then, for the non-guided critic, replaces the states `s` and `s'` by the
/// concatenated (masked) histories.
pub fn prepare(batch: &mut Batch, input: CriticInput, mask: Option<&[f32]>) {
    if let Some(mask) = mask {
        apply_mask(&mut batch.h, mask);
        apply_mask(&mut batch.h2, mask);
    }
    if input == CriticInput::Histories {
        batch.s.clone_from(&batch.h);
        batch.s2.clone_from(&batch.h2);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch() -> Batch {
        Batch {
            s: vec![9.0; 2],
            s2: vec![8.0; 2],
            h: vec![1.0, 2.0, 3.0, 4.0],
            h2: vec![5.0, 6.0, 7.0, 8.0],
            ..Batch::default()
        }
    }

    #[test]
    fn the_guided_critics_keep_the_state_and_the_non_guided_one_reads_the_histories() {
        for input in [CriticInput::State, CriticInput::StateAndDistances] {
            let mut b = batch();
            prepare(&mut b, input, None);
            assert_eq!(b, batch());
            assert_eq!(critic_state_dim(input, 7, 3, 5), 7);
        }
        let mut b = batch();
        prepare(&mut b, CriticInput::Histories, Some(&[1.0, 0.0]));
        assert_eq!(b.h, [1.0, 0.0, 3.0, 0.0]);
        assert_eq!(b.h2, [5.0, 0.0, 7.0, 0.0]);
        assert_eq!((&b.s, &b.s2), (&b.h, &b.h2));
        assert_eq!(critic_state_dim(CriticInput::Histories, 7, 3, 5), 15);
    }
}
