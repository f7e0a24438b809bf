//! What a comparison of two sets of runs can decide, one definition for every report table
//! that compares: the verdict of the interval of the probability of improvement P(X > Y),
//! whether a large effect is shown or ruled out, the smallest P the runs at hand detect, the
//! runs a side an observed P would need (a planning figure), and the family-wise reading of
//! a table whose comparisons share their runs (Holm's step-down).
//!
//! Power follows Noether (1987) for the two-sided Wilcoxon-Mann-Whitney rank test at level
//! alpha = 1 - confidence: with n and m runs a side it detects P at power 1 - beta when
//! (P - 1/2)^2 = (z_{1-alpha/2} + z_{1-beta})^2 (n + m) / (12 n m). Averaged over k strata (the
//! values of p) the variances add and divide by k^2. At 95 % and 80 % power,
//! (z + z)^2 = 7.85: 10 runs a side detect P = 0.86; P = 0.70 needs 33 a side.

/// A probability of improvement at or above this is a large effect (Bouthillier et al. 2021;
/// rliable reads P > 0.75 as a meaningful difference).
pub const LARGE_EFFECT: f64 = 0.75;

/// The power at which the detectable P and the runs needed are stated.
pub const PLANNING_POWER: f64 = 0.8;

/// The standard normal quantile (Acklam's rational approximation, relative error below
/// 1.2e-9, refined by one Halley step on the complementary error function).
pub fn normal_quantile(q: f64) -> f64 {
    if !(0.0..=1.0).contains(&q) || q.is_nan() {
        return f64::NAN;
    }
    if q == 0.0 {
        return f64::NEG_INFINITY;
    }
    if q == 1.0 {
        return f64::INFINITY;
    }
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |t: f64| {
        let r = (-2.0 * t.ln()).sqrt();
        (((((C[0] * r + C[1]) * r + C[2]) * r + C[3]) * r + C[4]) * r + C[5])
            / ((((D[0] * r + D[1]) * r + D[2]) * r + D[3]) * r + 1.0)
    };
    let x = if q < 0.02425 {
        tail(q)
    } else if q > 1.0 - 0.02425 {
        -tail(1.0 - q)
    } else {
        let t = q - 0.5;
        let r = t * t;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * t
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // One Halley step: e is the error of Phi(x) against q.
    let e = 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2) - q;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (x * x / 2.0).exp();
    x - u / (1.0 + x * u / 2.0)
}

/// (z_{1-alpha/2} + z_{power})^2 of a two-sided test at `confidence`.
fn z_squared(confidence: f64) -> f64 {
    let z = normal_quantile(1.0 - (1.0 - confidence) / 2.0) + normal_quantile(PLANNING_POWER);
    z * z
}

/// The smallest P(X > Y) above 1/2 that a two-sided rank test at `confidence` detects with
/// 80 % power, for strata of (runs of X, runs of Y) averaged with equal weight. NaN if a
/// stratum has an empty side; it may exceed 1 (no P is detectable with so few runs).
pub fn detectable_p(strata: &[(usize, usize)], confidence: f64) -> f64 {
    if strata.is_empty() || strata.iter().any(|&(n, m)| n == 0 || m == 0) {
        return f64::NAN;
    }
    let k = strata.len() as f64;
    let variance: f64 = strata
        .iter()
        .map(|&(n, m)| (n + m) as f64 / (12.0 * (n * m) as f64))
        .sum::<f64>()
        / (k * k);
    0.5 + (z_squared(confidence) * variance).sqrt()
}

/// Runs a side, in each of `strata` strata, with which a rank test at `confidence` would
/// detect a true P(X > Y) of `p` (either side of 1/2) at 80 % power: a planning figure.
/// None at P = 1/2 (no number of runs detects no difference) or for a P that is not a number.
pub fn runs_needed(p: f64, strata: usize, confidence: f64) -> Option<usize> {
    let d = (p - 0.5).abs();
    if d.is_nan() || d == 0.0 || strata == 0 {
        return None;
    }
    Some((z_squared(confidence) / (6.0 * strata as f64 * d * d)).ceil() as usize)
}

/// What an interval of P(X > Y) says about a large effect (|P - 1/2| >= 1/4), either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LargeEffect {
    /// The whole interval above 0.75: X is better by a large effect.
    Shown,
    /// The whole interval below 0.25: Y is better by a large effect.
    ShownAgainst,
    /// The interval inside (0.25, 0.75): no large effect either way.
    RuledOut,
    /// Below 0.75 but reaching 0.25: no large effect for X; one for Y is still possible.
    RuledOutForX,
    /// Above 0.25 but reaching 0.75: no large effect for Y; one for X is still possible.
    RuledOutForY,
    /// The interval reaches both 0.25 and 0.75: these runs cannot tell.
    Open,
}

