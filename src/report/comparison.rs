//! One comparison of two sets of runs by the probability of improvement, and what a family
//! of them decides: the verdict, its family-wise reading, and what the runs can decide (the
//! definitions are in [`super::decide`]; the columns that show them, in
//! [`crate::report::columns`]).

use super::decide::{bootstrap_p_value, detectable_p, holm, runs_needed, LargeEffect};
use super::format::{pretty, raw};
use super::settings::{ReportConfig, Resamples};
use super::stats::{
    average_probability_of_improvement, bootstrap, pairs, percentile_interval,
    probability_of_improvement,
};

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
        let enough = self
            .strata
            .iter()
            .all(|&(n, m)| n.min(m) >= MIN_RUNS_FOR_VERDICT);
        Verdict::of_interval((self.lo, self.hi), 0.5, enough)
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

impl Verdict {
    /// What an interval `(lo, hi)` decides against the value of no effect, `null`: better
    /// above it, worse below it, unresolved across it; too few runs unless `enough_runs`.
    pub fn of_interval((lo, hi): (f64, f64), null: f64, enough_runs: bool) -> Self {
        if !enough_runs {
            Verdict::TooFewRuns
        } else if lo > null {
            Verdict::Better
        } else if hi < null {
            Verdict::Worse
        } else {
            Verdict::NotResolved
        }
    }

    /// This verdict as the family-wise reading keeps it: a decision stands only where Holm's
    /// `adjusted` p-value is at most `alpha`.
    pub fn family_wise(self, adjusted: f64, alpha: f64) -> Self {
        match self {
            Verdict::Better | Verdict::Worse if adjusted > alpha => Verdict::NotResolved,
            v => v,
        }
    }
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
/// after its P cell ([`crate::report::columns::decision_columns`]): the verdict, the
/// family-wise verdict (Holm over the table's comparisons), the large-effect reading, the
/// smallest P the runs detect, and the runs a side an unresolved comparison's P would need.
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
            let family_verdict = verdict.family_wise(adj, alpha);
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
