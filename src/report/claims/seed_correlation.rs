//! The seed-correlation table (`seed_correlation.{md,csv,tex}`): whether runs of different
//! algorithms at the same seed are alike ([`crate::report::pairing`]).

use crate::replay::Algorithm;
use crate::report::cells::CellKey;
use crate::report::columns::CellColumns;
use crate::report::pairing::{spearman, SeedScores};
use crate::report::table::{pretty, raw};

/// A row of `seed_correlation`: the cell of the first algorithm of a pair, the second
/// algorithm, and the correlation over the seeds both ran.
struct Row<'a> {
    first: &'a SeedScores<'a>,
    b: Algorithm,
    seeds: usize,
    rho: f64,
}

/// `seed_correlation.{md,csv,tex}`: per setting, p and pair of algorithms, the Spearman
/// correlation of the late-stage scores at the seeds both ran. Nothing is written (and an
/// older table is removed) when no cell has a second algorithm.
pub fn write(out: &std::path::Path, cells: &[SeedScores]) -> anyhow::Result<String> {
    let stem = "seed_correlation";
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
    let mut rows = Vec::new();
    for c in firsts {
        for &(_, b) in pairs.iter().filter(|(a, _)| *a == c.key.algorithm()) {
            let Some(o) = cells.iter().find(|o| {
                o.key.setting == c.key.setting
                    && o.p == c.p
                    && o.key.algorithm() == b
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
            rows.push(Row {
                first: c,
                b,
                seeds: x.len(),
                rho: spearman(&x, &y),
            });
        }
    }
    let keys: Vec<&CellKey> = cells.iter().map(|c| c.key).collect();
    let t = CellColumns::of(&keys, false)
        .leading(|r: &Row| (r.first.key, r.first.p))
        .column("algorithms", &["algorithm_a", "algorithm_b"], |r: &Row| {
            let a = r.first.key.algorithm();
            (
                format!("{} / {}", a.label(), r.b.label()),
                vec![a.name().to_string(), r.b.name().to_string()],
            )
        })
        .column("seeds", &["seeds"], |r: &Row| {
            (r.seeds.to_string(), vec![r.seeds.to_string()])
        })
        .column("Spearman rho", &["spearman"], |r: &Row| {
            (pretty(Some(r.rho), 2), vec![raw(Some(r.rho))])
        })
        .table(&rows);
    if rows.is_empty() {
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
    use crate::report::cells::paper_cell;

    /// One row per pair of algorithms that ran at the same p, over the seeds both ran; a
    /// cell without a partner has none.
    #[test]
    fn seed_correlation_pairs_the_algorithms_over_their_common_seeds() {
        let key = |a| paper_cell(a, 0.0);
        let (ddpg, per, aer) = (
            key(Algorithm::Ddpg),
            key(Algorithm::PerDdpg),
            key(Algorithm::Aerdpg),
        );
        let lone = paper_cell(Algorithm::Ddpg, 0.5);
        let cell = |key, p, scores: &[(u64, f64)]| SeedScores {
            key,
            p,
            scores: scores.to_vec(),
        };
        let cells = [
            cell(&aer, 0.0, &[(1, 4.0), (2, 3.0), (3, 2.0), (4, 1.0)]),
            cell(&ddpg, 0.0, &[(0, 1.0), (1, 2.0), (2, 3.0), (3, 4.0)]),
            cell(&per, 0.0, &[(0, 10.0), (1, 20.0), (2, 30.0), (3, 40.0)]),
            cell(&lone, 0.5, &[(0, 1.0), (1, 2.0), (2, 3.0)]),
        ];
        let out = tempfile::tempdir().unwrap();
        let md = write(out.path(), &cells).unwrap();
        let table = "| p | algorithms | seeds | Spearman rho |\n|---|---|---|---|\n\
            | 0 | DDPG / PER DDPG | 4 | 1.00 |\n\
            | 0 | DDPG / AERDPG | 3 | -1.00 |\n\
            | 0 | PER DDPG / AERDPG | 3 | -1.00 |\n";
        assert!(md.ends_with(table), "{md}");
        let csv = std::fs::read_to_string(out.path().join("seed_correlation.csv")).unwrap();
        assert_eq!(
            csv,
            "p,variant,algorithm_a,algorithm_b,seeds,spearman\n\
             0,,ddpg,per-ddpg,4,1\n\
             0,,ddpg,aerdpg,3,-1\n\
             0,,per-ddpg,aerdpg,3,-1\n"
        );
        // Without a second algorithm there is no table, and an older one is removed.
        assert_eq!(write(out.path(), &cells[3..]).unwrap(), "");
        assert!(!out.path().join("seed_correlation.csv").exists());
    }
}
