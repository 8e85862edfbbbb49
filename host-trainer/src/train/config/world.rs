//! What a config implies for the world and the schedule: the paper world it trains in, the
//! swarm it evaluates on, the exploration noise at an episode.

use super::schema::{CriticInput, TrainConfig, TrainWorld};
use sim_harness::kilobot::Units;
use sim_harness::paper::{CriticState, RobotModel, WorldSpec};

impl TrainWorld {
    /// The paper world's robot model for this world, at the unit bridge of `obs`.
    pub fn robot_model(self, obs: &policy_format::ObservationSpec) -> RobotModel {
        match self {
            TrainWorld::Paper => RobotModel::NONE,
            TrainWorld::RobotModel => RobotModel::kilobot(Units::from_obs(obs).mm_per_unit as f32),
        }
    }
}

impl TrainConfig {
    /// Agents the evaluations run with: `eval_agents`, or `agents` when it is 0.
    pub fn evaluation_agents(&self) -> usize {
        if self.eval_agents == 0 {
            self.agents
        } else {
            self.eval_agents
        }
    }

    /// The paper world this run trains in, for `agents` agents (the critic state follows
    /// `critic_input`).
    pub fn world_spec(&self, agents: usize) -> WorldSpec {
        let paper = WorldSpec::paper(self.task.kind(), agents);
        WorldSpec {
            horizon: self.horizon,
            critic_state: match self.critic_input {
                CriticInput::StateAndDistances if self.critic_motors => {
                    CriticState::PosesDistancesAndMotors
                }
                CriticInput::StateAndDistances => CriticState::PosesAndDistances,
                CriticInput::State | CriticInput::Histories => CriticState::Poses,
            },
            robot: {
                let model = self.world.robot_model(&paper.obs);
                match (&self.robot_worlds, self.world) {
                    (Some(mix), TrainWorld::RobotModel) => {
                        mix.robot_model(model, Units::from_obs(&paper.obs).mm_per_unit as f32)
                    }
                    _ => model,
                }
            },
            ..paper
        }
    }
}
