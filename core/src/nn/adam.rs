//! Adam with bias correction (PyTorch's form).

use serde::{Deserialize, Serialize};

use super::Real;

/// Adam's hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f64,
    /// Decay of the first moment.
    pub beta1: f64,
    /// Decay of the second moment.
    pub beta2: f64,
    /// Added to the denominator.
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self {
            lr: 5e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// The optimiser state of one parameter vector.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Adam<T> {
    cfg: AdamConfig,
    steps: u64,
    m: Vec<T>,
    v: Vec<T>,
}

impl<T: Real> Adam<T> {
    /// Zero moments for `n` parameters.
    pub fn new(cfg: AdamConfig, n: usize) -> Self {
        Self {
            cfg,
            steps: 0,
            m: vec![T::zero(); n],
            v: vec![T::zero(); n],
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One Adam step on `params` from `grads`:
    /// `p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)`, as torch.optim.Adam.
    pub fn step(&mut self, params: &mut [T], grads: &[T]) {
        let all = [(0..params.len(), ())];
        self.step_segments(params, grads, &all, |_, _| {});
    }

    /// [`step`](Self::step) taking the parameters in `segments` (consecutive ranges covering
    /// the vector, each with a tag), calling `done(tag, params)` after each with the whole
    /// vector, that segment's part new: for work on freshly written values while they are in
    /// cache. The arithmetic of each element is the same as in `step`.
    pub fn step_segments<S: Clone>(
        &mut self,
        params: &mut [T],
        grads: &[T],
        segments: &[(std::ops::Range<usize>, S)],
        mut done: impl FnMut(S, &[T]),
    ) {
        self.steps += 1;
        let c = self.cfg;
        let t = self.steps as i32;
        let step_size = T::of_f64(c.lr / (1.0 - c.beta1.powi(t)));
        let inv_sqrt_bc2 = T::of_f64(1.0 / (1.0 - c.beta2.powi(t)).sqrt());
        let (b1, b2, eps) = (T::of_f64(c.beta1), T::of_f64(c.beta2), T::of_f64(c.eps));
        let (one_b1, one_b2) = (T::of_f64(1.0 - c.beta1), T::of_f64(1.0 - c.beta2));
        let n = params.len();
        assert!(grads.len() == n && self.m.len() == n && self.v.len() == n);
        let mut next = 0;
        for (range, tag) in segments {
            assert_eq!(range.start, next, "segments must cover the vector in order");
            next = range.end;
            let r = range.clone();
            let moments = self.m[r.clone()]
                .iter_mut()
                .zip(self.v[r.clone()].iter_mut());
            for ((p, &g), (m, v)) in params[r.clone()].iter_mut().zip(&grads[r]).zip(moments) {
                *m = b1 * *m + one_b1 * g;
                *v = b2 * *v + one_b2 * g * g;
                *p -= step_size * *m / (v.sqrt() * inv_sqrt_bc2 + eps);
            }
            done(tag.clone(), params);
        }
        assert_eq!(next, n, "segments must cover the vector");
    }
}

/// The soft (Polyak) target update `target <- target + tau (online - target)`.
pub fn soft_update<T: Real>(target: &mut [T], online: &[T], tau: f64) {
    let all = [(0..target.len(), ())];
    soft_update_segments(target, online, tau, &all, |_, _| {});
}

/// [`soft_update`] in `segments` (as [`Adam::step_segments`]), calling `done(tag, target)`
/// after each with the whole target, that segment's part new.
pub fn soft_update_segments<T: Real, S: Clone>(
    target: &mut [T],
    online: &[T],
    tau: f64,
    segments: &[(std::ops::Range<usize>, S)],
    mut done: impl FnMut(S, &[T]),
) {
    assert_eq!(target.len(), online.len());
    let tau = T::of_f64(tau);
    let mut next = 0;
    for (range, tag) in segments {
        assert_eq!(range.start, next, "segments must cover the vector in order");
        next = range.end;
        let r = range.clone();
        for (t, &p) in target[r.clone()].iter_mut().zip(&online[r]) {
            *t += tau * (p - *t);
        }
        done(tag.clone(), target);
    }
    assert_eq!(next, target.len(), "segments must cover the vector");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_adam_steps_match_hand_computation() {
        let cfg = AdamConfig {
            lr: 0.1,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        };
        let mut adam = Adam::<f64>::new(cfg, 1);
        let mut p = [1.0];
        let mut target = [0.0];
        adam.step(&mut p, &[0.5]);
        soft_update(&mut target, &p, 0.01);
        // Step 1: m = 0.05, v = 0.00025; mhat = 0.5, sqrt(vhat) = 0.5 -> p = 1 - 0.1 * 0.5/(0.5+1e-8).
        let p1 = 1.0 - 0.1 * 0.5 / (0.5 + 1e-8);
        assert!((p[0] - p1).abs() < 1e-15);
        assert!((target[0] - 0.01 * p1).abs() < 1e-15);
        adam.step(&mut p, &[-1.0]);
        // Step 2: m = 0.9*0.05 - 0.1 = -0.055, v = 0.999*0.00025 + 0.001 = 0.00124975.
        let (m, v) = (-0.055, 0.00124975);
        let mhat = m / (1.0 - 0.81);
        let vhat: f64 = v / (1.0 - 0.999f64.powi(2));
        let p2 = p1 - 0.1 * mhat / (vhat.sqrt() + 1e-8);
        assert!((p[0] - p2).abs() < 1e-14, "{} vs {}", p[0], p2);
        assert_eq!(adam.steps(), 2);
    }

    #[test]
    fn soft_update_moves_target_by_tau() {
        let p = [1.0, -2.0, 4.0];
        let mut t = [0.0, 0.0, 2.0];
        soft_update(&mut t, &p, 0.25);
        assert_eq!(t, [0.25, -0.5, 2.5]);
        // In segments: the same values, each segment reported once it is written.
        let mut t2 = [0.0, 0.0, 2.0];
        let mut seen = Vec::new();
        let segments = [(0..1, 'a'), (1..3, 'b')];
        soft_update_segments(&mut t2, &p, 0.25, &segments, |tag, t: &[f64]| {
            seen.push((tag, t.to_vec()))
        });
        assert_eq!(t2, t);
        assert_eq!(seen[0], ('a', vec![0.25, 0.0, 2.0]));
        assert_eq!(seen[1], ('b', vec![0.25, -0.5, 2.5]));
    }
}
