//! `verdicts`: each claim of the paper's Table 2 for AERDPG, with the paper's numbers, our
//! probability that an AERDPG run is better by the claim's measure, and the verdict.

use std::path::Path;

use super::{cell_columns, failed, readings_note_of, same_cell, sooner, CellRuns};
use crate::replay::Algorithm;
use crate::report::columns::{decision_columns, decisions_note};
use crate::report::comparison::{decided, Decided, Improvement, Words};
use crate::report::metrics::RunMetrics;
use crate::report::settings::{ReportConfig, Resamples};
use crate::report::table::{pretty, raw};

/// One of the paper's Table 2 claims for AERDPG against another algorithm.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Claim {
    /// Reaches the threshold in fewer episodes.
    Sooner,
    /// Has a higher average reward over the late stage.
    HigherReward,
    /// Has a lower reward variance over the late stage.
    LowerVariance,
}

impl Claim {
    const ALL: [Claim; 3] = [Claim::Sooner, Claim::HigherReward, Claim::LowerVariance];

    fn text(self, threshold: f64) -> String {
        match self {
            Claim::Sooner => format!("reaches {threshold} sooner"),
            Claim::HigherReward => "higher average reward".into(),
            Claim::LowerVariance => "lower reward variance".into(),
        }
    }

    /// A run's value for the claim, higher meaning better for it (so that one probability of
    /// improvement decides every claim): [`sooner`]; the average reward; minus the variance. A failed run, or a value that is not a number, is worst.
    fn value(self, failed: bool, m: &RunMetrics) -> f64 {
        if failed && self != Claim::Sooner {
            return f64::NEG_INFINITY;
        }
        let v = match self {
            Claim::Sooner => sooner(m),
            Claim::HigherReward => m.average_reward,
            Claim::LowerVariance => -m.reward_variance,
        };
        if v.is_nan() {
            f64::NEG_INFINITY
        } else {
            v
        }
    }

    /// Whether the paper's own Table 2 puts AERDPG ahead: (AERDPG, other) as the paper gives
    /// them (average reward, variance, episodes).
    fn paper(self, aerdpg: (f64, f64, f64), other: (f64, f64, f64)) -> (f64, f64, bool) {
        match self {
            Claim::Sooner => (aerdpg.2, other.2, aerdpg.2 < other.2),
            Claim::HigherReward => (aerdpg.0, other.0, aerdpg.0 > other.0),
            Claim::LowerVariance => (aerdpg.1, other.1, aerdpg.1 < other.1),
        }
    }
}

/// What a row of the verdicts table compares: a claim for AERDPG against another algorithm,
/// with the paper's own two numbers for it (AERDPG's, the other's, whether AERDPG is ahead).
struct Claimed<'a> {
    aerdpg: &'a CellRuns<'a>,
    other: &'a CellRuns<'a>,
    claim: Claim,
    paper: Option<(f64, f64, bool)>,
}

type Row<'a> = Decided<Claimed<'a>>;

