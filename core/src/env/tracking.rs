//! One episode of the vertical-plane chase: reset, step, state and reward (SPEC §1).

use nalgebra::Vector2;
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use std::f64::consts::TAU;

use super::config::{EnvConfig, EpisodeSums};
use crate::rng::{episode_stream, RunRng, Stream};

/// Length of the state vector `[obs_{t-1}, obs_t, sin theta, cos theta, v]`.
pub const STATE_DIM: usize = 7;

/// The state the agent sees.
pub type State = [f64; STATE_DIM];

/// Where an episode starts.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    strum::EnumString,
    strum::VariantNames,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Start {
    /// A random point of the training annulus.
    Train,
    /// The fixed evaluation start `eval_start`.
    Test,
}

/// What one call of [`TrackingEnv::step`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// The next state s_{t+1}.
    pub state: State,
    /// The unscaled reward r_t.
    pub reward: f64,
    /// This step's reward terms in the configured reading (SPEC: |eta|^2, speed, |a|^2), to
    /// price r_t at another kappa with
    /// [`EnvConfig::episode_return`](super::EnvConfig::episode_return).
    pub terms: EpisodeSums,
}

/// The AUV, the target, the sensor and the water. Every call takes the episode's RNG but for
/// the current's Gauss-Markov part, which draws from a stream of its own
/// ([`key_current`](TrackingEnv::key_current)), so that a current changes no other draw.
#[derive(Debug, Clone)]
pub struct TrackingEnv {
    cfg: EnvConfig,
    inv_mass: f64,
    kappa: f64,
    t: usize,
    auv_pos: Vector2<f64>,
    auv_vel: Vector2<f64>,
    target_pos: Vector2<f64>,
    target_speed: f64,
    target_heading: f64,
    /// `target_speed * (cos, sin)(heading)`, recomputed only when the target manoeuvres.
    target_vel: Vector2<f64>,
    eta: Vector2<f64>,
    obs: Vector2<f64>,
    state: State,
    sums: EpisodeSums,
    /// The SPEC reading's sums, to score any reading's episode under the SPEC reward.
    spec_sums: EpisodeSums,
    /// The current's Gauss-Markov part g_t and its stream.
    gust: Vector2<f64>,
    current_rng: RunRng,
}

impl TrackingEnv {
    /// A new environment; call [`reset`](Self::reset) before stepping.
    pub fn new(cfg: EnvConfig) -> Self {
        let inv_mass = 1.0 / cfg.effective_mass();
        Self {
            cfg,
            inv_mass,
            kappa: 0.0,
            t: 0,
            auv_pos: Vector2::zeros(),
            auv_vel: Vector2::zeros(),
            target_pos: Vector2::zeros(),
            target_speed: 0.0,
            target_heading: 0.0,
            target_vel: Vector2::zeros(),
            eta: Vector2::zeros(),
            obs: Vector2::zeros(),
            state: [0.0; STATE_DIM],
            sums: EpisodeSums::default(),
            spec_sums: EpisodeSums::default(),
            gust: Vector2::zeros(),
            current_rng: episode_stream(0, Stream::Current, 0),
        }
    }

    /// Keys the current's Gauss-Markov part for the coming episode by (`seed`, `episode`):
    /// the training loop and the evaluation call it before each reset, so that an episode's
    /// current depends on nothing else. Draws nothing without a Gauss-Markov part.
    pub fn key_current(&mut self, seed: u64, episode: u64) {
        self.current_rng = episode_stream(seed, Stream::Current, episode);
    }

    /// The water's velocity now, c_t = c + g_t (m/s, ground frame).
    pub fn current(&self) -> Vector2<f64> {
        if self.cfg.current_sigma > 0.0 {
            Vector2::from(self.cfg.current) + self.gust
        } else {
            Vector2::from(self.cfg.current)
        }
    }

    /// The configuration this environment runs.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// Starts an episode whose rewards use weight `kappa`; returns s_0.
    pub fn reset<R: Rng + ?Sized>(&mut self, start: Start, kappa: f64, rng: &mut R) -> State {
        let eta0 = match start {
            Start::Train => {
                let r = self.cfg.start_radius_min
                    + (self.cfg.start_radius_max - self.cfg.start_radius_min) * rng.random::<f64>();
                let phi = TAU * rng.random::<f64>();
                Vector2::new(r * phi.cos(), r * phi.sin())
            }
            Start::Test => Vector2::from(self.cfg.eval_start),
        };
        self.kappa = kappa;
        self.t = 0;
        self.auv_pos = Vector2::zeros();
        self.auv_vel = Vector2::zeros();
        self.target_pos = eta0;
        self.target_speed = 0.0;
        self.target_heading = TAU * rng.random::<f64>();
        self.target_vel = Vector2::zeros();
        self.eta = eta0;
        self.obs = eta0 + self.noise(rng);
        self.sums = EpisodeSums::default();
        self.spec_sums = EpisodeSums::default();
        self.gust = Vector2::zeros();
        self.state = [
            self.obs.x, self.obs.y, self.obs.x, self.obs.y, 0.0, 1.0, 0.0,
        ];
        self.state
    }

