//! The columns the report's tables share: the leading ones that name each row's cell
//! ([`CellColumns`]) and the closing ones of every comparing table, what each comparison
//! decides ([`decision_columns`], explained by [`decisions_note`]; with the probability of
//! improvement before them, [`improvement_columns`]).

use super::cells::{axis_value, varying_axes, CellKey};
use super::comparison::{Decided, Decision, Verdict, MIN_RUNS_FOR_VERDICT};
use super::decide::LargeEffect;
use super::settings::ReportConfig;
use super::table::{pretty, raw, Columns};

/// The leading columns of a per-cell table: the algorithm (unless left out), p (unless the
/// table aggregates over it), every grid axis whose value differs between the cells, and the
/// variant if there are any.
pub struct CellColumns {
    algorithm: bool,
    p: bool,
    axes: Vec<String>,
    variants: bool,
    /// The cells learn with both learners: the CSV names each cell's (the Markdown's
    /// algorithm label does already, `TD3 + PER`).
    learners: bool,
}

impl CellColumns {
    /// The columns that tell `keys` apart, with or without the algorithm.
    pub fn of(keys: &[&CellKey], algorithm: bool) -> Self {
        let (axes, variants) = varying_axes(keys);
        Self {
            algorithm,
            p: true,
            axes,
            variants,
            learners: keys.iter().any(|k| !k.same_learner(keys[0])),
        }
    }

    /// The same columns without p, for a table of settings aggregated over it.
    pub fn without_p(self) -> Self {
        Self { p: false, ..self }
    }

    fn names(&self, variant: bool, learner: bool) -> Vec<String> {
        let mut h: Vec<String> = Vec::new();
        if learner {
            h.push("learner".into());
        }
        if self.algorithm {
            h.push("algorithm".into());
        }
        if self.p {
            h.push("p".into());
        }
        h.extend(self.axes.iter().cloned());
        if variant {
            h.push("variant".into());
        }
        h
    }

    /// Headers of the Markdown and LaTeX table.
    pub fn headers(&self) -> Vec<String> {
        self.names(self.variants, false)
    }

    /// Headers of the CSV (the variant column always, so that every CSV has the same shape;
    /// the learner where the cells have both).
    pub fn csv_headers(&self) -> Vec<String> {
        self.names(true, self.learners)
    }

    fn values(&self, key: &CellKey, p: f64, label: bool, variant: bool) -> Vec<String> {
        let mut v: Vec<String> = Vec::new();
        if !label && self.learners {
            v.push(key.learner_name().to_string());
        }
        if self.algorithm {
            v.push(if label {
                key.algorithm_label()
            } else {
                key.algorithm().name().to_string()
            });
        }
        if self.p {
            v.push(p.to_string());
        }
        v.extend(self.axes.iter().map(|a| axis_value(key, a)));
        if variant {
            v.push(key.setting.variant.clone().unwrap_or_default());
        }
        v
    }

    /// These columns as the first of a table of typed rows, each row naming its cell and p by
    /// `cell` (p unused where the columns are [`CellColumns::without_p`]).
    pub fn leading<'a, R>(self, cell: impl Fn(&R) -> (&CellKey, f64) + 'a) -> Columns<'a, R> {
        let (headers, csv_headers) = (self.headers(), self.csv_headers());
        Columns::new().group(headers, csv_headers, move |r| {
            let (key, p) = cell(r);
            (
                self.values(key, p, true, self.variants),
                self.values(key, p, false, true),
            )
        })
    }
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

/// `columns` followed by each row's probability of improvement (headed `header`, in the CSV
/// as `csv`: P and its interval's bounds) and then its [`decision_columns`].
pub fn improvement_columns<'a, T: 'a>(
    columns: Columns<'a, Decided<T>>,
    header: impl Into<String>,
    csv: &[&str; 3],
) -> Columns<'a, Decided<T>> {
    let columns = columns.column(header, csv, |r: &Decided<T>| {
        (r.better.cell.clone(), r.better.raw().to_vec())
    });
    decision_columns(columns, |r: &Decided<T>| &r.decision)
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
    use crate::report::comparison::{decisions, Improvement, Words};
    use crate::report::table::Table;

    fn cfg() -> ReportConfig {
        ReportConfig {
            bootstrap_reps: 2000,
            ..ReportConfig::default()
        }
    }

    /// The decision columns alone, as a table of the decisions.
    fn rendered(d: &[Decision]) -> Table {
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
