//! One comparison of two sets of runs by the probability of improvement, and the columns
//! every comparing table ends with: the verdict, its family-wise reading, and what the runs
//! can decide (the definitions are in [`super::decide`]).

use super::decide::{bootstrap_p_value, detectable_p, holm, runs_needed, LargeEffect};
use super::stats::{
    average_probability_of_improvement, bootstrap, pairs, percentile_interval,
    probability_of_improvement, Resamples,
};
use super::table::{pretty, raw, Columns};
use super::ReportConfig;

/// Fewest runs on each side for a verdict: below it the bootstrap interval of a probability
/// of improvement is too coarse to decide anything (one run against one gives 0 or 1 exactly).
pub const MIN_RUNS_FOR_VERDICT: usize = 5;

/// The probability that a run with values `a` is better than one with values `b` (higher is
/// better), with its interval and bootstrap p-value.
#[derive(Debug, Clone)]
pub struct Improvement {
    /// P(a > b) + P(a = b) / 2, averaged over strata.
    pub p: f64,
    /// Lower bound of the percentile interval.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Two-sided bootstrap p-value of P = 1/2.
    pub p_value: f64,
    /// Runs on each side, per stratum.
    pub strata: Vec<(usize, usize)>,
    /// The table cell: "p [lo, hi] (n vs m runs)".
    pub cell: String,
}

impl Improvement {
    /// The probability of improvement of `a` over `b` with its interval from independent
    /// resamples of each side.
    pub fn of(a: &[f64], b: &[f64], cfg: &ReportConfig) -> Self {
        let reps = cfg.resamples(Resamples::Table);
        let resamples = bootstrap(&[a, b], reps, cfg.bootstrap_seed, |s| {
            probability_of_improvement(&s[0], &s[1])
        });
        Self::new(
            probability_of_improvement(a, b),
            &resamples,
            cfg,
            vec![(a.len(), b.len())],
        )
    }

    /// The probability averaged over strata (`(a, b)` pairs: the values of p), with its
    /// stratified-bootstrap interval.
    pub fn across(strata: &[(Vec<f64>, Vec<f64>)], cfg: &ReportConfig) -> Self {
        let samples: Vec<&[f64]> = strata.iter().flat_map(|(x, y)| [&x[..], &y[..]]).collect();
        let reps = cfg.resamples(Resamples::Table);
        let resamples = bootstrap(&samples, reps, cfg.bootstrap_seed, |s| {
            average_probability_of_improvement(pairs(s))
        });
        let sizes = strata.iter().map(|(x, y)| (x.len(), y.len())).collect();
        Self::new(
            average_probability_of_improvement(pairs(&samples)),
            &resamples,
            cfg,
            sizes,
        )
    }

    fn new(p: f64, resamples: &[f64], cfg: &ReportConfig, strata: Vec<(usize, usize)>) -> Self {
        let (lo, hi) = percentile_interval(resamples, cfg.confidence);
        let (n, m) = total_runs(&strata);
        let cell = format!(
            "{} [{}, {}] ({n} vs {m} runs)",
            pretty(Some(p), 2),
            pretty(Some(lo), 2),
            pretty(Some(hi), 2),
        );
        Self {
            p,
            lo,
            hi,
            p_value: bootstrap_p_value(resamples),
            strata,
            cell,
        }
    }

    /// Runs on each side over every stratum.
    pub fn runs(&self) -> (usize, usize) {
        total_runs(&self.strata)
    }

    /// The three CSV values: P and its interval.
    pub fn raw(&self) -> [String; 3] {
        [raw(Some(self.p)), raw(Some(self.lo)), raw(Some(self.hi))]
    }

    /// What the interval decides on its own.
    pub fn verdict(&self) -> Verdict {
        if self
            .strata
            .iter()
            .any(|&(n, m)| n.min(m) < MIN_RUNS_FOR_VERDICT)
        {
            Verdict::TooFewRuns
        } else if self.lo > 0.5 {
            Verdict::Better
        } else if self.hi < 0.5 {
            Verdict::Worse
        } else {
            Verdict::NotResolved
        }
    }
}

/// Runs on each side summed over `strata`.
fn total_runs(strata: &[(usize, usize)]) -> (usize, usize) {
    strata.iter().fold((0, 0), |(n, m), (x, y)| (n + x, m + y))
}

