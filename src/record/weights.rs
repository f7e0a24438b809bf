//! Saving and loading trained networks: raw little-endian f32 files, shapes from the config.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use crate::agent::{actor_net, Actor, AgentConfig, Critic, Ddpg};
use crate::experiment::run_dir::{ACTOR as ACTOR_FILE, CRITIC as CRITIC_FILE};

/// Why weights could not be read.
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// The file holds another number of parameters than the configured shape needs.
    #[error("{path} holds {found} parameters, but {shape} needs {expected}")]
    Shape {
        /// The file.
        path: PathBuf,
        /// Parameters found.
        found: usize,
        /// Parameters the shape needs.
        expected: usize,
        /// The configured shape, as config keys.
        shape: String,
    },
}

fn to_bytes(params: &[f32]) -> Vec<u8> {
    params.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Writes the actor and critic parameters into `dir` (each file via a temporary and a rename).
pub fn save_weights(dir: &Path, agent: &Ddpg<f32>) -> io::Result<()> {
    for (name, params) in [
        (ACTOR_FILE, &agent.actor().params[..]),
        (CRITIC_FILE, agent.critic().1),
    ] {
        crate::fsutil::write_atomic(&dir.join(name), &to_bytes(params))?;
    }
    Ok(())
}

/// Reads `expected` little-endian f32 parameters from `path`; `shape` names the config keys
/// that fixed the count, for the error.
fn read_params(path: PathBuf, expected: usize, shape: String) -> Result<Vec<f32>, WeightsError> {
    let bytes = fs::read(&path).map_err(|source| WeightsError::Io {
        path: path.clone(),
        source,
    })?;
    if bytes.len() != 4 * expected {
        return Err(WeightsError::Shape {
            path,
            found: bytes.len() / 4,
            expected,
            shape,
        });
    }
    Ok(bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// Reads the actor of hidden widths `hidden` saved in `dir`.
pub fn load_actor(dir: &Path, hidden: &[usize]) -> Result<Actor<f32>, WeightsError> {
    let net = actor_net(hidden);
    let shape = format!("agent.actor_hidden = {hidden:?}");
    let params = read_params(dir.join(ACTOR_FILE), net.num_params(), shape)?;
    Ok(Actor::new(net, params))
}

/// Reads the critic of `cfg`'s shape saved in `dir`: its layers and parameters.
pub fn load_critic(dir: &Path, cfg: &AgentConfig) -> Result<(Critic, Vec<f32>), WeightsError> {
    let critic = Critic::new(
        &cfg.critic_state_hidden,
        &cfg.critic_action_hidden,
        &cfg.critic_joint_hidden,
    );
    let shape = format!(
        "agent.critic_state_hidden = {:?}, agent.critic_action_hidden = {:?}, agent.critic_joint_hidden = {:?}",
        cfg.critic_state_hidden, cfg.critic_action_hidden, cfg.critic_joint_hidden
    );
    let params = read_params(dir.join(CRITIC_FILE), critic.num_params(), shape)?;
    Ok((critic, params))
}
