//! The actor-critic learner shared by DDPG, PER-DDPG and AERDPG (they differ only in replay
//! sampling), with TD3's twin critics, target policy smoothing and delayed policy updates
//! as options, and the named learners that set them ([`Learner`]).

mod actor;
mod config;
mod critic;
mod critic_weights;
mod ddpg;
mod field;
mod learners;
mod loss;
mod packed;

pub use actor::{actor_net, Actor};
pub use config::{AgentConfig, TwinTdError};
pub use critic::{Critic, CriticBuffers};
pub use ddpg::{update_flops, Batch, Ddpg, UpdateOutcome};
pub use field::{policy_field, rest_state, summarise, FieldPoint, FieldSummary};
pub use learners::{Learner, LEARNER_KEY};
pub use loss::{BatchLoss, CriticLoss, LossKind};
