//! Training (the paper's Algorithm 1) and evaluation episodes.

mod config;
mod eval;
mod record;
mod training;

pub use config::{EvalConfig, TrainConfig};
pub use eval::{evaluate, ControllerReport, EvalEpisode, EvalOptions};
pub use record::{EpisodeRecord, Level, MemoryRecorder, Recorder, StepRecord, TrajectorySource};
pub use training::{train, TrainError, Trained, TrainingState};
