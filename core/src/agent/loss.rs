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
    /// This loss over a batch of `n` (each sample's share of the mean), its constants computed
    /// once for the batch.
    pub fn for_batch<T: Real>(self, n: usize) -> BatchLoss<T> {
        let scale = match self {
            // The factors in this order give the bytes DDPG always computed.
            CriticLoss::Squared => T::of_f64(2.0) * T::of_f64(1.0 / n as f64),
            CriticLoss::Huber { .. } => T::of_f64(1.0 / n as f64),
        };
        let threshold = match self {
            CriticLoss::Squared => T::zero(),
            CriticLoss::Huber { threshold } => T::of_f64(threshold),
        };
        BatchLoss {
            huber: matches!(self, CriticLoss::Huber { .. }),
            scale,
            threshold,
        }
    }
}

/// A [`CriticLoss`] over one batch.
#[derive(Debug, Clone, Copy)]
pub struct BatchLoss<T> {
    huber: bool,
    /// 2 / n for the squared error, 1 / n for Huber.
    scale: T,
    /// Huber's k.
    threshold: T,
}

impl<T: Real> BatchLoss<T> {
    /// `(loss, dloss/dQ)` of one sample of weight `w` at TD error `delta`.
    pub fn of(&self, delta: T, w: T) -> (T, T) {
        if !self.huber {
            return (w * delta * delta, -self.scale * w * delta);
        }
        let k = self.threshold;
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
        (w * loss, -self.scale * w * clipped)
    }
}
