//! A run's files: MCAP (every episode, trajectories, logs), Parquet tables and the trained
//! networks' weights.

mod mcap_writer;
mod parquet;
pub mod schemas;
mod weights;

pub use mcap_writer::{McapPosition, McapRecorder};
pub use parquet::{column, write_episodes, write_eval, write_frame};
pub use weights::{load_actor, load_critic, save_weights, WeightsError};
