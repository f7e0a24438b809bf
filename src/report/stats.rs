//! Across-seed statistics as rliable computes them: the interquartile mean and percentile
//! intervals from a (stratified) bootstrap over runs.

use rand::{RngExt, SeedableRng};
use sha2::{Digest, Sha256};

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

/// A value the bootstrap resamples, written into the key of its resampling stream.
pub trait Resampled: Copy {
    /// Feeds the value's exact bits to the key's hasher.
    fn feed(&self, hasher: &mut Sha256);
}

impl Resampled for f64 {
    fn feed(&self, hasher: &mut Sha256) {
        hasher.update(self.to_bits().to_le_bytes());
    }
}

/// The stream that resamples `samples`: ChaCha8 keyed by SHA-256 of the report's
/// `bootstrap_seed` and of every sample's length and values, in order (the report orders a
/// cell's runs by id). An interval thus depends only on the runs it is of -- not on which
/// other cells the report holds, nor on what it drew before -- so a cell reads the same in
/// every report that holds it, and adding runs to one cell leaves the others' intervals as
/// they were.
fn resampling_stream<T: Resampled>(seed: u64, samples: &[&[T]]) -> RunRng {
    let mut hasher = Sha256::new();
    hasher.update(seed.to_le_bytes());
    for s in samples {
        hasher.update((s.len() as u64).to_le_bytes());
        s.iter().for_each(|v| v.feed(&mut hasher));
    }
    RunRng::from_seed(hasher.finalize().into())
}

/// The one bootstrap of the report: `reps` times, every sample of `samples` drawn again with
/// replacement on its own (the first sample first, element by element) from the stream keyed
/// by `seed` and the samples ([`resampling_stream`]), and `statistic` of the resampled
/// samples, in the order drawn. The scheme is the list: one sample `&[v]`; two independent
/// samples `&[x, y]` (rliable's stratified bootstrap, the strata being two algorithms' runs);
/// strata of pairs `&[x1, y1, x2, y2, ...]` (see [`pairs`]). Empty if there is no sample or
/// any sample is empty.
pub fn bootstrap<T: Resampled, R>(
    samples: &[&[T]],
    reps: usize,
    seed: u64,
    mut statistic: impl FnMut(&[Vec<T>]) -> R,
) -> Vec<R> {
    if samples.is_empty() || samples.iter().any(|s| s.is_empty()) {
        return Vec::new();
    }
    let mut rng = resampling_stream(seed, samples);
    let mut resample: Vec<Vec<T>> = samples.iter().map(|s| s.to_vec()).collect();
    (0..reps)
        .map(|_| {
            for (s, r) in samples.iter().zip(resample.iter_mut()) {
                r.iter_mut()
                    .for_each(|v| *v = s[rng.random_range(0..s.len())]);
            }
            statistic(&resample)
        })
        .collect()
}

/// A flat list of samples `[x1, y1, x2, y2, ...]` (as [`bootstrap`] takes strata) as the
/// strata's pairs `(x_i, y_i)`.
pub fn pairs<S: AsRef<[f64]>>(samples: &[S]) -> impl Iterator<Item = (&[f64], &[f64])> {
    samples
        .chunks_exact(2)
        .map(|p| (p[0].as_ref(), p[1].as_ref()))
}

/// The percentile interval at `confidence` of `statistic` of one sample `v`, from `reps`
/// resamples of it drawn with `seed` ([`bootstrap`], [`percentile_interval`]). NaN bounds for
/// an empty sample.
pub fn bootstrap_ci(
    v: &[f64],
    statistic: fn(&[f64]) -> f64,
    reps: usize,
    confidence: f64,
    seed: u64,
) -> (f64, f64) {
    let stats = bootstrap(&[v], reps, seed, |s| statistic(&s[0]));
    percentile_interval(&stats, confidence)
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

/// Mean over strata (tasks: here the values of p) of the probability of improvement of X over
/// Y within each: rliable's average probability of improvement across tasks. NaN if any
/// stratum has an empty side.
pub fn average_probability_of_improvement<'a>(
    strata: impl IntoIterator<Item = (&'a [f64], &'a [f64])>,
) -> f64 {
    mean(
        &strata
            .into_iter()
            .map(|(x, y)| probability_of_improvement(x, y))
            .collect::<Vec<_>>(),
    )
}

