//! Why each controller family holds what it holds (issue 46): each controller's response read
//! off the policy itself, with the AUV at rest (`crate::agent::rest_state`). Its stiffness (the
//! force per metre of offset about the target), the offset at which its force balances a
//! steady current's drag (SPEC §5's station-keeping force), to set beside the offset the
//! evaluation measured, and the thrust its actions jitter by under sensor noise.

use std::collections::BTreeMap;
use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::format::{pretty, raw};
use super::robustness_cells::{median, PD};
use super::runs::discover;
use super::table::Table;
use crate::agent::rest_state;
use crate::env::{EnvConfig, Pd, Policy, State};
use crate::record::load_actor;

/// The offset (m) over which the stiffness is taken, either side of the target.
const STIFFNESS_STEP: f64 = 0.01;

/// Offsets (m) searched for the balance with a current, and the grid's step.
const BALANCE_RANGE: f64 = 0.6;
const BALANCE_STEP: f64 = 0.0005;

/// Noise draws a jitter is the RMS of, and their seed.
const NOISE_DRAWS: usize = 4000;
const NOISE_SEED: u64 = 46;

/// The currents across the path (m/s) whose balance offsets are shown.
pub const CURRENTS: [f64; 2] = [0.2, 0.5];

/// The sensor noises (m) whose thrust jitters are shown.
pub const NOISES: [f64; 2] = [0.01, 0.02];

/// One controller's response, in newtons and metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    /// Sway force per metre of sway offset about the target, AUV at rest (N/m).
    pub stiffness: f64,
    /// |offset| at which the sway force balances each of [`CURRENTS`] (m; NaN where the force
    /// never does within [`BALANCE_RANGE`]).
    pub balance: [f64; 2],
    /// RMS change of the sway force from the noiseless action, AUV at rest on the target, under
    /// each of [`NOISES`] (N).
    pub jitter: [f64; 2],
}

/// The state the environment builds from two noisy observations of a target at rest.
fn noisy_state(prev: [f64; 2], now: [f64; 2], dt: f64) -> State {
    let d = [now[0] - prev[0], now[1] - prev[1]];
    let norm = d[0].hypot(d[1]);
    let (sin, cos) = if norm > 0.0 {
        (d[1] / norm, d[0] / norm)
    } else {
        (0.0, 1.0)
    };
    [prev[0], prev[1], now[0], now[1], sin, cos, norm / dt]
}

/// `policy`'s response in the nominal environment `env`.
pub fn response(policy: &mut dyn Policy, env: &EnvConfig) -> Response {
    let mut rng = ChaCha8Rng::seed_from_u64(NOISE_SEED);
    let mut force = |s: &State, rng: &mut ChaCha8Rng| env.force_max_y * policy.act(s, rng)[0];
    let at = |y: f64| rest_state([y, 0.0]);
    let stiffness = (force(&at(STIFFNESS_STEP), &mut rng) - force(&at(-STIFFNESS_STEP), &mut rng))
        / (2.0 * STIFFNESS_STEP);
    // The balance nearest the target: scan outwards from 0 on both sides for the first sign
    // change of force - F, and interpolate within it.
    let balance = CURRENTS.map(|c| {
        let held = EnvConfig {
            current: [c, 0.0],
            ..env.clone()
        }
        .station_keeping_force()[0];
        let steps = (BALANCE_RANGE / BALANCE_STEP) as usize;
        let g0 = force(&at(0.0), &mut rng) - held;
        let mut best = f64::NAN;
        for side in [1.0, -1.0] {
            let mut g_prev = g0;
            for i in 1..=steps {
                let y = side * i as f64 * BALANCE_STEP;
                let g = force(&at(y), &mut rng) - held;
                if g_prev == 0.0 || g_prev.signum() != g.signum() {
                    let y_prev = y - side * BALANCE_STEP;
                    let root = y_prev + (y - y_prev) * g_prev / (g_prev - g);
                    if best.is_nan() || root.abs() < best {
                        best = root.abs();
                    }
                    break;
                }
                g_prev = g;
            }
        }
        best
    });
    let clean = force(&rest_state([0.0, 0.0]), &mut rng);
    let jitter = NOISES.map(|sigma| {
        let mut sum = 0.0;
        for _ in 0..NOISE_DRAWS {
            let mut draw = || {
                let z: f64 = StandardNormal.sample(&mut rng);
                sigma * z
            };
            let (prev, now) = ([draw(), draw()], [draw(), draw()]);
            let f = force(&noisy_state(prev, now, env.dt), &mut rng);
            sum += (f - clean).powi(2);
        }
        (sum / NOISE_DRAWS as f64).sqrt()
    });
    Response {
        stiffness,
        balance,
        jitter,
    }
}

