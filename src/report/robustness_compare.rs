//! The robustness study's comparisons (issue 46), legitimate because every controller at a
//! point meets the same episodes (common random numbers): a learned family against the PD at
//! every point, and families against each other where the PD is hit hardest, each table read
//! family-wise.

use super::columns::{decisions_note, improvement_columns};
use super::comparison::{decided, Decided, Improvement, Verdict, Words, MIN_RUNS_FOR_VERDICT};
use super::decide::{bootstrap_p_value_at, holm};
use super::format::raw;
use super::robustness_cells::{median, Cells, Seeds, PD};
use super::settings::{ReportConfig, Resamples};
use super::stats::{bootstrap, percentile_interval};
use super::table::{Columns, Table};

/// A family's label as `auvtrack robustness` writes it: `study: algorithm p=P [variant]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FamilyLabel<'a> {
    /// The experiment the actors come from.
    pub study: &'a str,
    /// The replay algorithm (the learner is the study's).
    pub algorithm: &'a str,
    /// The p the actors trained at.
    pub p: &'a str,
    /// The study's variant, if any.
    pub variant: Option<&'a str>,
}

impl<'a> FamilyLabel<'a> {
    /// The parts of `label`; None for the PD or a label of another form.
    pub fn parse(label: &'a str) -> Option<Self> {
        let (study, rest) = label.split_once(": ")?;
        let (cell, variant) = match rest.split_once(" [") {
            Some((cell, v)) => (cell, Some(v.strip_suffix(']')?)),
            None => (rest, None),
        };
        let (algorithm, p) = cell.split_once(" p=")?;
        Some(Self {
            study,
            algorithm,
            p,
            variant,
        })
    }

    /// Whether the two are compared where the PD is hit hardest: trained at the same p, and
    /// either cells of one study (its own design) or the same algorithm in two studies without
    /// variants (the learner's effect: TD3 against the SPEC learner under one sampler).
    pub fn compared_with(&self, other: &Self) -> bool {
        self.p == other.p
            && (self.study == other.study
                || (self.algorithm == other.algorithm
                    && self.variant.is_none()
                    && other.variant.is_none()))
    }
}

/// A learned family's median paired difference from the PD at one point (its seeds' SPEC
/// returns minus the PD's, on the same episodes).
#[derive(Debug, Clone)]
struct OverPd {
    median: f64,
    lo: f64,
    hi: f64,
    seeds: usize,
    p_value: f64,
}

impl OverPd {
    fn of(seeds: &Seeds, pd: f64, cfg: &ReportConfig) -> Self {
        let d: Vec<f64> = seeds.returns().iter().map(|r| r - pd).collect();
        let reps = cfg.resamples(Resamples::Table);
        let stats = bootstrap(&[&d[..]], reps, cfg.bootstrap_seed, |s| median(&s[0]));
        let (lo, hi) = percentile_interval(&stats, cfg.confidence);
        Self {
            median: median(&d),
            lo,
            hi,
            seeds: d.len(),
            p_value: bootstrap_p_value_at(&stats, 0.0),
        }
    }

    fn decidable(&self) -> bool {
        self.seeds >= MIN_RUNS_FOR_VERDICT
    }

    /// The verdict of the interval alone, and kept family-wise at Holm's `adjusted` p-value.
    fn verdicts(&self, adjusted: f64, cfg: &ReportConfig) -> (Verdict, Verdict) {
        let verdict = Verdict::of_interval((self.lo, self.hi), 0.0, self.decidable());
        (verdict, verdict.family_wise(adjusted, 1.0 - cfg.confidence))
    }
}

/// The mark of a cell: decided family-wise (filled), per comparison only (open), or neither.
fn mark(verdict: Verdict, family: Verdict) -> &'static str {
    match (verdict, family) {
        (_, Verdict::Better) => " ▲",
        (_, Verdict::Worse) => " ▼",
        (Verdict::Better, _) => " △",
        (Verdict::Worse, _) => " ▽",
        (Verdict::TooFewRuns, _) => " (few)",
        _ => "",
    }
}

