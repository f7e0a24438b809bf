//! auvtrack: deep reinforcement learning for AUV target tracking, reproducing Shi et al. 2022
//! (AERDPG against DDPG and PER-DDPG on a REMUS AUV in the vertical plane).
//!
//! The pure core -- [`env`], [`nn`], [`replay`], [`agent`], [`train`] -- does no I/O, reads no
//! clock and owns no thread; every random draw comes from a named stream of the run's seed.

pub mod agent;
pub mod cli;
pub mod config;
pub mod env;
pub mod experiment;
pub mod fpmode;
pub mod fsutil;
pub mod metrics;
pub mod nn;
pub mod record;
pub mod replay;
pub mod report;
pub mod rng;
pub mod train;
