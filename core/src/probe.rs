//! Does closing a small offset pay against holding it? (issue 34). The AUV starts at rest a few
//! centimetres from a static target (no sensor noise, p = 0) and the episode's remaining steps
//! are scored under one reward reading at one kappa: holding still, the SPEC PD, the best PD of
//! a gain grid (closed loop), and the best open-loop push-brake-coast action sequence of a grid
//! refined around its best point (a gradient-free optimal-control check).

use crate::env::{EnvConfig, Pd, Policy, RewardReading, Start, TrackingEnv};
use crate::rng::RunRng;

/// What one probe scores.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeSetup {
    /// The environment (its reward weights and dynamics; noise and target motion are turned off).
    pub env: EnvConfig,
    /// Steps that remain in the episode.
    pub steps: usize,
    /// Discount of the score (1: the plain sum, as a return; 0.99: the learner's objective).
    pub gamma: f64,
    /// The reward weight kappa.
    pub kappa: f64,
    /// The SPEC PD gains.
    pub pd: Pd,
}

/// One policy's score from one offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// Discounted sum of the rewards over the remaining steps (higher is better).
    pub value: f64,
    /// |eta| after the last step (m).
    pub final_offset: f64,
}

/// The best open-loop sequence: `push` for `push_steps`, then `brake` for `brake_steps`, then 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushBrake {
    /// Normalised action towards the target while pushing.
    pub push: f64,
    /// Steps of pushing.
    pub push_steps: usize,
    /// Normalised action while braking (towards the target if positive).
    pub brake: f64,
    /// Steps of braking.
    pub brake_steps: usize,
}

/// The scores of one reading at one offset.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeRow {
    /// The reward reading.
    pub reading: RewardReading,
    /// The start offset (m), on the sway axis.
    pub offset: f64,
    /// Zero action throughout.
    pub hold: Score,
    /// The SPEC PD.
    pub pd: Score,
    /// The best PD of the gain grid, with its (kp, kd).
    pub best_pd: (f64, f64, Score),
    /// The best open-loop push-brake-coast sequence.
    pub best_open_loop: (PushBrake, Score),
}

impl ProbeRow {
    /// The best closing policy found (PD family or open loop).
    pub fn best_close(&self) -> Score {
        let (a, b) = (self.best_pd.2, self.best_open_loop.1);
        if a.value >= b.value {
            a
        } else {
            b
        }
    }

    /// True if some closing policy scores above holding the offset.
    pub fn closing_pays(&self) -> bool {
        self.best_close().value > self.hold.value
    }
}

/// Scores the remaining steps of `act(t, state)` (the sway action; heave stays 0) from
/// rest at `offset` on the sway axis.
fn rollout(setup: &ProbeSetup, offset: f64, mut act: impl FnMut(usize, &[f64; 7]) -> f64) -> Score {
    let cfg = EnvConfig {
        eval_start: [offset, 0.0],
        sigma_obs: 0.0,
        p: 0.0,
        ..setup.env.clone()
    };
    let mut env = TrackingEnv::new(cfg);
    // No draw changes the episode (no noise, no target motion, a fixed start); the stream is
    // only there because the interface takes one.
    let mut rng: RunRng = rand::SeedableRng::seed_from_u64(0);
    let mut state = env.reset(Start::Test, setup.kappa, &mut rng);
    let (mut value, mut discount) = (0.0, 1.0);
    for t in 0..setup.steps {
        let a = act(t, &state);
        let step = env.step([a, 0.0], &mut rng);
        value += discount * step.reward;
        discount *= setup.gamma;
        state = step.state;
    }
    Score {
        value,
        final_offset: env.eta().norm(),
    }
}

/// The PD of gains (kp, kd) from `offset`.
fn pd_score(setup: &ProbeSetup, offset: f64, kp: f64, kd: f64) -> Score {
    let mut pd = Pd {
        kp,
        kd,
        dt: setup.env.dt,
    };
    let mut rng: RunRng = rand::SeedableRng::seed_from_u64(0);
    rollout(setup, offset, |_, s| pd.act(s, &mut rng)[0])
}

fn open_loop_score(setup: &ProbeSetup, offset: f64, p: PushBrake) -> Score {
    rollout(setup, offset, |t, _| {
        if t < p.push_steps {
            p.push
        } else if t < p.push_steps + p.brake_steps {
            p.brake
        } else {
            0.0
        }
    })
}