/// One axis's learned families against the PD: a row per family, a column per point, the
/// median paired difference [interval] and its mark; Holm over every decidable cell.
pub fn over_pd_table(cells: &Cells, axis: usize, families: &[String], cfg: &ReportConfig) -> Table {
    let Some(pd) = cells.get(&(axis, PD.to_string())) else {
        return Table::default();
    };
    let pd: Vec<f64> = pd.iter().map(|s| median(s.returns())).collect();
    let rows: Vec<(&String, Vec<OverPd>)> = families
        .iter()
        .filter(|f| f.as_str() != PD)
        .filter_map(|f| cells.get(&(axis, f.clone())).map(|p| (f, p)))
        .map(|(f, points)| {
            let over = points.iter().zip(&pd).map(|(s, &v)| OverPd::of(s, v, cfg));
            (f, over.collect())
        })
        .collect();
    let p_values: Vec<f64> = (rows.iter().flat_map(|(_, o)| o))
        .map(|o| if o.decidable() { o.p_value } else { f64::NAN })
        .collect();
    let mut adjusted = holm(&p_values).into_iter();
    let xs: Vec<f64> = cells[&(axis, PD.to_string())].iter().map(|s| s.x).collect();
    let mut t = Table {
        headers: ["family", "seeds"]
            .into_iter()
            .map(String::from)
            .chain(xs.iter().map(|x| format!("{x}")))
            .collect(),
        csv_headers: ["family", "seeds"]
            .into_iter()
            .map(String::from)
            .chain((0..xs.len()).flat_map(|k| {
                [
                    "median",
                    "lo",
                    "hi",
                    "p_value",
                    "holm_p_value",
                    "family_verdict",
                ]
                .map(|w| format!("point_{k}_{w}"))
            }))
            .collect(),
        ..Table::default()
    };
    let words = Words {
        better: "above the PD",
        worse: "below the PD",
    };
    for (family, over) in rows {
        let seeds = over.first().map_or(0, |o| o.seeds).to_string();
        let mut pretty_row = vec![family.clone(), seeds.clone()];
        let mut raw_row = vec![family.clone(), seeds];
        for o in over {
            let adj = adjusted.next().unwrap_or(f64::NAN);
            let (verdict, family_verdict) = o.verdicts(adj, cfg);
            pretty_row.push(format!(
                "{:+.1} [{:+.1}, {:+.1}]{}",
                o.median,
                o.lo,
                o.hi,
                mark(verdict, family_verdict)
            ));
            raw_row.extend([
                raw(Some(o.median)),
                raw(Some(o.lo)),
                raw(Some(o.hi)),
                raw(Some(o.p_value)),
                raw(Some(adj)),
                words.of(family_verdict).to_string(),
            ]);
        }
        t.pretty.push(pretty_row);
        t.raw.push(raw_row);
    }
    t
}

/// What the over-the-PD table shows, for its intro.
pub fn over_pd_note(cfg: &ReportConfig) -> String {
    let pct = format!("{:.0} %", 100.0 * cfg.confidence);
    format!(
        "Each learned family against the PD at every point: the median over the family's seeds of (the seed's SPEC-reward \
         return minus the PD's), both on the same episodes, with its {pct} percentile interval over resampled seeds \
         ({} resamples). ▲ / ▼: the interval lies above / below 0 and Holm's step-down over every cell of this table with \
         at least {MIN_RUNS_FOR_VERDICT} seeds (two-sided bootstrap p-values of a median difference of 0) keeps it at {pct}, \
         so that the chance of any wrong mark in the table is at most {:.0} %; △ / ▽: decided by the interval alone, not \
         family-wise; (few): fewer than {MIN_RUNS_FOR_VERDICT} seeds.\n\n",
        cfg.resamples(Resamples::Table),
        100.0 * (1.0 - cfg.confidence),
    )
}

/// One comparison of two families at one point.
struct Pair {
    a: String,
    b: String,
    x: f64,
}

/// The point of an axis where the PD's return is lowest (its first such, if tied), or None
/// without the PD.
pub fn hardest_point(cells: &Cells, axis: usize) -> Option<usize> {
    let pd = cells.get(&(axis, PD.to_string()))?;
    (0..pd.len()).min_by(|&i, &j| median(pd[i].returns()).total_cmp(&median(pd[j].returns())))
}

/// One axis's families against each other at the PD's hardest point: P(a seed of the first
/// family scores a higher SPEC return than a seed of the second), for every pair
/// [`FamilyLabel::compared_with`] names with enough seeds on both sides, decided as one family.
pub fn pairs_table(cells: &Cells, axis: usize, families: &[String], cfg: &ReportConfig) -> Table {
    let Some(k) = hardest_point(cells, axis) else {
        return Table::default();
    };
    let at = |f: &String| cells.get(&(axis, f.clone())).and_then(|p| p.get(k));
    let mut compared = Vec::new();
    for (i, a) in families.iter().enumerate() {
        for b in &families[i + 1..] {
            let (Some(la), Some(lb)) = (FamilyLabel::parse(a), FamilyLabel::parse(b)) else {
                continue;
            };
            let (Some(sa), Some(sb)) = (at(a), at(b)) else {
                continue;
            };
            let enough = sa.returns().len().min(sb.returns().len()) >= MIN_RUNS_FOR_VERDICT;
            if la.compared_with(&lb) && enough {
                let pair = Pair {
                    a: a.clone(),
                    b: b.clone(),
                    x: sa.x,
                };
                compared.push((pair, Improvement::of(sa.returns(), sb.returns(), cfg)));
            }
        }
    }
    let words = Words {
        better: "first holds better",
        worse: "second holds better",
    };
    let rows: Vec<Decided<Pair>> = decided(compared, words, cfg);
    let columns = Columns::new()
        .column("point", &["x"], |r: &Decided<Pair>| {
            (format!("{}", r.of.x), vec![raw(Some(r.of.x))])
        })
        .column("first", &["first"], |r: &Decided<Pair>| {
            (r.of.a.clone(), vec![r.of.a.clone()])
        })
        .column("second", &["second"], |r: &Decided<Pair>| {
            (r.of.b.clone(), vec![r.of.b.clone()])
        });
    let mut t = improvement_columns(columns, "P(first > second)", &["p", "lo", "hi"]).table(&rows);
    t.notes = format!("\n{}\n", decisions_note(cfg, rows.len()));
    t
}

