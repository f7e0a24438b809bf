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
