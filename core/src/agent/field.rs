//! The policy field: a trained actor's action, and its critic's Q and dQ/da, with the AUV at
//! rest at offsets from a static target.
//!
//! This is where a collapsed learner shows itself: an action axis pinned at +-1 or ignoring the
//! position, actions pushing away from the target, or Q above 0, which no return reaches (every
//! SPEC reward is <= 0, so a positive Q is pure overestimation).

use super::{Actor, Critic};
use crate::env::State;
use crate::nn::Real;

/// Offsets (m) below which an axis does not count for [`FieldSummary::towards_target`].
pub const TOWARDS_MIN_OFFSET: f64 = 0.1;
/// |a| at or above which an action component counts as saturated.
pub const SATURATED: f64 = 0.99;

/// One point of the field.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FieldPoint {
    /// Target relative to the AUV, eta = (y, z) (m).
    pub eta: [f64; 2],
    /// mu(s), the deterministic action.
    pub action: [f64; 2],
    /// Q(s, mu(s)) in the learner's (scaled) reward units.
    pub q: f64,
    /// dQ/da at a = mu(s): the direction the actor is being pushed.
    pub dq_da: [f64; 2],
}

/// What the field says, in numbers.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FieldSummary {
    /// Points in the field.
    pub points: usize,
    /// Fraction of action components with |a| >= [`SATURATED`].
    pub saturated: f64,
    /// Among axes offset by at least [`TOWARDS_MIN_OFFSET`]: the fraction whose action pushes
    /// the AUV towards the target (a_i eta_i > 0). A tracker scores 1.
    pub towards_target: f64,
    /// Fraction of points with Q > 0 (impossible for an accurate critic).
    pub positive_q: f64,
    /// Smallest and largest Q.
    pub q_range: [f64; 2],
    /// Per axis, the population standard deviation of the action over the field: near 0 means
    /// the axis ignores where the target is.
    pub action_spread: [f64; 2],
}

/// The noiseless state of an AUV at rest with the target at `eta`: both observations equal
/// eta, the displacement is zero, so theta = atan2(0, 0) = 0 and v = 0.
pub fn rest_state(eta: [f64; 2]) -> State {
    [eta[0], eta[1], eta[0], eta[1], 0.0, 1.0, 0.0]
}

/// The field on the grid `offsets x offsets` (y outer, z inner).
pub fn policy_field<T: Real>(
    actor: &mut Actor<T>,
    critic: &Critic,
    critic_params: &[T],
    offsets: &[f64],
) -> Vec<FieldPoint> {
    let mut buf = critic.buffers::<T>(1);
    let mut da = [T::zero(); 2];
    let mut points = Vec::with_capacity(offsets.len() * offsets.len());
    for &y in offsets {
        for &z in offsets {
            let state = rest_state([y, z]);
            let action = actor.action(&state);
            let s = state.map(T::of_f64);
            let a = action.map(T::of_f64);
            critic.forward(critic_params, &s, &a, &mut buf);
            let q = buf.q()[0].as_f64();
            buf.q_grad_mut()[0] = T::one();
            critic.backward_action(critic_params, &s, &a, &mut buf, &mut da);
            points.push(FieldPoint {
                eta: [y, z],
                action,
                q,
                dq_da: da.map(|g| g.as_f64()),
            });
        }
    }
    points
}

/// The summary of `points` (at least one).
pub fn summarise(points: &[FieldPoint]) -> FieldSummary {
    let n = points.len() as f64;
    let components = || points.iter().flat_map(|p| p.action);
    let saturated = components().filter(|a| a.abs() >= SATURATED).count() as f64 / (2.0 * n);
    let (mut towards, mut offset_axes) = (0usize, 0usize);
    for p in points {
        for (a, e) in p.action.iter().zip(p.eta) {
            if e.abs() >= TOWARDS_MIN_OFFSET {
                offset_axes += 1;
                towards += usize::from(a * e > 0.0);
            }
        }
    }
    let spread = |axis: usize| {
        let mean = points.iter().map(|p| p.action[axis]).sum::<f64>() / n;
        let var = points
            .iter()
            .map(|p| (p.action[axis] - mean).powi(2))
            .sum::<f64>()
            / n;
        var.sqrt()
    };
    let qs = points.iter().map(|p| p.q);
    FieldSummary {
        points: points.len(),
        saturated,
        towards_target: if offset_axes == 0 {
            f64::NAN
        } else {
            towards as f64 / offset_axes as f64
        },
        positive_q: points.iter().filter(|p| p.q > 0.0).count() as f64 / n,
        q_range: [
            qs.clone().fold(f64::INFINITY, f64::min),
            qs.fold(f64::NEG_INFINITY, f64::max),
        ],
        action_spread: [spread(0), spread(1)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::{AgentConfig, Ddpg};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn point(eta: [f64; 2], action: [f64; 2], q: f64) -> FieldPoint {
        FieldPoint {
            eta,
            action,
            q,
            dq_da: [0.0; 2],
        }
    }

    #[test]
    fn summary_counts_by_hand() {
        let points = [
            point([1.0, 0.0], [1.0, 0.3], -0.5),
            point([-0.5, 0.5], [0.2, 0.995], 0.1),
            point([0.05, -1.0], [-0.4, -0.2], -0.1),
            point([0.0, 0.0], [-0.999, 0.0], 0.0),
        ];
        let s = summarise(&points);
        assert_eq!(s.points, 4);
        assert_eq!(s.saturated, 3.0 / 8.0);
        // Offset axes: (1, y) towards; (-0.5, y) away; (0.5, z) towards; (-1, z) towards.
        assert_eq!(s.towards_target, 3.0 / 4.0);
        assert_eq!(s.positive_q, 1.0 / 4.0);
        assert_eq!(s.q_range, [-0.5, 0.1]);
        let ys = [1.0, 0.2, -0.4, -0.999];
        let mean = ys.iter().sum::<f64>() / 4.0;
        let sd = (ys.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / 4.0).sqrt();
        assert!((s.action_spread[0] - sd).abs() < 1e-12);
    }

    #[test]
    fn field_gradient_matches_finite_differences_of_q() {
        let cfg = AgentConfig {
            actor_hidden: vec![8, 8],
            critic_state_hidden: vec![6],
            critic_action_hidden: vec![5],
            critic_joint_hidden: vec![7],
            output_init_limit: 0.5,
            ..AgentConfig::default()
        };
        let agent = Ddpg::<f64>::new(cfg, &mut ChaCha8Rng::seed_from_u64(3));
        let mut actor = agent.actor().clone();
        let (critic, p) = agent.critic();
        let points = policy_field(&mut actor, critic, p, &[-0.8, 0.0, 0.6]);
        assert_eq!(points.len(), 9);
        let mut buf = critic.buffers::<f64>(1);
        let mut q_at = |s: &State, a: [f64; 2]| {
            critic.forward(p, s, &a, &mut buf);
            buf.q()[0]
        };
        let h = 1e-6;
        for pt in &points {
            let s = rest_state(pt.eta);
            assert_eq!(pt.action, actor.action(&s));
            assert_eq!(pt.q, q_at(&s, pt.action));
            for axis in 0..2 {
                let (mut up, mut down) = (pt.action, pt.action);
                up[axis] += h;
                down[axis] -= h;
                let fd = (q_at(&s, up) - q_at(&s, down)) / (2.0 * h);
                assert!(
                    (fd - pt.dq_da[axis]).abs() < 1e-7 * (1.0 + fd.abs()),
                    "axis {axis} at {:?}: {fd} vs {}",
                    pt.eta,
                    pt.dq_da[axis]
                );
            }
        }
    }
}