impl LargeEffect {
    /// The reading of the interval [lo, hi].
    pub fn of(lo: f64, hi: f64) -> Self {
        let against = 1.0 - LARGE_EFFECT;
        if lo.is_nan() || hi.is_nan() {
            LargeEffect::Open
        } else if lo > LARGE_EFFECT {
            LargeEffect::Shown
        } else if hi < against {
            LargeEffect::ShownAgainst
        } else if hi < LARGE_EFFECT && lo > against {
            LargeEffect::RuledOut
        } else if hi < LARGE_EFFECT {
            LargeEffect::RuledOutForX
        } else if lo > against {
            LargeEffect::RuledOutForY
        } else {
            LargeEffect::Open
        }
    }

    /// A table cell.
    pub fn text(self) -> &'static str {
        match self {
            LargeEffect::Shown => "shown (P > 0.75)",
            LargeEffect::ShownAgainst => "shown against (P < 0.25)",
            LargeEffect::RuledOut => "ruled out both ways",
            LargeEffect::RuledOutForX => "ruled out in favour; against open",
            LargeEffect::RuledOutForY => "ruled out against; in favour open",
            LargeEffect::Open => "open both ways",
        }
    }

    /// A CSV value.
    pub fn code(self) -> &'static str {
        match self {
            LargeEffect::Shown => "shown",
            LargeEffect::ShownAgainst => "shown_against",
            LargeEffect::RuledOut => "ruled_out",
            LargeEffect::RuledOutForX => "ruled_out_in_favour",
            LargeEffect::RuledOutForY => "ruled_out_against",
            LargeEffect::Open => "open",
        }
    }
}

/// The two-sided bootstrap p-value of "P = 1/2" from the resampled statistics `resamples`:
/// twice the smaller share of resamples on either side of 1/2 (a resample at 1/2 counts on
/// both), with the +1 of a Monte Carlo p-value so that it is never 0 (Davison and Hinkley
/// 1997, eq. 4.11). It agrees with the percentile interval: that interval at confidence c
/// excludes 1/2 about when this is below 1 - c.
pub fn bootstrap_p_value(resamples: &[f64]) -> f64 {
    bootstrap_p_value_at(resamples, 0.5)
}

/// The two-sided bootstrap p-value of "the statistic = `null`", as [`bootstrap_p_value`]
/// gives it for 1/2 (a difference's null is 0).
pub fn bootstrap_p_value_at(resamples: &[f64], null: f64) -> f64 {
    if resamples.is_empty() {
        return f64::NAN;
    }
    let below = resamples.iter().filter(|&&s| s <= null).count();
    let above = resamples.iter().filter(|&&s| s >= null).count();
    let b = resamples.len() as f64;
    (2.0 * (1 + below.min(above)) as f64 / (b + 1.0)).min(1.0)
}

