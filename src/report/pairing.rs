//! Whether runs of different algorithms at the same seed are alike: the Spearman rank
//! correlation of their late-stage scores across the seeds both ran, per setting and p. A
//! paired design (comparing the algorithms seed by seed) gains power only when this is
//! clearly positive; near zero, independent samples are the honest model. (Its table is
//! `claims::seed_correlation`.)

use super::cells::CellKey;

/// One cell's late-stage scores by seed (a failed run scores minus infinity).
pub struct SeedScores<'a> {
    /// The cell.
    pub key: &'a CellKey,
    /// Its p.
    pub p: f64,
    /// (seed, late-stage score) of each finished or failed run.
    pub scores: Vec<(u64, f64)>,
}

/// Ranks from 1, ties sharing the mean of their ranks.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        let mean_rank = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            r[k] = mean_rank;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation: Pearson's correlation of the ranks (ties averaged). NaN
/// for fewer than three pairs or a constant side.
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    if x.len() != y.len() || x.len() < 3 {
        return f64::NAN;
    }
    let (rx, ry) = (ranks(x), ranks(y));
    let n = x.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    sxy / (sxx * syy).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_matches_hand_computed_values() {
        // Monotone: 1; reversed: -1.
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 20.0, 30.0, 40.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        // Without ties: 1 - 6 sum d^2 / (n (n^2 - 1)); ranks (1,2,3,4,5) vs (2,1,4,3,5):
        // sum d^2 = 4, so 1 - 24 / 120 = 0.8.
        let r = spearman(&[1.0, 2.0, 3.0, 4.0, 5.0], &[0.2, 0.1, 0.4, 0.3, 0.5]);
        assert!((r - 0.8).abs() < 1e-12, "{r}");
        // Ties and minus infinity: x ranks (1.5, 1.5, 3, 4), y (1, 2, 3, 4): Pearson of
        // those is 0.9486833 (scipy.stats.spearmanr gives the same).
        let r = spearman(
            &[f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0, 1.0],
            &[1.0, 2.0, 3.0, 4.0],
        );
        assert!((r - 0.948_683_298_050_513_8).abs() < 1e-12, "{r}");
        assert!(spearman(&[1.0, 2.0], &[1.0, 2.0]).is_nan());
        assert!(spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]).is_nan());
    }
}
