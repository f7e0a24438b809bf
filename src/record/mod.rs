//! Writers of a run's files: MCAP (every episode, trajectories, logs) and Parquet tables.

mod mcap_writer;
mod parquet;
pub mod schemas;

pub use mcap_writer::{McapPosition, McapRecorder};
pub use parquet::{write_episodes, write_eval};
