//! Across-seed statistics as rliable computes them: the interquartile mean and percentile
//! intervals from a (stratified) bootstrap over runs.

use rand::RngExt;

use crate::rng::RunRng;

/// Arithmetic mean (NaN for none).
pub fn mean(v: &[f64]) -> f64 {
    crate::metrics::mean(v.iter().copied())
}

/// Interquartile mean: the mean of the values left after cutting `floor(n / 4)` from each end
/// of the sorted sample (scipy's `trim_mean(x, 0.25)`, which rliable uses).
pub fn iqm(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let cut = s.len() / 4;
    mean(&s[cut..s.len() - cut])
}

/// Percentile-bootstrap interval of `statistic` at `confidence`, from `reps` resamples of the
/// runs with replacement (one task per cell, so rliable's stratified bootstrap resamples the
/// seeds of the cell). NaN bounds for an empty sample.
pub fn bootstrap_ci(
    v: &[f64],
    statistic: fn(&[f64]) -> f64,
    reps: usize,
    confidence: f64,
    rng: &mut RunRng,
) -> (f64, f64) {
    if v.is_empty() || reps == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mut resample = vec![0.0; v.len()];
    let mut stats: Vec<f64> = (0..reps)
        .map(|_| {
            for x in resample.iter_mut() {
                *x = v[rng.random_range(0..v.len())];
            }
            statistic(&resample)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    let tail = (1.0 - confidence) / 2.0;
    (
        crate::metrics::quantile(&stats, tail),
        crate::metrics::quantile(&stats, 1.0 - tail),
    )
}

/// Probability of improvement P(X > Y) + P(X = Y) / 2 of a run of X over a run of Y (the
/// Mann-Whitney U statistic over n m, as rliable defines it for one task). NaN if either is
/// empty.
pub fn probability_of_improvement(x: &[f64], y: &[f64]) -> f64 {
    if x.is_empty() || y.is_empty() {
        return f64::NAN;
    }
    let mut wins = 0.0;
    for &a in x {
        for &b in y {
            wins += if a > b {
                1.0
            } else if a == b {
                0.5
            } else {
                0.0
            };
        }
    }
    wins / (x.len() * y.len()) as f64
}

/// Percentile-bootstrap interval of a statistic of two independent samples, resampling each
/// with replacement on its own (rliable's stratified bootstrap: the strata are the two
/// algorithms' runs).
pub fn bootstrap_ci2(
    x: &[f64],
    y: &[f64],
    statistic: fn(&[f64], &[f64]) -> f64,
    reps: usize,
    confidence: f64,
    rng: &mut RunRng,
) -> (f64, f64) {
    bootstrap_ci_strata(
        &[(x, y)],
        |s| statistic(&s[0].0, &s[0].1),
        reps,
        confidence,
        rng,
    )
}

/// Mean over strata (tasks: here the values of p) of the probability of improvement of X over
/// Y within each: rliable's average probability of improvement across tasks. NaN if any
/// stratum has an empty side.
pub fn average_probability_of_improvement(strata: &[(Vec<f64>, Vec<f64>)]) -> f64 {
    mean(
        &strata
            .iter()
            .map(|(x, y)| probability_of_improvement(x, y))
            .collect::<Vec<_>>(),
    )
}

/// Percentile-bootstrap interval of a statistic of paired samples (X, Y) in several strata,
/// resampling every sample of every stratum with replacement on its own (rliable's stratified
/// bootstrap), X before Y, stratum by stratum. NaN bounds if any sample is empty.
pub fn bootstrap_ci_strata(
    strata: &[(&[f64], &[f64])],
    statistic: impl Fn(&[(Vec<f64>, Vec<f64>)]) -> f64,
    reps: usize,
    confidence: f64,
    rng: &mut RunRng,
) -> (f64, f64) {
    percentile_interval(&bootstrap_strata(strata, statistic, reps, rng), confidence)
}

/// The statistic of `reps` stratified resamples (as [`bootstrap_ci_strata`] draws them),
/// sorted; empty if any sample is empty.
pub fn bootstrap_strata(
    strata: &[(&[f64], &[f64])],
    statistic: impl Fn(&[(Vec<f64>, Vec<f64>)]) -> f64,
    reps: usize,
    rng: &mut RunRng,
) -> Vec<f64> {
    if strata.is_empty() || strata.iter().any(|(x, y)| x.is_empty() || y.is_empty()) {
        return Vec::new();
    }
    let mut resample: Vec<(Vec<f64>, Vec<f64>)> = strata
        .iter()
        .map(|(x, y)| (vec![0.0; x.len()], vec![0.0; y.len()]))
        .collect();
    let mut stats: Vec<f64> = (0..reps)
        .map(|_| {
            for ((x, y), (rx, ry)) in strata.iter().zip(resample.iter_mut()) {
                rx.iter_mut()
                    .for_each(|v| *v = x[rng.random_range(0..x.len())]);
                ry.iter_mut()
                    .for_each(|v| *v = y[rng.random_range(0..y.len())]);
            }
            statistic(&resample)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    stats
}

/// The central percentile interval at `confidence` of sorted resampled statistics
/// (interpolated quantiles); NaN bounds for none.
pub fn percentile_interval(sorted: &[f64], confidence: f64) -> (f64, f64) {
    if sorted.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let tail = (1.0 - confidence) / 2.0;
    (
        crate::metrics::quantile(sorted, tail),
        crate::metrics::quantile(sorted, 1.0 - tail),
    )
}

/// Share of `scores` above `tau` for each `tau` (a performance profile; rliable's run-score
/// distribution).
pub fn performance_profile(scores: &[f64], taus: &[f64]) -> Vec<f64> {
    taus.iter()
        .map(|&t| scores.iter().filter(|&&s| s > t).count() as f64 / scores.len().max(1) as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Exp};

    #[test]
    fn iqm_trims_a_quarter_from_each_end() {
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0, 100.0, -50.0, 5.0, 6.0]), 3.5);
        assert_eq!(iqm(&[7.0]), 7.0);
        assert_eq!(iqm(&[1.0, 2.0, 3.0]), 2.0);
    }

    #[test]
    fn probability_of_improvement_of_identical_laws_is_one_half_and_of_disjoint_ones_one() {
        let mut rng = RunRng::seed_from_u64(3);
        let dist = Exp::new(1.0).unwrap();
        let x: Vec<f64> = (0..10).map(|_| dist.sample(&mut rng)).collect();
        // The same sample against itself: every pair is a tie or a win either way, exactly 0.5.
        assert_eq!(probability_of_improvement(&x, &x), 0.5);
        // Two samples of 10 runs of one law: the interval holds 0.5 at about its nominal rate
        // (the stratified bootstrap's coverage).
        let trials = 200;
        let covered = (0..trials)
            .filter(|_| {
                let a: Vec<f64> = (0..10).map(|_| dist.sample(&mut rng)).collect();
                let b: Vec<f64> = (0..10).map(|_| dist.sample(&mut rng)).collect();
                let (lo, hi) =
                    bootstrap_ci2(&a, &b, probability_of_improvement, 1000, 0.95, &mut rng);
                lo <= 0.5 && 0.5 <= hi
            })
            .count();
        let rate = covered as f64 / trials as f64;
        assert!((0.88..=0.99).contains(&rate), "coverage {rate}");
        let y: Vec<f64> = (0..10).map(|_| dist.sample(&mut rng)).collect();
        // Disjoint: every x above every y.
        let above: Vec<f64> = y.iter().map(|v| v + 100.0).collect();
        assert_eq!(probability_of_improvement(&above, &y), 1.0);
        assert_eq!(probability_of_improvement(&y, &above), 0.0);
        let (lo, hi) = bootstrap_ci2(&above, &y, probability_of_improvement, 500, 0.95, &mut rng);
        assert_eq!((lo, hi), (1.0, 1.0));
        // A hand count: x = [1, 2, 3], y = [2, 2]: wins 0 + 1 + 2, ties 2 * 0.5... over 6.
        assert_eq!(
            probability_of_improvement(&[1.0, 2.0, 3.0], &[2.0, 2.0]),
            3.0 / 6.0
        );
    }

    #[test]
    fn average_probability_of_improvement_weighs_every_stratum_alike() {
        let (low, high) = (vec![1.0, 2.0, 3.0], vec![10.0, 11.0]);
        // X ahead in one stratum, behind in the other: no improvement on average, whatever the
        // strata's sizes.
        let mixed = [(high.clone(), low.clone()), (low.clone(), high.clone())];
        assert_eq!(average_probability_of_improvement(&mixed), 0.5);
        // A hand count per stratum: 1 and 3 / 6 (see below), averaged.
        let hand = [
            (high.clone(), low.clone()),
            (vec![1.0, 2.0, 3.0], vec![2.0, 2.0]),
        ];
        assert_eq!(average_probability_of_improvement(&hand), 0.75);
        let mut rng = RunRng::seed_from_u64(5);
        // Every resample of a stratum where X is always ahead keeps it ahead.
        let ahead: Vec<(&[f64], &[f64])> = vec![(&high, &low), (&high, &low)];
        let (lo, hi) = bootstrap_ci_strata(
            &ahead,
            average_probability_of_improvement,
            300,
            0.95,
            &mut rng,
        );
        assert_eq!((lo, hi), (1.0, 1.0));
        // One stratum is the two-sample bootstrap, draw for draw.
        let dist = Exp::new(1.0).unwrap();
        let x: Vec<f64> = (0..7).map(|_| dist.sample(&mut rng)).collect();
        let y: Vec<f64> = (0..5).map(|_| dist.sample(&mut rng)).collect();
        let (mut r1, mut r2) = (RunRng::seed_from_u64(9), RunRng::seed_from_u64(9));
        let two = bootstrap_ci2(&x, &y, probability_of_improvement, 400, 0.9, &mut r1);
        let one = bootstrap_ci_strata(
            &[(&x, &y)],
            average_probability_of_improvement,
            400,
            0.9,
            &mut r2,
        );
        assert_eq!(two, one);
        // Three strata of 5 against 5 runs of one law: the interval holds 0.5 at about its
        // nominal rate, and is narrower than one stratum's.
        let trials = 200;
        let (mut covered, mut width3, mut width1) = (0, 0.0, 0.0);
        for _ in 0..trials {
            let draw = |rng: &mut RunRng| (0..5).map(|_| dist.sample(rng)).collect::<Vec<f64>>();
            let s: Vec<(Vec<f64>, Vec<f64>)> =
                (0..3).map(|_| (draw(&mut rng), draw(&mut rng))).collect();
            let refs: Vec<(&[f64], &[f64])> = s
                .iter()
                .map(|(a, b)| (a.as_slice(), b.as_slice()))
                .collect();
            let (lo, hi) = bootstrap_ci_strata(
                &refs,
                average_probability_of_improvement,
                500,
                0.95,
                &mut rng,
            );
            covered += usize::from(lo <= 0.5 && 0.5 <= hi);
            width3 += hi - lo;
            let (lo1, hi1) = bootstrap_ci2(
                &s[0].0,
                &s[0].1,
                probability_of_improvement,
                500,
                0.95,
                &mut rng,
            );
            width1 += hi1 - lo1;
        }
        let rate = covered as f64 / trials as f64;
        assert!((0.88..=1.0).contains(&rate), "coverage {rate}");
        assert!(width3 < 0.75 * width1, "widths {width3} vs {width1}");
    }

    #[test]
    fn performance_profile_counts_the_scores_above_each_tau() {
        let p = performance_profile(&[-50.0, -30.0, -20.0, -20.0], &[-60.0, -30.0, -20.0, 0.0]);
        assert_eq!(p, vec![1.0, 0.5, 0.0, 0.0]);
    }

    #[test]
    fn bootstrap_interval_covers_the_true_mean_at_about_the_nominal_rate() {
        // Exponential(1): skewed, true mean 1; 10 seeds per cell as in Table 2.
        let mut rng = RunRng::seed_from_u64(11);
        let dist = Exp::new(1.0).unwrap();
        let trials = 400;
        let mut covered = 0;
        for _ in 0..trials {
            let sample: Vec<f64> = (0..10).map(|_| dist.sample(&mut rng)).collect();
            let (lo, hi) = bootstrap_ci(&sample, mean, 1000, 0.95, &mut rng);
            if lo <= 1.0 && 1.0 <= hi {
                covered += 1;
            }
        }
        let rate = covered as f64 / trials as f64;
        // The percentile bootstrap under-covers a little at n = 10 on a skewed law (about 0.90).
        assert!((0.85..=0.98).contains(&rate), "coverage {rate}");
    }
}
