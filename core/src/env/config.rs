//! Constants of the REMUS tracking task (SPEC §1); every field is a spec key under `env.`.

use serde::{Deserialize, Serialize};

use super::reward::RewardReading;

/// Physical constants, target motion, start distribution, noise and reward weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// AUV mass m (kg).
    pub mass: f64,
    /// Quadratic drag Z_ww = Y_vv (kg/m).
    pub z_ww: f64,
    /// Added mass Z_wdot = Y_vdot (kg).
    pub z_wdot: f64,
    /// Lift coefficient Z_uw = Y_uv (kg/m), multiplied by the surge speed.
    pub z_uw: f64,
    /// Constant surge speed u (m/s).
    pub surge_speed: f64,
    /// Integration step (s).
    pub dt: f64,
    /// Steps per episode (a time limit, not a terminal state).
    pub steps_per_episode: usize,
    /// Saturated sway force Y_M (N).
    pub force_max_y: f64,
    /// Saturated heave force Z_M (N).
    pub force_max_z: f64,
    /// Include `Z_uw u w` in heave (false gives the paper text's literal model).
    pub include_heave_uw: bool,
    /// Probability p that the target changes speed and heading at a step.
    pub p: f64,
    /// Target speed limit v_max (m/s).
    pub target_speed_max: f64,
    /// Std of the target's speed change a_kick (m/s).
    pub target_speed_kick: f64,
    /// Std of the target's heading change b_kick (rad).
    pub target_heading_kick: f64,
    /// Training starts lie on the annulus r_min..r_max (m).
    pub start_radius_min: f64,
    /// Outer radius of the training-start annulus (m).
    pub start_radius_max: f64,
    /// Evaluation start eta0_test (m).
    pub eval_start: [f64; 2],
    /// Std of the observation noise sigma_obs (m).
    pub sigma_obs: f64,
    /// Weight of the squared distance rho1.
    pub rho1: f64,
    /// Weight of the relative speed rho2.
    pub rho2: f64,
    /// Weight of the action energy rho3.
    pub rho3: f64,
    /// Final curriculum weight kappa_final.
    pub kappa_final: f64,
    /// Episodes over which kappa ramps linearly from 0 to kappa_final.
    pub kappa_ramp_episodes: usize,
    /// The form of each reward term (issue 34); the default is SPEC §1's reading. Last: the
    /// recorded config drops it at its default, and a last key leaves the others in place.
    pub reward: RewardReading,
    /// A constant water current (m/s, ground frame, SPEC §5): the drag and lift act on the
    /// velocity relative to the water. Zero by default, which the recorded config drops.
    pub current: [f64; 2],
    /// The current's Gauss-Markov part (SPEC §5): `g_{t+1} = g_t - g_t dt / tau + sigma
    /// sqrt(dt) xi`, `g_0 = 0` in every episode, `xi` from a stream of its own; sigma in m/s
    /// per sqrt(s). 0: a constant current.
    pub current_sigma: f64,
    /// The Gauss-Markov part's time constant tau (s; ours, SPEC §5 leaves it open).
    pub current_time_constant: f64,
}

impl Default for EnvConfig {
    fn default() -> Self {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        Self {
            mass: 30.51,
            z_ww: -131.0,
            z_wdot: -35.5,
            z_uw: -28.6,
            surge_speed: 1.5,
            dt: 0.1,
            steps_per_episode: 200,
            force_max_y: 100.0,
            force_max_z: 100.0,
            include_heave_uw: true,
            p: 0.0,
            target_speed_max: 0.4,
            target_speed_kick: 0.1,
            target_heading_kick: 0.3,
            start_radius_min: 0.75,
            start_radius_max: 1.25,
            eval_start: [-h, -h],
            sigma_obs: 0.001,
            rho1: 2.0,
            rho2: 1.0,
            rho3: 1.0,
            kappa_final: 0.5,
            kappa_ramp_episodes: 200,
            reward: RewardReading::SPEC,
            current: [0.0, 0.0],
            current_sigma: 0.0,
            current_time_constant: 30.0,
        }
    }
}