/// What a comparison decides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The interval lies above 1/2.
    Better,
    /// The interval lies below 1/2.
    Worse,
    /// The interval spans 1/2.
    NotResolved,
    /// Fewer than [`MIN_RUNS_FOR_VERDICT`] runs on a side.
    TooFewRuns,
}

/// How a table words its verdicts: what "better" and "worse" mean in it.
#[derive(Debug, Clone, Copy)]
pub struct Words {
    /// The first side is better.
    pub better: &'static str,
    /// The second side is better.
    pub worse: &'static str,
}

impl Words {
    /// A verdict in these words.
    pub fn of(self, v: Verdict) -> &'static str {
        match v {
            Verdict::Better => self.better,
            Verdict::Worse => self.worse,
            Verdict::NotResolved => "not resolved",
            Verdict::TooFewRuns => "too few runs",
        }
    }
}

/// What one comparison of a table decides, for the columns that end every comparing table
/// after its P cell ([`decision_columns`]): the verdict, the family-wise verdict (Holm over
/// the table's comparisons), the large-effect reading, the smallest P the runs detect, and
/// the runs a side an unresolved comparison's P would need.
#[derive(Debug, Clone, Copy)]
pub struct Decision {
    /// How the table words its verdicts.
    pub words: Words,
    /// What the interval decides on its own.
    pub verdict: Verdict,
    /// Two-sided bootstrap p-value of P = 1/2.
    pub p_value: f64,
    /// Holm's adjusted p-value over the table's family (NaN for too few runs).
    pub holm_p_value: f64,
    /// The verdict kept family-wise.
    pub family_verdict: Verdict,
    /// The large-effect reading (none with too few runs).
    pub large: Option<LargeEffect>,
    /// The smallest P the runs at hand detect.
    pub detectable: f64,
    /// Runs a side the observed P would need, for an unresolved comparison.
    pub needed: Option<usize>,
}

/// A row of a comparing table: what it compares (`of`), the probability of improvement and
/// what the runs decide of it.
pub struct Decided<T> {
    /// What the row compares (its cells, and anything else the table shows of them).
    pub of: T,
    /// The probability of improvement.
    pub better: Improvement,
    /// What it decides, read within the table's family.
    pub decision: Decision,
}

/// The comparisons `compared` (each what it compares and its probability of improvement)
/// decided as one family ([`decisions`]), in the order given.
pub fn decided<T>(
    compared: Vec<(T, Improvement)>,
    words: Words,
    cfg: &ReportConfig,
) -> Vec<Decided<T>> {
    let family: Vec<&Improvement> = compared.iter().map(|(_, i)| i).collect();
    let decisions = decisions(&family, words, cfg);
    compared
        .into_iter()
        .zip(decisions)
        .map(|((of, better), decision)| Decided {
            of,
            better,
            decision,
        })
        .collect()
}

/// The decisions of a family of comparisons (one table), in the order given, worded by
/// `words`. Holm's step-down runs over the comparisons that have enough runs for a verdict.
pub fn decisions(family: &[&Improvement], words: Words, cfg: &ReportConfig) -> Vec<Decision> {
    let alpha = 1.0 - cfg.confidence;
    let decidable: Vec<f64> = family
        .iter()
        .map(|i| {
            if i.verdict() == Verdict::TooFewRuns {
                f64::NAN
            } else {
                i.p_value
            }
        })
        .collect();
    let adjusted = holm(&decidable);
    family
        .iter()
        .zip(adjusted)
        .map(|(i, adj)| {
            let verdict = i.verdict();
            let family_verdict = match verdict {
                Verdict::Better | Verdict::Worse if adj > alpha => Verdict::NotResolved,
                v => v,
            };
            Decision {
                words,
                verdict,
                p_value: i.p_value,
                holm_p_value: adj,
                family_verdict,
                // One or two runs a side give degenerate intervals ([1, 1] for one against
                // one): they show no effect, large or small.
                large: (verdict != Verdict::TooFewRuns).then(|| LargeEffect::of(i.lo, i.hi)),
                detectable: detectable_p(&i.strata, cfg.confidence),
                needed: (verdict == Verdict::NotResolved)
                    .then(|| runs_needed(i.p, i.strata.len(), cfg.confidence))
                    .flatten(),
            }
        })
        .collect()
}

