//! The critic's regression loss on the TD error delta = y - Q(s, a), per sample.

use crate::nn::Real;

/// How the critic penalises a TD error. The replay's sampler chooses it (see
/// [`crate::replay::Sampler::loss`]), since LAP's sampling and its loss are one design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CriticLoss {
    /// delta^2: the mean squared TD error of DDPG, TD3, PER and AER.
    Squared,
    /// Huber with threshold `k`: delta^2 / 2 for |delta| <= k, k (|delta| - k / 2) beyond
    /// (LAP, Fujimoto et al. 2020). Its gradient is delta clipped to +-k. (LAP-PAL's code
    /// writes k |delta| beyond k, the same gradient; this form is continuous.)
    Huber {
        /// k, in the learner's (scaled) reward units.
        threshold: f64,
    },
}

impl CriticLoss {
    /// `(loss, dloss/dQ)` of one sample of weight `w` in a batch of `n` (the mean's share),
    /// at TD error `delta`.
    pub fn of<T: Real>(self, delta: T, w: T, n: usize) -> (T, T) {
        match self {
            CriticLoss::Squared => {
                // The factors in this order give the bytes DDPG always computed.
                let two_over_n = T::of_f64(2.0) * T::of_f64(1.0 / n as f64);
                (w * delta * delta, -two_over_n * w * delta)
            }
            CriticLoss::Huber { threshold } => {
                let k = T::of_f64(threshold);
                let inv_n = T::of_f64(1.0 / n as f64);
                let a = delta.abs();
                let half = T::of_f64(0.5);
                let loss = if a <= k {
                    half * delta * delta
                } else {
                    k * (a - half * k)
                };
                let clipped = if delta > k {
                    k
                } else if delta < -k {
                    -k
                } else {
                    delta
                };
                (w * loss, -inv_n * w * clipped)
            }
        }
    }
}