/// What the pairs table shows, for its intro.
pub fn pairs_note(cfg: &ReportConfig) -> String {
    format!(
        "Families against each other at the axis's point where the PD's return is lowest: the probability that a seed of \
         the first family scores a higher SPEC-reward return there than a seed of the second ({:.0} % interval over \
         resampled seeds), both scored on the same episodes. Compared: families trained at the same p that are cells of \
         one study, or the same algorithm in two studies without variants (TD3 against the SPEC learner under one \
         sampler), with at least {MIN_RUNS_FOR_VERDICT} seeds a side.\n\n",
        100.0 * cfg.confidence,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::robustness_cells::METRICS;

    fn seeds(x: f64, returns: &[f64]) -> Seeds {
        let mut s = Seeds {
            x,
            ..Seeds::default()
        };
        s.values[0] = returns.to_vec();
        for v in &mut s.values[1..METRICS.len()] {
            *v = vec![f64::NAN; returns.len()];
        }
        s
    }

    #[test]
    fn labels_parse_into_their_parts() {
        let l = FamilyLabel::parse("fidelity: aerdpg p=0 [td3-norm]").unwrap();
        assert_eq!(
            l,
            FamilyLabel {
                study: "fidelity",
                algorithm: "aerdpg",
                p: "0",
                variant: Some("td3-norm")
            }
        );
        let t = FamilyLabel::parse("table2: per-ddpg p=0.25").unwrap();
        assert_eq!((t.algorithm, t.p, t.variant), ("per-ddpg", "0.25", None));
        assert!(FamilyLabel::parse(PD).is_none());
        let s = FamilyLabel::parse("sound-learners: per-ddpg p=0.25").unwrap();
        assert!(t.compared_with(&s), "the learner's effect under PER");
        let f = FamilyLabel::parse("fidelity: td3 p=0.25 [x]").unwrap();
        assert!(!f.compared_with(&t), "another study with a variant");
        let t0 = FamilyLabel::parse("table2: per-ddpg p=0").unwrap();
        assert!(!t0.compared_with(&s), "another p");
    }

    #[test]
    fn a_family_wholly_above_the_pd_is_marked_family_wise() {
        let cfg = ReportConfig::default();
        let mut cells = Cells::new();
        cells.insert(
            (0, PD.to_string()),
            vec![seeds(0.0, &[-20.0]), seeds(1.0, &[-60.0])],
        );
        // Ten seeds 5 to 6.8 above the PD at both points (median 5.9), and ten straddling it.
        let above: Vec<f64> = (0..10).map(|i| -15.0 + 0.2 * i as f64).collect();
        let mixed: Vec<f64> = (0..10).map(|i| -25.0 + i as f64).collect();
        let shifted = |v: &[f64]| v.iter().map(|r| r - 40.0).collect::<Vec<_>>();
        cells.insert(
            (0, "a: x p=0".to_string()),
            vec![seeds(0.0, &above), seeds(1.0, &shifted(&above))],
        );
        cells.insert(
            (0, "b: x p=0".to_string()),
            vec![seeds(0.0, &mixed), seeds(1.0, &shifted(&mixed))],
        );
        let families = super::super::robustness_cells::families(&cells);
        let t = over_pd_table(&cells, 0, &families, &cfg);
        assert_eq!(t.pretty.len(), 2);
        assert!(t.pretty[0][2].starts_with("+5.9 ") && t.pretty[0][2].ends_with('▲'));
        assert!(!t.pretty[1][2].contains('▲') && !t.pretty[1][2].contains('▼'));
        assert_eq!(hardest_point(&cells, 0), Some(1));
        // At the hardest point every seed of the first (-55 .. -53.2) is above every seed of
        // the second (-65 .. -56): P = 1.
        let p = pairs_table(&cells, 0, &families, &cfg);
        assert_eq!(p.raw.len(), 1);
        assert_eq!(p.raw[0][..4], ["1", "a: x p=0", "b: x p=0", "1"]);
    }
}
