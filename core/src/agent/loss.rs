//! The critic's regression loss on the TD error delta = y - Q(s, a), per sample: a step of
//! the learner (`agent.critic_loss`), whatever the sampler that drew the batch.

use serde::{Deserialize, Serialize};

use crate::nn::Real;

/// The loss a spec names (`agent.critic_loss`); its constants come from the replay settings
/// (see `Config::critic_loss`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LossKind {
    /// The squared TD error (DDPG's, TD3's, PER's and AER's).
    Mse,
    /// Huber with threshold m = `replay.lap_min_priority` (LAP's).
    Huber,
    /// PAL, LAP's expected gradient under uniform sampling (Fujimoto, Meger and Precup 2020,
    /// SPEC §4), with LAP's m and alpha.
    Pal,
}

/// How the critic penalises a TD error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CriticLoss {
    /// delta^2: the mean squared TD error.
    Squared,
    /// Huber with threshold `k`: delta^2 / 2 for |delta| <= k, k (|delta| - k / 2) beyond
    /// (LAP, Fujimoto et al. 2020). Its gradient is delta clipped to +-k. (LAP-PAL's code
    /// writes k |delta| beyond k, the same gradient; this form is continuous.)
    Huber {
        /// k, in the learner's (scaled) reward units.
        threshold: f64,
    },
    /// PAL (SPEC §4): 0.5 delta^2 m^alpha for |delta| < m, m |delta|^(1+alpha) / (1+alpha)
    /// beyond, the batch mean divided by lambda = mean_j max(|delta_j|, m)^alpha (a constant
    /// of the batch: no gradient flows through it). Its gradient is Huber_m's times
    /// max(|delta|, m)^alpha / lambda, LAP's sampling weight.
    Pal {
        /// m, in the learner's (scaled) reward units.
        threshold: f64,
        /// LAP's priority exponent alpha.
        alpha: f64,
    },
}

impl CriticLoss {
    /// Whether [`for_batch`](Self::for_batch) reads the batch's TD errors (PAL's lambda).
    pub fn needs_td_errors(self) -> bool {
        matches!(self, CriticLoss::Pal { .. })
    }

    /// This loss over a batch of `n` (each sample's share of the mean), its constants computed
    /// once for the batch. `td_errors` holds each critic's TD errors on the batch (an empty
    /// slice counts for none), read by PAL only, which takes per sample the largest in
    /// magnitude, as LAP's priority does.
    pub fn for_batch<T: Real>(self, n: usize, td_errors: &[&[T]]) -> BatchLoss<T> {
        let inv_n = T::of_f64(1.0 / n as f64);
        match self {
            CriticLoss::Squared => BatchLoss {
                // The factors in this order give the bytes DDPG always computed.
                shape: Shape::Squared,
                scale: T::of_f64(2.0) * inv_n,
                loss_scale: T::one(),
            },
            CriticLoss::Huber { threshold } => BatchLoss {
                shape: Shape::Huber {
                    k: T::of_f64(threshold),
                },
                scale: inv_n,
                loss_scale: T::one(),
            },
            CriticLoss::Pal { threshold, alpha } => {
                let lambda = pal_lambda(td_errors, threshold, alpha);
                BatchLoss {
                    shape: Shape::Pal {
                        m: T::of_f64(threshold),
                        alpha: T::of_f64(alpha),
                        m_alpha: T::of_f64(threshold.powf(alpha)),
                    },
                    scale: T::of_f64(1.0 / (n as f64 * lambda)),
                    loss_scale: T::of_f64(1.0 / lambda),
                }
            }
        }
    }
}

/// PAL's lambda = mean_j max(|delta_j|, m)^alpha in f64, |delta_j| the largest of the
/// critics' on sample j.
fn pal_lambda<T: Real>(td_errors: &[&[T]], m: f64, alpha: f64) -> f64 {
    let critics = || td_errors.iter().filter(|d| !d.is_empty());
    let n = critics().next().map_or(0, |d| d.len());
    let larger = |j: usize| critics().map(|d| d[j].as_f64().abs()).fold(0.0, f64::max);
    (0..n).map(|j| larger(j).max(m).powf(alpha)).sum::<f64>() / n as f64
}

/// A loss's per-sample shape, with its constants in the learner's precision.
#[derive(Debug, Clone, Copy)]
enum Shape<T> {
    Squared,
    Huber { k: T },
    Pal { m: T, alpha: T, m_alpha: T },
}

/// A [`CriticLoss`] over one batch.
#[derive(Debug, Clone, Copy)]
pub struct BatchLoss<T> {
    shape: Shape<T>,
    /// The gradient's factor: 2 / n for the squared error, 1 / n for Huber, 1 / (n lambda)
    /// for PAL.
    scale: T,
    /// The loss's factor: 1 / lambda for PAL, else 1.
    loss_scale: T,
}

impl<T: Real> BatchLoss<T> {
    /// `(loss, dloss/dQ)` of one sample of weight `w` at TD error `delta`: its term of the
    /// batch's sum of losses (divided by n it is the mean the critic descends) and of that
    /// mean's gradient.
    pub fn of(&self, delta: T, w: T) -> (T, T) {
        let half = T::of_f64(0.5);
        match self.shape {
            Shape::Squared => (w * delta * delta, -self.scale * w * delta),
            Shape::Huber { k } => {
                let a = delta.abs();
                let loss = if a <= k {
                    half * delta * delta
                } else {
                    k * (a - half * k)
                };
                (w * loss, -self.scale * w * clip(delta, k))
            }
            Shape::Pal { m, alpha, m_alpha } => {
                let a = delta.abs();
                let (loss, slope) = if a < m {
                    (half * delta * delta * m_alpha, m_alpha * delta)
                } else {
                    let one = T::one();
                    let loss = m * a.powf(one + alpha) / (one + alpha);
                    (loss, m * a.powf(alpha) * delta.signum())
                };
                (w * loss * self.loss_scale, -self.scale * w * slope)
            }
        }
    }
}

/// `delta` clipped to +-k.
fn clip<T: Real>(delta: T, k: T) -> T {
    if delta > k {
        k
    } else if delta < -k {
        -k
    } else {
        delta
    }
}
