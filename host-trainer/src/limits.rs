//! The largest sizes a command takes: past these a run or an evaluation would take hours or
//! more memory than a workstation has, with no use the paper or the robots have for it, so
//! they are refused before any work starts, with the limit in the message.

use crate::BadInput;

/// Agents per world (the paper trains 4 to 16 agents and evaluates up to 20; the paper world
/// costs O(M²) per step).
pub const MAX_AGENTS: usize = 128;
/// Width of one hidden layer (the paper's widest is 1,024).
pub const MAX_HIDDEN_WIDTH: usize = 4096;
/// Hidden layers of one network (the paper's actor has 4).
pub const MAX_HIDDEN_LAYERS: usize = 8;
/// Parallel training environments.
pub const MAX_ENVS: usize = 1024;
/// Steps per episode (the paper: 500).
pub const MAX_HORIZON: usize = 100_000;
/// Replay memory in transitions (the paper: 500,000).
pub const MAX_REPLAY_CAPACITY: usize = 5_000_000;
/// Transitions per update (the paper: 32).
pub const MAX_BATCH: usize = 65_536;
/// Learner updates per environment step.
pub const MAX_UPDATES_PER_STEP: usize = 1_000;
/// Episodes of one evaluation, export measurement or comparison.
pub const MAX_EPISODES: usize = 1_000_000;

/// `Err` naming `what` (a flag or field) unless `1 <= value <= max`.
pub fn check_count(what: &str, value: usize, max: usize) -> anyhow::Result<()> {
    if value == 0 {
        return Err(BadInput(format!("{what} = 0: must be at least 1 (at most {max})")).into());
    }
    if value > max {
        return Err(BadInput(format!(
            "{what} = {value}: more than the {max} this command takes"
        ))
        .into());
    }
    Ok(())
}

/// [`check_count`] for an agent count.
pub fn check_agents(what: &str, agents: usize) -> anyhow::Result<()> {
    check_count(what, agents, MAX_AGENTS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_outside_one_to_the_limit_are_refused_with_the_limit_named() {
        assert!(check_agents("--agents", 1).is_ok());
        assert!(check_agents("--agents", MAX_AGENTS).is_ok());
        for n in [0, MAX_AGENTS + 1, 2000] {
            let e = check_agents("--agents", n).unwrap_err();
            assert!(e.downcast_ref::<BadInput>().is_some());
            let text = e.to_string();
            assert!(
                text.contains("--agents") && text.contains(&n.to_string()),
                "{text}"
            );
            assert!(text.contains(&MAX_AGENTS.to_string()), "{text}");
        }
    }
}