/// Each family's controllers' responses: the PD's, and each actor's (its run directory is
/// `results/<controller>`), keyed by family.
pub fn responses(
    results: &Path,
    controllers: &[(String, String)],
) -> anyhow::Result<BTreeMap<String, Vec<Response>>> {
    let env = EnvConfig::default();
    let mut out: BTreeMap<String, Vec<Response>> = BTreeMap::new();
    let mut experiments: BTreeMap<String, Vec<super::runs::RunInfo>> = BTreeMap::new();
    for (family, controller) in controllers {
        let r = if family == PD {
            response(&mut Pd::default(), &env)
        } else {
            let (experiment, id) = controller.split_once('/').ok_or_else(|| {
                anyhow::anyhow!("controller {controller:?} is not experiment/run-id")
            })?;
            if !experiments.contains_key(experiment) {
                experiments.insert(experiment.to_string(), discover(&results.join(experiment))?);
            }
            let run = experiments[experiment]
                .iter()
                .find(|r| r.id == id)
                .ok_or_else(|| {
                    anyhow::anyhow!("{controller}: no such run under {}", results.display())
                })?;
            let cfg = run
                .config
                .as_ref()
                .ok_or_else(|| anyhow::anyhow!("{controller}: no readable config.json"))?;
            let mut actor = load_actor(&run.dir, &cfg.agent.actor_hidden)
                .map_err(|e| anyhow::anyhow!("{controller}: {e}"))?;
            response(&mut actor, &cfg.env)
        };
        out.entry(family.clone()).or_default().push(r);
    }
    Ok(out)
}

/// The table: per family, the median over its controllers of each response, beside the
/// median steady-state error the evaluation measured at the same currents (`measured`, m).
pub fn table(
    responses: &BTreeMap<String, Vec<Response>>,
    measured: &BTreeMap<String, [f64; 2]>,
    families: &[String],
) -> Table {
    let mm = |m: f64| pretty(Some(1000.0 * m), 0);
    let mut t = Table {
        headers: ["family", "controllers", "stiffness (N/m)"]
            .into_iter()
            .map(String::from)
            .chain(
                CURRENTS
                    .iter()
                    .map(|c| format!("offset at {c} m/s: force balance / measured (mm)")),
            )
            .chain(
                NOISES
                    .iter()
                    .map(|n| format!("thrust jitter at {} cm noise (N)", 100.0 * n)),
            )
            .collect(),
        csv_headers: ["family", "controllers", "stiffness"]
            .into_iter()
            .map(String::from)
            .chain(CURRENTS.iter().flat_map(|c| {
                [
                    format!("balance_offset_{c}"),
                    format!("measured_offset_{c}"),
                ]
            }))
            .chain(NOISES.iter().map(|n| format!("jitter_{n}")))
            .collect(),
        ..Table::default()
    };
    for family in families {
        let Some(rs) = responses.get(family) else {
            continue;
        };
        let of = |f: &dyn Fn(&Response) -> f64| median(&rs.iter().map(f).collect::<Vec<_>>());
        let stiffness = of(&|r| r.stiffness);
        let balance = [0, 1].map(|i| of(&|r: &Response| r.balance[i]));
        let jitter = [0, 1].map(|i| of(&|r: &Response| r.jitter[i]));
        let seen = measured.get(family).copied().unwrap_or([f64::NAN; 2]);
        let mut pretty_row = vec![
            family.clone(),
            rs.len().to_string(),
            pretty(Some(stiffness), 0),
        ];
        let mut raw_row = vec![family.clone(), rs.len().to_string(), raw(Some(stiffness))];
        for i in 0..CURRENTS.len() {
            pretty_row.push(format!("{} / {}", mm(balance[i]), mm(seen[i])));
            raw_row.extend([raw(Some(balance[i])), raw(Some(seen[i]))]);
        }
        for j in jitter {
            pretty_row.push(pretty(Some(j), 1));
            raw_row.push(raw(Some(j)));
        }
        t.pretty.push(pretty_row);
        t.raw.push(raw_row);
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pds_response_is_its_gains() {
        let env = EnvConfig::default();
        let r = response(&mut Pd::default(), &env);
        // Kp 2 /m of 100 N: 200 N/m.
        assert!((r.stiffness - 200.0).abs() < 1e-9, "{r:?}");
        // Without an integral term it holds F / (Y_M Kp) (SPEC §5).
        for (c, balance) in CURRENTS.iter().zip(r.balance) {
            let f = EnvConfig {
                current: [*c, 0.0],
                ..env.clone()
            }
            .station_keeping_force()[0];
            let want = f.abs() / 200.0;
            assert!(
                (balance - want).abs() < 1e-9,
                "{c} m/s: {balance} vs {want}"
            );
        }
        // Noise sigma on both observations: force Y_M (Kp o_t + Kd (o_t - o_prev) / dt), so
        // its RMS is Y_M sigma sqrt((Kp + Kd / dt)^2 + (Kd / dt)^2) = 100 sigma sqrt(14.5^2 +
        // 12.5^2) = 1914.4 sigma, where it does not saturate (|a| < 1 within 2.7 sigma at
        // 1 cm: 4000 draws stay within a few percent).
        let want = 100.0 * NOISES[0] * (14.5f64.powi(2) + 12.5f64.powi(2)).sqrt();
        assert!(
            (r.jitter[0] / want - 1.0).abs() < 0.05,
            "{} vs {want}",
            r.jitter[0]
        );
    }

    #[test]
    fn a_policy_that_never_balances_the_current_says_so() {
        struct Weak;
        impl Policy for Weak {
            fn act(&mut self, s: &State, _: &mut dyn rand::Rng) -> [f64; 2] {
                [0.01 * s[2].signum(), 0.0]
            }
        }
        let r = response(&mut Weak, &EnvConfig::default());
        assert!(r.balance.iter().all(|b| b.is_nan()), "{r:?}");
    }
}