/// `n` values spaced evenly in log from `lo` to `hi`.
fn logspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
        .collect()
}

fn better(a: Score, b: Score) -> bool {
    a.value > b.value
}

/// The best PD of a log grid of gains (kp 0.05..50 /m, kd 0 and 0.01..50 s/m).
fn best_pd(setup: &ProbeSetup, offset: f64) -> (f64, f64, Score) {
    let kds: Vec<f64> = std::iter::once(0.0)
        .chain(logspace(0.01, 50.0, 24))
        .collect();
    let mut best = (0.0, 0.0, rollout(setup, offset, |_, _| 0.0));
    for &kp in &logspace(0.05, 50.0, 25) {
        for &kd in &kds {
            let s = pd_score(setup, offset, kp, kd);
            if better(s, best.2) {
                best = (kp, kd, s);
            }
        }
    }
    best
}

/// The best push-brake-coast sequence: a grid over the push (log 0.002..1), its length (1..45
/// steps), the brake as a multiple of the push (-3..0) and its length (0..45), then a local
/// refinement of the two actions and the two lengths around the best point.
fn best_open_loop(setup: &ProbeSetup, offset: f64) -> (PushBrake, Score) {
    let sign = offset.signum();
    let none = PushBrake {
        push: 0.0,
        push_steps: 0,
        brake: 0.0,
        brake_steps: 0,
    };
    let mut best = (none, open_loop_score(setup, offset, none));
    const LENGTHS: [usize; 12] = [1, 2, 3, 4, 6, 8, 11, 15, 20, 27, 35, 45];
    const RATIOS: [f64; 7] = [-3.0, -2.0, -1.5, -1.0, -0.75, -0.5, -0.25];
    let brakes = std::iter::once((0.0, 0)).chain(
        RATIOS
            .iter()
            .flat_map(|&r| LENGTHS.iter().map(move |&n| (r, n))),
    );
    let brakes: Vec<(f64, usize)> = brakes.collect();
    for &push in &logspace(0.002, 1.0, 12) {
        for push_steps in LENGTHS {
            for &(r, brake_steps) in &brakes {
                let p = PushBrake {
                    push: sign * push,
                    push_steps,
                    brake: (sign * push * r).clamp(-1.0, 1.0),
                    brake_steps,
                };
                let s = open_loop_score(setup, offset, p);
                if better(s, best.1) {
                    best = (p, s);
                }
            }
        }
    }
    // Refine: shrinking coordinate steps on the two actions, the lengths one step either way.
    let mut step = best.0.push.abs().max(1e-3) * 0.25;
    for _ in 0..40 {
        let mut improved = false;
        let p0 = best.0;
        let candidates = [
            PushBrake {
                push: p0.push + step,
                ..p0
            },
            PushBrake {
                push: p0.push - step,
                ..p0
            },
            PushBrake {
                brake: p0.brake + step,
                ..p0
            },
            PushBrake {
                brake: p0.brake - step,
                ..p0
            },
            PushBrake {
                push_steps: p0.push_steps + 1,
                ..p0
            },
            PushBrake {
                push_steps: p0.push_steps.saturating_sub(1),
                ..p0
            },
            PushBrake {
                brake_steps: p0.brake_steps + 1,
                ..p0
            },
            PushBrake {
                brake_steps: p0.brake_steps.saturating_sub(1),
                ..p0
            },
        ];
        for c in candidates {
            let c = PushBrake {
                push: c.push.clamp(-1.0, 1.0),
                brake: c.brake.clamp(-1.0, 1.0),
                ..c
            };
            let s = open_loop_score(setup, offset, c);
            if better(s, best.1) {
                best = (c, s);
                improved = true;
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    best
}

/// Probes one reading from one offset (m, on the sway axis).
pub fn probe(setup: &ProbeSetup, reading: RewardReading, offset: f64) -> ProbeRow {
    let setup = ProbeSetup {
        env: EnvConfig {
            reward: reading,
            ..setup.env.clone()
        },
        ..setup.clone()
    };
    ProbeRow {
        reading,
        offset,
        hold: rollout(&setup, offset, |_, _| 0.0),
        pd: pd_score(&setup, offset, setup.pd.kp, setup.pd.kd),
        best_pd: best_pd(&setup, offset),
        best_open_loop: best_open_loop(&setup, offset),
    }
}
