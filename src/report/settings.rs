//! The report's settings (`report.*`), read by every layer of the report: what the per-run
//! metrics are computed with and how many resamples each kind of interval draws.

use serde::{Deserialize, Serialize};

use super::metrics::MetricSettings;
use super::runs::Units;

/// Default of `report.bootstrap_reps`: resamples of every interval in the tables. At 10 000
/// the Monte Carlo error of a 2.5 % or 97.5 % point is a small fraction of the interval's
/// width (percentile intervals want about a thousand at the least; Efron and Tibshirani 1993).
pub const TABLE_RESAMPLES: usize = 10_000;

/// At most this many resamples for the interval of a Kaplan-Meier median (episodes to the
/// threshold). Each resample rebuilds a Kaplan-Meier estimate, and the median takes few
/// distinct values (episodes of the cell's own runs), each drawn by far more than 1 in 2000
/// resamples: the 2.5 and 97.5 % points fall inside runs of ties (in every committed report
/// the interpolated bounds are the nearest-rank ones), and more would only cost run time.
pub const KM_MEDIAN_RESAMPLES: usize = 2_000;

/// At most this many resamples per point of a figure's band (a learning curve has one per
/// episode and cell, a performance profile one per tau): thousands of intervals per figure,
/// drawn at the resolution of a pixel, where the Monte Carlo error of 1000 resamples does not
/// show and more would only cost run time.
pub const BAND_RESAMPLES: usize = 1_000;

/// What an interval is of, which caps the resamples it draws ([`Resamples::count`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resamples {
    /// A table's interval: `report.bootstrap_reps` resamples.
    Table,
    /// A Kaplan-Meier median's: at most [`KM_MEDIAN_RESAMPLES`].
    KmMedian,
    /// A point of a figure's band: at most [`BAND_RESAMPLES`].
    Band,
}

impl Resamples {
    /// Resamples drawn for this interval when the report asks for `bootstrap_reps`.
    pub fn count(self, bootstrap_reps: usize) -> usize {
        match self {
            Resamples::Table => bootstrap_reps,
            Resamples::KmMedian => bootstrap_reps.min(KM_MEDIAN_RESAMPLES),
            Resamples::Band => bootstrap_reps.min(BAND_RESAMPLES),
        }
    }
}

/// Report settings; every field is a `--set report.KEY=VALUE` key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportConfig {
    /// Bootstrap resamples per interval of a table (fewer for some: [`Resamples`]).
    pub bootstrap_reps: usize,
    /// Seed of the bootstrap: with the values an interval resamples, it keys that interval's
    /// resampling stream ([`crate::report::stats::bootstrap`]).
    pub bootstrap_seed: u64,
    /// Confidence of the intervals.
    pub confidence: f64,
    /// The return to reach.
    pub threshold: f64,
    /// Episodes of the trailing mean (and of the smoothing in the figure).
    pub window: usize,
    /// Where the late stage (average reward, variance, late-stage score) starts, as a fraction
    /// of each run's own length.
    pub late_from: f64,
    /// Where it ends (exclusive), as a fraction of each run's length.
    pub late_to: f64,
    /// A run that reached the threshold and whose trailing mean of R_f then falls below this
    /// in the late stage is a late collapse.
    pub collapse_below: f64,
    /// The setting every other is compared with (probability of improvement of the late-stage
    /// score, per algorithm and p): `KEY=VALUE` of a grid axis (`agent.precision=f32`,
    /// `replay.offset_b=1e-6`) or `variant=NAME`; empty: no such comparison.
    pub reference: String,
    /// Also write `distance.{md,csv,tex}`: each cell trained at p = 0 against seven of the
    /// paper's AERDPG numbers (issue 44's distance to the paper).
    pub distance: bool,
    /// Set TD3's cells, not the paper's own learner's, beside the paper's numbers (Tables 2-4
    /// and the claims' directions), each under its sampler's algorithm: for a study where TD3
    /// stands for the paper's configuration (issue 44's stage 2, `results/fidelity/`).
    pub td3_as_paper: bool,
    /// Also write `reproduction.{md,csv,tex}`: each of the paper's numbers of Tables 2-4 that
    /// a cell stands for, beside ours, and whether our interval holds it.
    pub reproduction: bool,
    /// The reward the training returns are read in, for Table 2, the statistics, the claims
    /// and the learning curves: `own` (each run's `env.reward`) or `spec` (SPEC §1's, from the
    /// returns a run of another reading records with `train.spec_return`).
    pub units: Units,
}

impl Default for ReportConfig {
    fn default() -> Self {
        // The per-run metrics' defaults are theirs, defined once.
        let m = MetricSettings::default();
        Self {
            bootstrap_reps: TABLE_RESAMPLES,
            bootstrap_seed: 0,
            confidence: 0.95,
            threshold: m.threshold,
            window: m.window,
            late_from: m.late_from,
            late_to: m.late_to,
            collapse_below: m.collapse_below,
            reference: String::new(),
            distance: false,
            td3_as_paper: false,
            reproduction: false,
            units: Units::Own,
        }
    }
}

impl ReportConfig {
    /// Resamples of an interval of this kind.
    pub fn resamples(&self, what: Resamples) -> usize {
        what.count(self.bootstrap_reps)
    }

    /// The per-run metric settings of this report.
    pub fn metrics(&self) -> MetricSettings {
        MetricSettings {
            threshold: self.threshold,
            window: self.window,
            late_from: self.late_from,
            late_to: self.late_to,
            collapse_below: self.collapse_below,
        }
    }

    /// Checks the ranges, naming the key.
    pub fn validate(&self) -> Result<(), String> {
        let ok = |c: bool, key: &str, allowed: &str| {
            if c {
                Ok(())
            } else {
                Err(format!("report.{key}: allowed: {allowed}"))
            }
        };
        ok(self.window >= 1, "window", "at least 1")?;
        ok(
            (0.0..1.0).contains(&self.confidence) && self.confidence > 0.0,
            "confidence",
            "(0, 1)",
        )?;
        ok(
            0.0 <= self.late_from && self.late_from < self.late_to && self.late_to <= 1.0,
            "late_from",
            "0 <= late_from < late_to <= 1",
        )
    }

    /// "episodes 1000..1999 of 2000" for the run lengths present.
    pub fn late_stage_text(&self, lengths: &[usize]) -> String {
        let mut lengths = lengths.to_vec();
        lengths.sort_unstable();
        lengths.dedup();
        let parts: Vec<String> = lengths
            .iter()
            .map(|&n| {
                let (a, b) = self.metrics().late_window(n);
                format!("episodes {a}..{} of {n}", b.saturating_sub(1))
            })
            .collect();
        if parts.is_empty() {
            "no runs".into()
        } else {
            parts.join(", ")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resample_counts_are_capped_by_what_the_interval_is_of() {
        assert_eq!(Resamples::Table.count(TABLE_RESAMPLES), TABLE_RESAMPLES);
        assert_eq!(
            Resamples::KmMedian.count(TABLE_RESAMPLES),
            KM_MEDIAN_RESAMPLES
        );
        assert_eq!(Resamples::Band.count(TABLE_RESAMPLES), BAND_RESAMPLES);
        // A smaller report.bootstrap_reps lowers every count.
        for r in [Resamples::Table, Resamples::KmMedian, Resamples::Band] {
            assert_eq!(r.count(500), 500);
        }
    }
}