/// `columns` followed by the decision columns of each row's [`Decision`] (`decision`).
pub fn decision_columns<'a, R>(
    columns: Columns<'a, R>,
    decision: impl Fn(&R) -> &Decision + Copy + 'a,
) -> Columns<'a, R> {
    let word = |d: &Decision, v: Verdict| d.words.of(v).to_string();
    columns
        .column(
            "verdict",
            &["verdict", "p_value", "holm_p_value"],
            move |r| {
                let d = decision(r);
                (
                    word(d, d.verdict),
                    vec![
                        word(d, d.verdict),
                        raw(Some(d.p_value)),
                        raw(Some(d.holm_p_value)),
                    ],
                )
            },
        )
        .column("family-wise (Holm)", &["family_verdict"], move |r| {
            let d = decision(r);
            (word(d, d.family_verdict), vec![word(d, d.family_verdict)])
        })
        .column(
            "large effect (P > 0.75, or < 0.25 against)",
            &["large_effect"],
            move |r| {
                let large = decision(r).large;
                (
                    large.map_or("-", LargeEffect::text).to_string(),
                    vec![large.map_or("", LargeEffect::code).to_string()],
                )
            },
        )
        .column(
            "smallest P detectable (80 % power)",
            &["detectable_p"],
            move |r| {
                let detectable = decision(r).detectable;
                let text = if detectable < 1.0 {
                    pretty(Some(detectable), 2)
                } else {
                    "none below 1".into()
                };
                (text, vec![raw(Some(detectable))])
            },
        )
        .column(
            "runs a side its P would need (planning)",
            &["runs_needed_per_side"],
            move |r| {
                let d = decision(r);
                let text = match (d.verdict, d.needed) {
                    (Verdict::NotResolved, Some(n)) => format!("~{n}"),
                    (Verdict::NotResolved, None) => "none (P = 0.5)".into(),
                    _ => "-".into(),
                };
                (
                    text,
                    vec![d.needed.map_or(String::new(), |n| n.to_string())],
                )
            },
        )
}

