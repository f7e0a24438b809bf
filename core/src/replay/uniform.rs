//! DDPG's sampler: every filled slot equally likely.

use rand::{Rng, RngExt};

use super::{Sampler, SamplerState, TdMeter};

/// Uniform sampling with replacement.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Uniform {
    td: TdMeter,
}

impl Uniform {
    /// A uniform sampler.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Sampler for Uniform {
    fn on_insert(&mut self, _slot: usize, _len: usize) {}

    fn sample(&mut self, len: usize, rng: &mut dyn Rng, indices: &mut [usize]) {
        indices
            .iter_mut()
            .for_each(|i| *i = rng.random_range(0..len));
    }

    fn update_priorities(&mut self, _indices: &[usize], td_errors: &[f32]) {
        self.td.add(td_errors);
    }

    fn begin_episode(&mut self, _episode: usize) {
        self.td.reset();
    }

    fn state(&self, _len: usize) -> SamplerState {
        SamplerState {
            mean_abs_td: self.td.mean(),
            ..Default::default()
        }
    }
}