/// The one percentile rule of the report: the central interval at `confidence` of the
/// resampled statistics `stats` (in any order), its bounds the `(1 - confidence) / 2` and
/// `(1 + confidence) / 2` quantiles interpolated linearly between the order statistics
/// (Hyndman and Fan's type 7, numpy's default, as [`crate::metrics::quantile`] computes it).
/// NaN statistics are dropped; NaN bounds for none. An infinite statistic (a Kaplan-Meier
/// median never reached) bounds the interval where it carries any weight: between a finite
/// value and infinity the quantile is infinite.
pub fn percentile_interval(stats: &[f64], confidence: f64) -> (f64, f64) {
    let mut sorted: Vec<f64> = stats.iter().copied().filter(|x| !x.is_nan()).collect();
    if sorted.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    sorted.sort_by(f64::total_cmp);
    let tail = (1.0 - confidence) / 2.0;
    (quantile(&sorted, tail), quantile(&sorted, 1.0 - tail))
}

/// The type-7 quantile `q` of sorted values without NaN, infinities taken as limits.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    let (a, b) = (sorted[lo], sorted[hi]);
    let w = pos - lo as f64;
    if a.is_finite() && b.is_finite() {
        a + (b - a) * w
    } else if w == 0.0 || a == b || a == f64::NEG_INFINITY {
        a
    } else {
        b
    }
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
    use rand_distr::{Distribution, Exp};

    /// The interval of P(X > Y), each side resampled on its own.
    fn poi_ci(x: &[f64], y: &[f64], reps: usize, confidence: f64, seed: u64) -> (f64, f64) {
        let p = bootstrap(&[x, y], reps, seed, |s| {
            probability_of_improvement(&s[0], &s[1])
        });
        percentile_interval(&p, confidence)
    }

    /// The interval of the average P(X > Y) over strata, every sample resampled on its own.
    fn strata_ci(
        strata: &[(&[f64], &[f64])],
        reps: usize,
        confidence: f64,
        seed: u64,
    ) -> (f64, f64) {
        let samples: Vec<&[f64]> = strata.iter().flat_map(|&(x, y)| [x, y]).collect();
        let p = bootstrap(&samples, reps, seed, |s| {
            average_probability_of_improvement(pairs(s))
        });
        percentile_interval(&p, confidence)
    }

    #[test]
    fn iqm_trims_a_quarter_from_each_end() {
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0, 100.0, -50.0, 5.0, 6.0]), 3.5);
        assert_eq!(iqm(&[7.0]), 7.0);
        assert_eq!(iqm(&[1.0, 2.0, 3.0]), 2.0);
    }

    #[test]
    fn the_percentile_rule_interpolates_between_order_statistics() {
        // 0, 1, ..., 100: the 2.5 % point sits at position 2.5, the 97.5 % at 97.5.
        // (Up to the rounding of 1 - 0.95 in binary.)
        let near = |(lo, hi): (f64, f64), (a, b): (f64, f64)| {
            assert!(
                (lo - a).abs() < 1e-12 && (hi - b).abs() < 1e-12,
                "[{lo}, {hi}]"
            );
        };
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        near(percentile_interval(&v, 0.95), (2.5, 97.5));
        // In any order, with NaN dropped.
        let mut shuffled: Vec<f64> = v.iter().rev().copied().collect();
        shuffled.insert(40, f64::NAN);
        assert_eq!(
            percentile_interval(&shuffled, 0.95),
            percentile_interval(&v, 0.95)
        );
        near(percentile_interval(&v, 0.9), (5.0, 95.0));
        // As the metrics' quantile, on values with no infinity.
        let w = [3.0, -1.0, 7.5, 2.0, 2.0, 10.0, 0.25];
        let (lo, hi) = percentile_interval(&w, 0.8);
        let tail = (1.0 - 0.8) / 2.0;
        assert_eq!(lo, crate::metrics::quantile(&w, tail));
        assert_eq!(hi, crate::metrics::quantile(&w, 1.0 - tail));
        // An interval between 10 and 20 at position 0.25: 12.5.
        assert_eq!(percentile_interval(&[10.0, 20.0], 0.5), (12.5, 17.5));
        assert!(percentile_interval(&[], 0.95).0.is_nan());
        assert!(percentile_interval(&[f64::NAN], 0.95).1.is_nan());
    }

    #[test]
    fn the_percentile_rule_takes_infinities_as_limits() {
        let inf = f64::INFINITY;
        // Four of five medians reached: the upper point (position 3.9) has weight on infinity.
        let v = [300.0, 310.0, 320.0, 330.0, inf];
        assert_eq!(percentile_interval(&v, 0.95), (301.0, inf));
        // At an order statistic exactly (position 3 of 5 values at the 75 % point) it is finite.
        assert_eq!(percentile_interval(&v, 0.5), (310.0, 330.0));
        assert_eq!(percentile_interval(&[inf, inf, inf], 0.95), (inf, inf));
        let low = [-inf, -inf, 1.0, 2.0];
        assert_eq!(percentile_interval(&low, 0.95).0, -inf);
        assert_eq!(percentile_interval(&[-inf, 0.0], 0.0), (-inf, -inf));
    }

    #[test]
    fn the_bootstrap_resamples_each_sample_on_its_own_reproducibly() {
        let (x, y) = ([1.0, 2.0, 3.0], [10.0, 20.0]);
        let draws = bootstrap(&[&x[..], &y[..]], 200, 7, |s| s.to_vec());
        assert_eq!(draws.len(), 200);
        for d in &draws {
            assert_eq!((d[0].len(), d[1].len()), (3, 2));
            assert!(d[0].iter().all(|v| x.contains(v)) && d[1].iter().all(|v| y.contains(v)));
        }
        // With replacement: some resample repeats a value.
        assert!(draws.iter().any(|d| d[0][0] == d[0][1]));
        // The same seed and samples draw the same resamples; a resample per element, sample by
        // sample, from the stream keyed by both.
        assert_eq!(draws, bootstrap(&[&x[..], &y[..]], 200, 7, |s| s.to_vec()));
        let mut by_hand = resampling_stream(7, &[&x[..], &y[..]]);
        let mut first: Vec<f64> = (0..3).map(|_| x[by_hand.random_range(0..3)]).collect();
        first.extend((0..2).map(|_| y[by_hand.random_range(0..2)]));
        assert_eq!([draws[0][0].clone(), draws[0][1].clone()].concat(), first);
        // Nothing to resample: no statistic.
        let empty: [f64; 0] = [];
        assert!(bootstrap(&[&x[..], &empty[..]], 10, 7, |_| 0.0).is_empty());
        assert!(bootstrap::<f64, f64>(&[], 10, 7, |_| 0.0).is_empty());
        assert!(bootstrap_ci(&empty, mean, 10, 0.95, 7).0.is_nan());
    }

    #[test]
    fn the_resampling_stream_is_keyed_by_the_seed_and_every_value_and_boundary() {
        let first = |seed: u64, samples: &[&[f64]]| -> Vec<u64> {
            let mut rng = resampling_stream(seed, samples);
            (0..4).map(|_| rng.random()).collect()
        };
        let (x, y) = ([1.0, 2.0, 3.0], [10.0, 20.0]);
        let base = first(0, &[&x, &y]);
        assert_eq!(base, first(0, &[&x, &y]));
        assert_ne!(base, first(1, &[&x, &y]), "the report's seed");
        assert_ne!(base, first(0, &[&x, &[10.0, 20.5]]), "a value");
        assert_ne!(base, first(0, &[&y, &x]), "the order of the samples");
        // The same values split differently between the samples: lengths are in the key.
        assert_ne!(
            base,
            first(0, &[&[1.0, 2.0], &[3.0, 10.0, 20.0]]),
            "a boundary"
        );
        // Bits, not values: -0 and 0 compare equal but are different runs' scores.
        assert_ne!(first(0, &[&[0.0]]), first(0, &[&[-0.0]]));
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
                let (lo, hi) = poi_ci(&a, &b, 1000, 0.95, 0);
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
        assert_eq!(poi_ci(&above, &y, 500, 0.95, 0), (1.0, 1.0));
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
        let mixed = [(&high[..], &low[..]), (&low[..], &high[..])];
        assert_eq!(average_probability_of_improvement(mixed), 0.5);
        // A hand count per stratum: 1 and 3 / 6 (see below), averaged.
        let hand = [
            (&high[..], &low[..]),
            (&[1.0, 2.0, 3.0][..], &[2.0, 2.0][..]),
        ];
        assert_eq!(average_probability_of_improvement(hand), 0.75);
        // The flat list of samples reads as the same strata.
        let flat = [high.clone(), low.clone(), low.clone(), high.clone()];
        assert_eq!(average_probability_of_improvement(pairs(&flat)), 0.5);
        let mut rng = RunRng::seed_from_u64(5);
        // Every resample of a stratum where X is always ahead keeps it ahead.
        let ahead: Vec<(&[f64], &[f64])> = vec![(&high, &low), (&high, &low)];
        assert_eq!(strata_ci(&ahead, 300, 0.95, 0), (1.0, 1.0));
        // One stratum is the two-sample bootstrap, draw for draw.
        let dist = Exp::new(1.0).unwrap();
        let x: Vec<f64> = (0..7).map(|_| dist.sample(&mut rng)).collect();
        let y: Vec<f64> = (0..5).map(|_| dist.sample(&mut rng)).collect();
        let two = poi_ci(&x, &y, 400, 0.9, 9);
        let one = strata_ci(&[(&x, &y)], 400, 0.9, 9);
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
            let (lo, hi) = strata_ci(&refs, 500, 0.95, 0);
            covered += usize::from(lo <= 0.5 && 0.5 <= hi);
            width3 += hi - lo;
            let (lo1, hi1) = poi_ci(&s[0].0, &s[0].1, 500, 0.95, 0);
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
    fn bootstrap_interval_covers_the_true_mean_at_the_percentile_bootstraps_rate_at_n_10() {
        // Exponential(1): skewed, true mean 1; 10 seeds per cell as in Table 2.
        let mut rng = RunRng::seed_from_u64(11);
        let dist = Exp::new(1.0).unwrap();
        let trials = 400;
        let mut covered = 0;
        for _ in 0..trials {
            let sample: Vec<f64> = (0..10).map(|_| dist.sample(&mut rng)).collect();
            let (lo, hi) = bootstrap_ci(&sample, mean, 1000, 0.95, 0);
            if lo <= 1.0 && 1.0 <= hi {
                covered += 1;
            }
        }
        let rate = covered as f64 / trials as f64;
        // The percentile bootstrap under-covers at n = 10 on a skewed law: 0.86 over 4 000
        // trials (its intervals are too narrow by sqrt(9/10) and miss the long right tail).
        // The band is 0.86 +- 4 standard errors of 400 trials, so that a correct interval
        // passes and one far too narrow or too wide (a 95 % interval's 0.95) fails.
        assert!((0.79..=0.93).contains(&rate), "coverage {rate}");
    }
}
