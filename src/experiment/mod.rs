//! Declarative experiments: a TOML spec, its expansion into runs, and the parallel runner.

pub mod checkpoint;
pub mod deadline;
pub mod plan;
pub mod provenance;
pub mod recorded;
pub mod run_dir;
pub mod runner;
pub mod shard;
pub mod spec;
pub mod stop;

pub use deadline::{parse_deadline, Deadline};
pub use plan::{expand, PlannedRun};
pub use run_dir::{RunDir, RunState};
pub use spec::{Spec, SpecError};
