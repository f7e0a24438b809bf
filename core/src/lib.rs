//! The core of auvtrack: the REMUS vertical-plane tracking task, dense networks, the replay
//! storage and its three samplers, the DDPG learner and its training loop (the paper's
//! Algorithm 1), and evaluation episodes.
//!
//! It does no I/O, reads no clock and owns no thread; every random draw comes from a named
//! stream of the run's seed. The compiler keeps it so: polars, mcap and plotters are not in its
//! dependency tree.

// Every unsafe block says why it is sound (`cargo clippy -- -D warnings` enforces it).
#![warn(clippy::undocumented_unsafe_blocks)]

pub mod agent;
pub mod config;
pub mod env;
pub mod fpmode;
pub mod memory;
pub mod metrics;
pub mod nn;
pub mod probe;
pub mod replay;
pub mod rng;
pub mod train;