/// Holm's step-down adjusted p-values, in the order given: the i-th smallest p-value of k
/// multiplied by k - i + 1, made non-decreasing in that order and capped at 1. A comparison
/// is decided family-wise at level alpha when its adjusted p-value is at most alpha; the
/// chance that any of the family is decided wrongly is then at most alpha. NaN stays NaN and
/// does not count in k.
pub fn holm(p_values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..p_values.len())
        .filter(|&i| !p_values[i].is_nan())
        .collect();
    order.sort_by(|&a, &b| p_values[a].total_cmp(&p_values[b]));
    let k = order.len();
    let mut adjusted = vec![f64::NAN; p_values.len()];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((k - rank) as f64 * p_values[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_quantiles_match_tables() {
        // Abramowitz and Stegun, table 26.5, to the digits given there and beyond.
        for (q, z) in [
            (0.5, 0.0),
            (0.975, 1.959963984540054),
            (0.8, 0.8416212335729143),
            (0.995, 2.5758293035489004),
            (0.001, -3.090232306167813),
            (1e-10, -6.361340902404056),
        ] {
            assert!(
                (normal_quantile(q) - z).abs() < 1e-12,
                "q {q}: {}",
                normal_quantile(q)
            );
        }
        assert!(normal_quantile(1.5).is_nan());
    }

    #[test]
    fn ten_runs_a_side_detect_about_0_86() {
        // Hand-worked: 7.849 * 20 / 1200 = 0.13082, its root 0.36169, so P = 0.8617.
        let p = detectable_p(&[(10, 10)], 0.95);
        assert!((p - 0.8617).abs() < 5e-4, "{p}");
        // Three strata of 5 a side weigh as 15 a side pooled.
        let strata = detectable_p(&[(5, 5), (5, 5), (5, 5)], 0.95);
        let pooled = detectable_p(&[(15, 15)], 0.95);
        assert!((strata - pooled).abs() < 1e-12);
        // 30 a side: 7.849 * 60 / 10800 = 0.043606, root 0.20882: P = 0.7088.
        assert!((detectable_p(&[(30, 30)], 0.95) - 0.7088).abs() < 5e-4);
        assert!(detectable_p(&[(0, 10)], 0.95).is_nan());
    }

    #[test]
    fn runs_needed_follow_noethers_formula() {
        // 7.849 / (6 * 0.04) = 32.7: 33 a side; 0.75: 20.9 -> 21; 0.60: 130.8 -> 131.
        assert_eq!(runs_needed(0.70, 1, 0.95), Some(33));
        assert_eq!(runs_needed(0.30, 1, 0.95), Some(33));
        assert_eq!(runs_needed(0.75, 1, 0.95), Some(21));
        assert_eq!(runs_needed(0.60, 1, 0.95), Some(131));
        // Over three strata a third as many in each.
        assert_eq!(runs_needed(0.70, 3, 0.95), Some(11));
        assert_eq!(runs_needed(0.5, 1, 0.95), None);
        assert_eq!(runs_needed(f64::NAN, 1, 0.95), None);
        // Consistent with detectable_p: the runs needed for the P that 33 detect is 33.
        let p = detectable_p(&[(33, 33)], 0.95);
        assert_eq!(runs_needed(p, 1, 0.95), Some(33));
    }

    #[test]
    fn large_effect_reads_each_side_of_0_75() {
        use crate::report::stats::{bootstrap, percentile_interval, probability_of_improvement};
        let ci = |x: &[f64], y: &[f64]| {
            let p = bootstrap(&[x, y], 4000, 1, |s| {
                probability_of_improvement(&s[0], &s[1])
            });
            percentile_interval(&p, 0.95)
        };
        // Every X above every Y: P = 1 in every resample.
        let high: Vec<f64> = (0..20).map(|i| 100.0 + i as f64).collect();
        let low: Vec<f64> = (0..20).map(|i| i as f64).collect();
        let (lo, hi) = ci(&high, &low);
        assert_eq!(LargeEffect::of(lo, hi), LargeEffect::Shown);
        assert_eq!(
            LargeEffect::of(1.0 - hi, 1.0 - lo),
            LargeEffect::ShownAgainst
        );
        let (lo, hi) = ci(&low, &high);
        assert_eq!(LargeEffect::of(lo, hi), LargeEffect::ShownAgainst);
        // Two samples from one sequence, interleaved: P near 1/2 with 40 a side.
        let a: Vec<f64> = (0..40).map(|i| (2 * i) as f64).collect();
        let b: Vec<f64> = (0..40).map(|i| (2 * i + 1) as f64).collect();
        let (lo, hi) = ci(&a, &b);
        assert!(lo > 0.25 && hi < 0.75, "[{lo}, {hi}]");
        assert_eq!(LargeEffect::of(lo, hi), LargeEffect::RuledOut);
        // Three a side interleaved: the interval spans both 0.25 and 0.75.
        let (lo, hi) = ci(&a[..3], &b[..3]);
        assert_eq!(LargeEffect::of(lo, hi), LargeEffect::Open);
        // Edges: an interval touching 0.75 does not show it.
        assert_eq!(LargeEffect::of(0.75, 0.9), LargeEffect::RuledOutForY);
        assert_eq!(LargeEffect::of(0.1, 0.74), LargeEffect::RuledOutForX);
    }

    #[test]
    fn holm_matches_a_hand_worked_example() {
        // k = 4, alpha = 0.05. Sorted: 0.01 (x4 = 0.04), 0.015 (x3 = 0.045), 0.03 (x2 = 0.06),
        // 0.04 (x1 = 0.04, raised to 0.06 by the step-down). Holm rejects the first two only;
        // Bonferroni (x4) would reject only the first.
        let adjusted = holm(&[0.03, 0.01, 0.04, 0.015]);
        let expected = [0.06, 0.04, 0.06, 0.045];
        for (a, e) in adjusted.iter().zip(expected) {
            assert!((a - e).abs() < 1e-12, "{adjusted:?}");
        }
        let rejected: Vec<bool> = adjusted.iter().map(|&a| a <= 0.05).collect();
        assert_eq!(rejected, [false, true, false, true]);
        // Capped at 1; NaN left out of k.
        let adjusted = holm(&[0.6, f64::NAN, 0.2]);
        assert!((adjusted[2] - 0.4).abs() < 1e-12 && adjusted[0] == 0.6 && adjusted[1].is_nan());
        assert_eq!(holm(&[0.7, 0.8]), vec![1.0, 1.0]);
    }

    #[test]
    fn bootstrap_p_value_counts_both_sides() {
        // 9 of 99 resamples at or below 1/2: 2 * 10 / 100.
        let mut r = vec![0.7; 90];
        r.extend([0.4; 9]);
        assert!((bootstrap_p_value(&r) - 0.2).abs() < 1e-12);
        // All at 1/2: 1.
        assert_eq!(bootstrap_p_value(&[0.5; 10]), 1.0);
        // None below: the smallest p-value B resamples can give.
        assert!((bootstrap_p_value(&[1.0; 999]) - 0.002).abs() < 1e-12);
    }
}
