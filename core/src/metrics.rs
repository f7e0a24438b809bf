//! Controller metrics of SPEC §3 (Tables 3 and 4) and summary statistics.

use serde::Serialize;

/// `dt * min{k : |x_j| <= tol * |x_0| for all j >= k}`; NaN if the series never settles
/// (its last sample is outside the band) or is empty.
pub fn settling_time(x: &[f64], dt: f64, tol: f64) -> f64 {
    let Some(&x0) = x.first() else {
        return f64::NAN;
    };
    let band = tol * x0.abs();
    match x.iter().rposition(|v| v.abs() > band) {
        None => 0.0,
        Some(last) if last + 1 == x.len() => f64::NAN,
        Some(last) => dt * (last + 1) as f64,
    }
}

/// Overshoot past zero in the direction opposite to the start: `max(0, max_k -sign(x_0) x_k)`.
pub fn overshoot(x: &[f64]) -> f64 {
    let Some(&x0) = x.first() else {
        return f64::NAN;
    };
    let sign = if x0 > 0.0 {
        1.0
    } else if x0 < 0.0 {
        -1.0
    } else {
        0.0
    };
    x.iter().fold(0.0_f64, |m, &v| m.max(-sign * v))
}

/// Mean |x| over the last `n` samples (all of them if fewer).
pub fn steady_state_error(x: &[f64], n: usize) -> f64 {
    let tail = &x[x.len().saturating_sub(n)..];
    mean(tail.iter().map(|v| v.abs()))
}

/// Mean and population variance of |x_k| for k in `from..=to` (clamped to the series).
pub fn windowed_abs(x: &[f64], from: usize, to: usize) -> (f64, f64) {
    let to = to.min(x.len().saturating_sub(1));
    if from > to {
        return (f64::NAN, f64::NAN);
    }
    let w: Vec<f64> = x[from..=to].iter().map(|v| v.abs()).collect();
    (mean(w.iter().copied()), population_variance(&w))
}

/// Arithmetic mean (NaN for no values).
pub fn mean(values: impl IntoIterator<Item = f64>) -> f64 {
    let (sum, n) = values
        .into_iter()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        sum / n as f64
    }
}

/// Population variance (divides by n; NaN for no values).
pub fn population_variance(values: &[f64]) -> f64 {
    let m = mean(values.iter().copied());
    mean(values.iter().map(|v| (v - m) * (v - m)))
}

/// Linear-interpolation quantile (as numpy's default) of values; NaN if empty.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// Mean, population std, min and max of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Arithmetic mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl Summary {
    /// Summary of `values` (NaN fields when empty).
    pub fn of(values: &[f64]) -> Self {
        Self {
            mean: mean(values.iter().copied()),
            std: population_variance(values).sqrt(),
            min: values.iter().copied().reduce(f64::min).unwrap_or(f64::NAN),
            max: values.iter().copied().reduce(f64::max).unwrap_or(f64::NAN),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settling_time_of_a_sampled_first_order_decay() {
        // x_k = exp(-k dt / T): |x_k| <= 0.02 once k dt >= T ln 50 = 3.912 T.
        let (dt, tau) = (0.1, 0.5);
        let x: Vec<f64> = (0..200).map(|k| (-(k as f64) * dt / tau).exp()).collect();
        let expected_k = (tau * 50f64.ln() / dt).ceil();
        assert!((settling_time(&x, dt, 0.02) - expected_k * dt).abs() < 1e-12);
        assert_eq!(overshoot(&x), 0.0);
        assert!(steady_state_error(&x, 50) < 1e-10);
    }

    #[test]
    fn settling_time_counts_a_late_excursion_and_never_settled_is_nan() {
        let mut x = vec![1.0, 0.5, 0.01, 0.01, 0.3, 0.01, 0.0];
        assert!((settling_time(&x, 0.1, 0.02) - 0.5).abs() < 1e-12);
        x.push(0.9);
        assert!(settling_time(&x, 0.1, 0.02).is_nan());
        // x_0 itself lies outside its own band, so a series settles at k >= 1.
        assert_eq!(settling_time(&[0.01, 0.0], 0.1, 0.02), 0.1);
    }

    #[test]
    fn overshoot_of_a_series_crossing_zero() {
        // Starts at -1 (below), overshoots to +0.25.
        let x = [-1.0, -0.4, 0.1, 0.25, 0.05, -0.02, 0.0];
        assert_eq!(overshoot(&x), 0.25);
        let y = [2.0, 1.0, -0.3, -0.1];
        assert_eq!(overshoot(&y), 0.3);
    }

    #[test]
    fn windowed_mean_and_variance_of_abs() {
        let x: Vec<f64> = (0..=200)
            .map(|k| if k % 2 == 0 { 0.1 } else { -0.3 })
            .collect();
        let (m, v) = windowed_abs(&x, 50, 200);
        // 76 even (0.1) and 75 odd (0.3) samples in 50..=200.
        let em = (76.0 * 0.1 + 75.0 * 0.3) / 151.0;
        let ev = (76.0 * (0.1f64 - em).powi(2) + 75.0 * (0.3f64 - em).powi(2)) / 151.0;
        assert!((m - em).abs() < 1e-12 && (v - ev).abs() < 1e-12);
    }

    #[test]
    fn quantiles_and_summary() {
        let v = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert!((quantile(&v, 0.1) - 1.3).abs() < 1e-12);
        let s = Summary::of(&v);
        assert_eq!((s.mean, s.min, s.max), (2.5, 1.0, 4.0));
        assert!((s.std - 1.25f64.sqrt()).abs() < 1e-12);
    }
}