    /// Applies the normalised action (clipped to [-1, 1]) for one step.
    pub fn step<R: Rng + ?Sized>(&mut self, action: [f64; 2], rng: &mut R) -> Step {
        let cfg = &self.cfg;
        let dt = cfg.dt;
        let a = Vector2::new(action[0].clamp(-1.0, 1.0), action[1].clamp(-1.0, 1.0));

        // 1-3: acceleration from the old velocity relative to the water (SPEC §5: the current
        // is constant, so d v_r / dt = d vel / dt; at zero current v_r is vel, bit for bit),
        // then semi-implicit Euler on the ground velocity.
        let force = Vector2::new(cfg.force_max_y * a.x, cfg.force_max_z * a.y);
        let lift = cfg.z_uw * cfg.surge_speed;
        let lift = Vector2::new(lift, if cfg.include_heave_uw { lift } else { 0.0 });
        let v = self.auv_vel - self.current();
        let drag = Vector2::new(cfg.z_ww * v.x * v.x.abs(), cfg.z_ww * v.y * v.y.abs());
        let acc = (drag + lift.component_mul(&v) + force) * self.inv_mass;
        self.auv_vel += acc * dt;
        self.auv_pos += self.auv_vel * dt;

        // 4: the target manoeuvres with probability p, then moves.
        if rng.random::<f64>() < cfg.p {
            let dv: f64 = rng.sample(StandardNormal);
            let dh: f64 = rng.sample(StandardNormal);
            self.target_speed =
                (self.target_speed + cfg.target_speed_kick * dv).clamp(0.0, cfg.target_speed_max);
            self.target_heading =
                (self.target_heading + cfg.target_heading_kick * dh).rem_euclid(TAU);
            // rem_euclid can round up to exactly TAU for tiny negative inputs.
            if self.target_heading >= TAU {
                self.target_heading = 0.0;
            }
            let (s, c) = self.target_heading.sin_cos();
            self.target_vel = Vector2::new(c, s) * self.target_speed;
        }
        self.target_pos += self.target_vel * dt;
        // The water's g_t was this step's; g_{t+1} for the next.
        self.advance_current();

        // 5-6: new relative position, fresh observation noise, next state.
        let eta_prev = self.eta;
        self.eta = self.target_pos - self.auv_pos;
        let obs_prev = self.obs;
        self.obs = self.eta + self.noise(rng);
        let d = self.obs - obs_prev;
        let norm = d.norm();
        // sin/cos of atan2(d_z, d_y), with atan2(0, 0) = 0.
        let (sin_theta, cos_theta) = if norm > 0.0 {
            (d.y / norm, d.x / norm)
        } else {
            (0.0, 1.0)
        };
        self.state = [
            obs_prev.x,
            obs_prev.y,
            self.obs.x,
            self.obs.y,
            sin_theta,
            cos_theta,
            norm / dt,
        ];

        // 7: reward from true positions and the clipped action, in the configured reading.
        let cfg = &self.cfg;
        let spec = EpisodeSums {
            position: self.eta.norm_squared(),
            speed: (self.eta - eta_prev).norm() / dt,
            action: a.norm_squared(),
        };
        let terms = cfg.reward.terms(&spec);
        self.sums.position += terms.position;
        self.sums.speed += terms.speed;
        self.sums.action += terms.action;
        self.spec_sums.position += spec.position;
        self.spec_sums.speed += spec.speed;
        self.spec_sums.action += spec.action;
        let reward = -(1.0 - self.kappa) * cfg.rho1 * terms.position
            - self.kappa * (cfg.rho2 * terms.speed + cfg.rho3 * terms.action);

        self.t += 1;
        Step {
            state: self.state,
            reward,
            terms,
        }
    }

    /// g_{t+1} = g_t - g_t dt / tau + sigma sqrt(dt) xi (SPEC §5), from the current's stream.
    fn advance_current(&mut self) {
        let (sigma, tau, dt) = (
            self.cfg.current_sigma,
            self.cfg.current_time_constant,
            self.cfg.dt,
        );
        if sigma > 0.0 {
            let xi = Vector2::new(
                self.current_rng.sample(StandardNormal),
                self.current_rng.sample(StandardNormal),
            );
            self.gust += -self.gust * (dt / tau) + xi * (sigma * dt.sqrt());
        }
    }

    fn noise<R: Rng + ?Sized>(&self, rng: &mut R) -> Vector2<f64> {
        let ny: f64 = rng.sample(StandardNormal);
        let nz: f64 = rng.sample(StandardNormal);
        Vector2::new(ny, nz) * self.cfg.sigma_obs
    }

    /// The current state s_t.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Steps taken in this episode.
    pub fn steps(&self) -> usize {
        self.t
    }

    /// True relative position eta = p_target - p_auv (m).
    pub fn eta(&self) -> Vector2<f64> {
        self.eta
    }

    /// AUV position (m).
    pub fn auv_position(&self) -> Vector2<f64> {
        self.auv_pos
    }

    /// AUV velocity (sway, heave) (m/s).
    pub fn auv_velocity(&self) -> Vector2<f64> {
        self.auv_vel
    }

    /// Target position (m).
    pub fn target_position(&self) -> Vector2<f64> {
        self.target_pos
    }

    /// Target velocity (m/s).
    pub fn target_velocity(&self) -> Vector2<f64> {
        self.target_vel
    }

    /// Target speed v_obj (m/s) and heading d_obj (rad).
    pub fn target_motion(&self) -> (f64, f64) {
        (self.target_speed, self.target_heading)
    }

    /// The reward weight of this episode.
    pub fn kappa(&self) -> f64 {
        self.kappa
    }

    /// Sums of this episode so far, in the configured reward reading's terms.
    pub fn sums(&self) -> EpisodeSums {
        self.sums
    }

    /// Sums of this episode so far in the SPEC reading's terms (|eta|^2, |d eta|/dt, |a|^2),
    /// whatever `env.reward` says: an episode of any reading scored under the SPEC reward.
    pub fn spec_sums(&self) -> EpisodeSums {
        self.spec_sums
    }
}
