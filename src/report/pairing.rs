//! Whether runs of different algorithms at the same seed are alike: the Spearman rank
//! correlation of their late-stage scores across the seeds both ran, per setting and p. A
//! paired design (comparing the algorithms seed by seed) gains power only when this is
//! clearly positive; near zero, independent samples are the honest model.

use super::cells::{CellColumns, CellKey};
use super::table::{pretty, raw, Table};
use crate::replay::Algorithm;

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

/// `seed_correlation.{md,csv,tex}`: per setting, p and pair of algorithms, the Spearman
/// correlation of the late-stage scores at the seeds both ran. Nothing is written (and an
/// older table is removed) when no cell has a second algorithm.
pub fn write(out: &std::path::Path, cells: &[SeedScores]) -> anyhow::Result<String> {
    let stem = "seed_correlation";
    let keys: Vec<&CellKey> = cells.iter().map(|c| c.key).collect();
    let columns = CellColumns::of(&keys, false);
    let mut t = Table {
        headers: columns.headers(),
        csv_headers: columns.csv_headers(),
        ..Table::default()
    };
    t.headers
        .extend(["algorithms", "seeds", "Spearman rho"].map(String::from));
    t.csv_headers
        .extend(["algorithm_a", "algorithm_b", "seeds", "spearman"].map(String::from));
    let pairs = [
        (Algorithm::Ddpg, Algorithm::PerDdpg),
        (Algorithm::Ddpg, Algorithm::Aerdpg),
        (Algorithm::PerDdpg, Algorithm::Aerdpg),
    ];
    let mut firsts: Vec<&SeedScores> = cells
        .iter()
        .filter(|c| c.key.algorithm() == Algorithm::Ddpg || c.key.algorithm() == Algorithm::PerDdpg)
        .collect();
    // Per setting and p, then by pair.
    firsts.sort_by(|a, b| {
        (
            &a.key.setting,
            a.p.to_bits(),
            a.key.algorithm() != Algorithm::Ddpg,
        )
            .cmp(&(
                &b.key.setting,
                b.p.to_bits(),
                b.key.algorithm() != Algorithm::Ddpg,
            ))
    });
    for c in firsts {
        for (a, b) in pairs.iter().filter(|(a, _)| *a == c.key.algorithm()) {
            let Some(o) = cells.iter().find(|o| {
                o.key.setting == c.key.setting
                    && o.p == c.p
                    && o.key.algorithm() == *b
                    && o.key.same_learner(c.key)
            }) else {
                continue;
            };
            let (x, y): (Vec<f64>, Vec<f64>) = c
                .scores
                .iter()
                .filter_map(|(seed, s)| {
                    let other = o.scores.iter().find(|(t, _)| t == seed)?;
                    Some((*s, other.1))
                })
                .unzip();
            let rho = spearman(&x, &y);
            let mut row = columns.pretty(c.key, c.p);
            row.extend([
                format!("{} / {}", a.label(), b.label()),
                x.len().to_string(),
                pretty(Some(rho), 2),
            ]);
            t.pretty.push(row);
            let mut r = columns.raw(c.key, c.p);
            r.extend([
                a.name().to_string(),
                b.name().to_string(),
                x.len().to_string(),
                raw(Some(rho)),
            ]);
            t.raw.push(r);
        }
    }
    if t.pretty.is_empty() {
        for ext in ["md", "csv", "tex"] {
            crate::fsutil::remove_if_exists(&out.join(format!("{stem}.{ext}")))?;
        }
        return Ok(String::new());
    }
    let intro = "\n# Seed correlation between algorithms\n\nWhether two algorithms' runs at the same seed are alike: \
        Spearman's rank correlation of their late-stage scores over the seeds both ran (ties share their mean rank; a \
        failed run ranks last). The seed fixes the initial weights, the exploration noise, the replay draws and the \
        target's manoeuvres of a run, but the algorithms' different replay draws make their learning diverge within a \
        few hundred updates. A paired comparison would gain power only if this were clearly positive; near zero, every \
        comparison here treats the algorithms' runs as independent samples.\n\n";
    Ok(t.write_all(out, stem, intro, "Seed correlation between algorithms")?)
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
