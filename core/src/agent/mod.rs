//! The DDPG learner shared by DDPG, PER-DDPG and AERDPG (they differ only in replay sampling).

mod actor;
mod config;
mod critic;
mod ddpg;
mod field;
mod packed;

pub use actor::{actor_net, Actor};
pub use config::AgentConfig;
pub use critic::{Critic, CriticBuffers};
pub use ddpg::{update_flops, Batch, Ddpg, UpdateOutcome};
pub use field::{policy_field, rest_state, summarise, FieldPoint, FieldSummary};