/// `verdicts.{md,csv,tex}`: each of the paper's Table 2 claims for AERDPG (per setting, p and
/// other algorithm), the paper's own two numbers, the probability that an AERDPG run is better
/// by the claim's measure than a run of the other with its interval, and the verdict it gives.
pub(super) fn verdicts(
    out: &Path,
    cells: &[CellRuns],
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let mut rows = Vec::new();
    for a in cells
        .iter()
        .filter(|c| c.key.algorithm() == Algorithm::Aerdpg)
    {
        for other in [Algorithm::Ddpg, Algorithm::PerDdpg] {
            let Some(o) = same_cell(cells, a, other) else {
                continue;
            };
            for claim in Claim::ALL {
                let values = |c: &CellRuns| -> Vec<f64> {
                    c.runs
                        .iter()
                        .map(|(r, m)| claim.value(failed(r), m))
                        .collect()
                };
                let better = Improvement::of(&values(a), &values(o), cfg);
                let of =
                    |c: &CellRuns| crate::report::paper::table2_of(&c.key, a.p, cfg.td3_as_paper);
                let paper = of(a).zip(of(o)).map(|(pa, po)| claim.paper(pa, po));
                let claimed = Claimed {
                    aerdpg: a,
                    other: o,
                    claim,
                    paper,
                };
                rows.push((claimed, better));
            }
        }
    }
    if rows.is_empty() {
        return Ok(String::new());
    }
    let words = Words {
        better: "holds",
        worse: "does not hold (the other is better)",
    };
    let rows = decided(rows, words, cfg);
    let threshold = cfg.threshold;
    let columns = cell_columns(cells, false)
        .leading(|r: &Row| (&r.of.aerdpg.key, r.of.aerdpg.p))
        .column("AERDPG ...", &["claim"], move |r: &Row| {
            (
                r.of.claim.text(threshold),
                vec![format!("{:?}", r.of.claim)],
            )
        })
        .column("than", &["other"], |r: &Row| {
            let o = &r.of.other.key;
            (o.algorithm_label(), vec![o.algorithm().name().to_string()])
        })
        .column(
            "paper: AERDPG vs the other",
            &["paper_aerdpg", "paper_other", "paper_aerdpg_ahead"],
            |r: &Row| {
                let digits = if r.of.claim == Claim::Sooner { 0 } else { 2 };
                let text = r.of.paper.map_or("n/a".to_string(), |(pa, po, ahead)| {
                    let ahead = if ahead {
                        "AERDPG ahead"
                    } else {
                        "the other ahead"
                    };
                    let (pa, po) = (pretty(Some(pa), digits), pretty(Some(po), digits));
                    format!("{pa} vs {po} ({ahead})")
                });
                let (pa, po, ahead) =
                    r.of.paper
                        .map_or((None, None, String::new()), |(pa, po, ahead)| {
                            (Some(pa), Some(po), ahead.to_string())
                        });
                (text, vec![raw(pa), raw(po), ahead])
            },
        )
        .column(
            format!("P(an AERDPG run is better) [{pct} CI]"),
            &[
                "p_better",
                "p_better_ci_low",
                "p_better_ci_high",
                "runs_aerdpg",
                "runs_other",
            ],
            |r: &Row| {
                let (n, m) = r.better.runs();
                let mut cells = r.better.raw().to_vec();
                cells.extend([n.to_string(), m.to_string()]);
                (r.better.cell.clone(), cells)
            },
        );
    let t = decision_columns(columns, |r: &Row| &r.decision).table(&rows);
    let intro = format!(
        "\n# The paper's Table 2 claims, decided\n\nEach claim of the paper's Table 2 for AERDPG against DDPG and \
         PER-DDPG, with the paper's own two numbers, and from our runs the probability that an AERDPG run is better by the \
         claim's measure than a run of the other (the Mann-Whitney statistic over all pairs of runs, ties one half): \
         fewer episodes to {} (a run that never reaches it is behind every run that does: censored, not dropped), a higher \
         average reward, a lower reward variance (both over the late stage, as in Table 2); a failed run is worst on \
         reward and variance. {pct} percentile intervals from {} bootstrap resamples, each algorithm's runs resampled on \
         their own. The claim holds when the interval lies above 0.5 and does not hold when it lies below. {}{}\n\n",
        cfg.threshold,
        cfg.resamples(Resamples::Table),
        decisions_note(cfg, rows.len()),
        readings_note_of(cells, cfg),
    );
    Ok(t.write_all(
        out,
        "verdicts",
        &intro,
        "The paper's Table 2 claims, decided",
    )?)
}

#[cfg(test)]
mod tests {
    use super::Claim;
    use crate::report::metrics::RunMetrics;
    use crate::report::stats::probability_of_improvement;

    fn run(episodes: Option<usize>, average_reward: f64, reward_variance: f64) -> RunMetrics {
        RunMetrics {
            average_reward,
            reward_variance,
            late_median: average_reward,
            late_trailing_min: f64::NAN,
            episodes_to_threshold: episodes,
            episodes: 2000,
            episodes_to_threshold_raw: episodes,
        }
    }

    /// Censored runs (never at the threshold) rank behind every run that reached it, whenever
    /// it did, and tie with each other; failed runs are worst on reward and variance.
    #[test]
    fn claim_values_rank_censored_and_failed_runs_as_a_reviewer_would() {
        let sooner = |e: Option<usize>| Claim::Sooner.value(false, &run(e, 0.0, 0.0));
        let (early, late, never) = (sooner(Some(500)), sooner(Some(1999)), sooner(None));
        assert!(early > late && late > never);
        assert_eq!(probability_of_improvement(&[late; 5], &[never; 5]), 1.0);
        assert_eq!(probability_of_improvement(&[never; 3], &[never; 4]), 0.5);
        assert_eq!(
            probability_of_improvement(&[early, never], &[late, never]),
            0.625
        );
        let good = run(Some(600), -20.0, 30.0);
        let not_a_number = run(Some(600), f64::NAN, f64::NAN);
        for claim in [Claim::HigherReward, Claim::LowerVariance] {
            assert_eq!(claim.value(false, &not_a_number), f64::NEG_INFINITY);
        }
        for claim in [Claim::HigherReward, Claim::LowerVariance] {
            assert!(claim.value(true, &good) < claim.value(false, &run(None, -1e9, 1e12)));
        }
        assert!(
            Claim::HigherReward.value(false, &good)
                > Claim::HigherReward.value(false, &run(None, -30.0, 1.0))
        );
        assert!(
            Claim::LowerVariance.value(false, &good)
                < Claim::LowerVariance.value(false, &run(None, -30.0, 1.0))
        );
        // The paper's own comparison: (average reward, variance, episodes).
        let (aerdpg, ddpg) = ((-16.2, 30.9, 647.0), (-18.4, 41.4, 732.0));
        assert!(Claim::ALL.iter().all(|c| c.paper(aerdpg, ddpg).2));
        assert!(Claim::ALL.iter().all(|c| !c.paper(ddpg, aerdpg).2));
    }
}
