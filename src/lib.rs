//! auvtrack: deep reinforcement learning for AUV target tracking, reproducing Shi et al. 2022
//! (AERDPG against DDPG and PER-DDPG on a REMUS AUV in the vertical plane).
//!
//! The pure core -- [`env`], [`nn`], [`replay`], [`agent`], [`train`] -- is its own crate,
//! `auvtrack-core` (no I/O, no clock, no thread, no polars), re-exported here; this crate adds
//! the experiments, the records, the report and the command line.

pub use auvtrack_core::{
    agent, config, env, fpmode, memory, metrics, nn, probe, replay, rng, train,
};

pub mod cli;
pub mod experiment;
pub mod fsutil;
pub mod record;
pub mod report;
pub mod robustness;