/// The paragraph that explains the [`decision_columns`] in a table's intro, for a family of `family`
/// comparisons.
pub fn decisions_note(cfg: &ReportConfig, family: usize) -> String {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    format!(
        "Verdict: an interval above 0.5 decides for the first side, below 0.5 for the second, across 0.5 the runs cannot \
         tell; with fewer than {MIN_RUNS_FOR_VERDICT} runs on a side there are too few runs to decide. The level is per \
         comparison: of {family} comparisons decided at {pct} each, about {:.1} may be decided wrongly by chance. \
         Family-wise: the same verdict kept only where Holm's step-down over the table's {family} comparisons (two-sided \
         bootstrap p-values of P = 0.5) still decides it at {pct}, so that the chance of any wrong verdict in the table is \
         at most {:.0} %; comparisons that share runs (a shared reference, one algorithm against two) rise and fall \
         together, and this reading does not assume otherwise. Large effect: the interval entirely above 0.75 (shown), \
         entirely below 0.25 (shown against), or inside (0.25, 0.75) (ruled out either way; ruled out on one side only \
         when the interval stays off just that side). Smallest P detectable: the P that a two-sided rank test at {pct} \
         detects with 80 % power with the runs at hand (Noether's formula). Runs a side its P would need: for an \
         unresolved comparison, the runs on each side (per p, where P is averaged over p) with which a true P equal to \
         the observed one would be detected at 80 % power: a planning figure, not a result (the observed P is itself \
         uncertain).",
        family as f64 * (1.0 - cfg.confidence),
        (1.0 - cfg.confidence) * 100.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> ReportConfig {
        ReportConfig {
            bootstrap_reps: 2000,
            ..ReportConfig::default()
        }
    }

    /// The decision columns alone, as a table of the decisions.
    fn rendered(d: &[Decision]) -> crate::report::table::Table {
        let t = decision_columns(Columns::new(), |d: &Decision| d).table(d);
        assert_eq!(t.headers.len(), 5);
        assert_eq!(
            t.csv_headers,
            [
                "verdict",
                "p_value",
                "holm_p_value",
                "family_verdict",
                "large_effect",
                "detectable_p",
                "runs_needed_per_side"
            ]
        );
        t
    }

    fn interval(lo: f64, hi: f64, runs: usize) -> Improvement {
        Improvement {
            p: (lo + hi) / 2.0,
            lo,
            hi,
            p_value: f64::NAN,
            strata: vec![(runs, runs)],
            cell: String::new(),
        }
    }

    #[test]
    fn an_interval_decides_only_when_it_excludes_one_half() {
        assert_eq!(interval(0.51, 1.0, 10).verdict(), Verdict::Better);
        assert_eq!(interval(0.0, 0.49, 10).verdict(), Verdict::Worse);
        for (lo, hi) in [(0.5, 1.0), (0.0, 0.5), (0.2, 0.8)] {
            assert_eq!(interval(lo, hi, 10).verdict(), Verdict::NotResolved);
        }
        assert_eq!(interval(0.9, 1.0, 4).verdict(), Verdict::TooFewRuns);
    }

    #[test]
    fn a_decided_comparison_can_fall_family_wise() {
        let c = cfg();
        // Clearly apart: decided alone and in a family of six.
        let high: Vec<f64> = (0..10).map(|i| 10.0 + i as f64).collect();
        let low: Vec<f64> = (0..10).map(|i| i as f64).collect();
        let clear = Improvement::of(&high, &low, &c);
        // Overlapping by a little: P = 0.79, decided alone at 95 % but with a p-value
        // that Holm's step-down over six comparisons does not keep.
        let a: Vec<f64> = (0..10).map(|i| i as f64 + 3.0).collect();
        let b: Vec<f64> = (0..10).map(|i| i as f64 - 0.5).collect();
        let near = Improvement::of(&a, &b, &c);
        assert_eq!(near.verdict(), Verdict::Better, "{near:?}");
        assert!(near.p_value < 0.05 && 6.0 * near.p_value > 0.05, "{near:?}");
        let same = Improvement::of(&a, &a, &c);
        let family = [&clear, &near, &same, &same, &same, &same];
        let words = Words {
            better: "better",
            worse: "worse",
        };
        let d = decisions(&family, words, &c);
        assert_eq!(d[0].verdict, Verdict::Better);
        assert_eq!(d[0].family_verdict, Verdict::Better);
        assert_eq!(d[1].verdict, Verdict::Better);
        assert_eq!(d[1].family_verdict, Verdict::NotResolved);
        assert_eq!(d[2].verdict, Verdict::NotResolved);
        // As the table shows them: the unresolved one at P = 0.5 needs no finite number of
        // runs; the decided ones none.
        let t = rendered(&d);
        assert_eq!(t.pretty[0][..2], ["better", "better"]);
        assert_eq!(t.pretty[1][..2], ["better", "not resolved"]);
        assert_eq!(t.pretty[2][0], "not resolved");
        assert_eq!(t.pretty[2][4], "none (P = 0.5)");
        assert_eq!(t.pretty[0][4], "-");
        assert_eq!(t.pretty[0][2], "shown (P > 0.75)");
        assert_eq!(t.pretty[0][3], "0.86");
        // Alone, the near one keeps its verdict family-wise too.
        let d = decisions(&[&near], words, &c);
        assert_eq!(d[0].family_verdict, Verdict::Better);
    }

    #[test]
    fn too_few_runs_are_not_counted_in_the_family() {
        let c = cfg();
        let high: Vec<f64> = (0..10).map(|i| 10.0 + i as f64).collect();
        let low: Vec<f64> = (0..10).map(|i| i as f64).collect();
        let clear = Improvement::of(&high, &low, &c);
        let few = Improvement::of(&high[..2], &low[..2], &c);
        assert_eq!(few.verdict(), Verdict::TooFewRuns);
        let words = Words {
            better: "b",
            worse: "w",
        };
        let d = decisions(&[&clear, &few], words, &c);
        let t = rendered(&d);
        let csv = |row: usize, name: &str| {
            let i = t.csv_headers.iter().position(|h| h == name).unwrap();
            t.raw[row][i].clone()
        };
        assert_eq!(csv(1, "family_verdict"), "too few runs");
        assert_eq!(t.pretty[1][2], "-");
        assert_eq!(csv(1, "holm_p_value"), "");
        assert_eq!(csv(1, "large_effect"), "");
        // Holm over one comparison: the p-value itself.
        assert_eq!(csv(0, "holm_p_value"), raw(Some(clear.p_value)));
        assert_eq!(csv(0, "p_value"), raw(Some(clear.p_value)));
    }
}