impl EnvConfig {
    /// Range checks of `env.*`.
    pub fn validate(&self) -> Result<(), crate::config::ConfigError> {
        use crate::config::check;
        check(
            (0.0..=1.0).contains(&self.p),
            "env.p",
            &format!("is {}, allowed: a probability in [0, 1]", self.p),
        )?;
        check(self.dt > 0.0, "env.dt", "must be positive")?;
        check(
            self.steps_per_episode > 0,
            "env.steps_per_episode",
            "must be at least 1",
        )?;
        check(
            self.effective_mass() > 0.0,
            "env.mass",
            "mass - z_wdot must be positive",
        )?;
        check(self.sigma_obs >= 0.0, "env.sigma_obs", "must be >= 0")?;
        check(
            self.current.iter().all(|c| c.is_finite()),
            "env.current",
            "must be finite (m/s, [sway, heave])",
        )?;
        check(
            self.current_sigma >= 0.0 && self.current_sigma.is_finite(),
            "env.current_sigma",
            "must be finite and >= 0 (m/s per sqrt(s); 0: a constant current)",
        )?;
        check(
            self.current_time_constant > 0.0 && self.current_time_constant.is_finite(),
            "env.current_time_constant",
            "must be finite and > 0 (s)",
        )?;
        check(
            self.target_speed_max >= 0.0,
            "env.target_speed_max",
            "must be >= 0",
        )?;
        check(
            self.start_radius_min >= 0.0 && self.start_radius_min <= self.start_radius_max,
            "env.start_radius_min",
            "allowed: 0 <= start_radius_min <= start_radius_max",
        )?;
        check(
            (0.0..=1.0).contains(&self.kappa_final),
            "env.kappa_final",
            "allowed: [0, 1]",
        )
    }

    /// The reward weight kappa for 0-based training episode `episode`.
    pub fn kappa(&self, episode: usize) -> f64 {
        if self.kappa_ramp_episodes == 0 {
            return self.kappa_final;
        }
        self.kappa_final * (episode as f64 / self.kappa_ramp_episodes as f64).min(1.0)
    }

    /// The thrust (N, per axis) that holds the AUV still against the current: minus the drag
    /// and lift on the water's velocity relative to it, `-(Z_ww (-c)|c| + Z_uw u (-c))` (SPEC §5;
    /// 13.8 N at 0.2 m/s). Heave has no lift term without `include_heave_uw`.
    pub fn station_keeping_force(&self) -> [f64; 2] {
        let lift = [true, self.include_heave_uw].map(|on| {
            if on {
                self.z_uw * self.surge_speed
            } else {
                0.0
            }
        });
        std::array::from_fn(|i| {
            let v_r = -self.current[i];
            -(self.z_ww * v_r * v_r.abs() + lift[i] * v_r)
        })
    }

    /// Effective mass M = m - Z_wdot (kg).
    pub fn effective_mass(&self) -> f64 {
        self.mass - self.z_wdot
    }

    /// Return of an episode with sums `sums`, re-weighted at `kappa`.
    pub fn episode_return(&self, sums: &EpisodeSums, kappa: f64) -> f64 {
        -(1.0 - kappa) * self.rho1 * sums.position
            - kappa * (self.rho2 * sums.speed + self.rho3 * sums.action)
    }
}

/// Per-episode sums from which the return can be recomputed at any kappa, in the terms of the
/// reward reading that produced them (SPEC: |eta|^2, |eta_{t+1} - eta_t| / dt, |a|^2).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSums {
    /// S_pos = sum of the position term (SPEC: |eta|^2).
    pub position: f64,
    /// S_v = sum of the speed term (SPEC: |eta_{t+1} - eta_t| / dt).
    pub speed: f64,
    /// S_a = sum of the action term (SPEC: |a|^2).
    pub action: f64,
}
