//! The replay buffer: one storage and the sampler that draws from it (Tianshou's design).
//! Storing notifies the sampler; sampling gives the batch with its slots and weights; the
//! learner's TD errors go back to the sampler as priorities.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{AnySampler, Sampler, SamplerState, Storage};
use crate::agent::Batch;
use crate::env::State;

/// A FIFO storage of transitions and its sampler `S`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReplayBuffer<S = AnySampler> {
    storage: Storage,
    sampler: S,
    indices: Vec<usize>,
    weights: Vec<f32>,
}

/// One sampled batch's slots and, where the sampler uses them, its importance weights.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// The storage slot of each batch column.
    pub indices: &'a [usize],
    /// Importance weights, largest one; None: every weight is one.
    pub weights: Option<&'a [f32]>,
}

impl<S: Sampler> ReplayBuffer<S> {
    /// An empty buffer of `capacity` transitions drawn in batches of `batch_size` by `sampler`.
    pub fn new(capacity: usize, batch_size: usize, sampler: S) -> Self {
        Self {
            storage: Storage::new(capacity),
            sampler,
            indices: vec![0; batch_size],
            weights: vec![1.0; batch_size],
        }
    }

    /// Stores one transition (reward already scaled) and tells the sampler; returns its slot.
    pub fn push(&mut self, s: &State, a: [f64; 2], r: f64, s_next: &State) -> usize {
        let slot = self.storage.push(s, a, r, s_next);
        self.sampler.on_insert(slot, self.storage.len());
        slot
    }

    /// Draws a batch into `batch` (of the buffer's batch size) from the filled slots.
    pub fn sample(&mut self, rng: &mut dyn Rng, batch: &mut Batch<f32>) -> Sample<'_> {
        let len = self.storage.len();
        self.sampler.sample(len, rng, &mut self.indices);
        self.storage.gather(&self.indices, batch);
        let weighted = self.sampler.weighted();
        if weighted {
            self.sampler
                .importance_weights(len, &self.indices, &mut self.weights);
        }
        Sample {
            indices: &self.indices,
            weights: weighted.then_some(&self.weights[..]),
        }
    }

    /// The learner's TD errors for the batch just sampled.
    pub fn update_priorities(&mut self, td_errors: &[f32]) {
        self.sampler.update_priorities(&self.indices, td_errors);
    }

    /// Called before 0-based training episode `episode` (schedules of alpha and beta).
    pub fn begin_episode(&mut self, episode: usize) {
        self.sampler.begin_episode(episode);
    }

    /// The sampler's state, for the episode's record.
    pub fn state(&self) -> SamplerState {
        self.sampler.state(self.storage.len())
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.storage.len()
    }

    /// True before the first push.
    pub fn is_empty(&self) -> bool {
        self.storage.is_empty()
    }

    /// The stored transitions.
    pub fn storage(&self) -> &Storage {
        &self.storage
    }

    /// The sampler.
    pub fn sampler(&self) -> &S {
        &self.sampler
    }
}
