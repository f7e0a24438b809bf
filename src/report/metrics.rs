//! The per-run Table 2 metrics (SPEC §3), computed with polars over the runs' Parquet files,
//! and a plain Rust reference of the same definitions.

use polars::prelude::*;

/// Table 2 metrics of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunMetrics {
    /// Mean raw return over the late window.
    pub average_reward: f64,
    /// Population variance of the raw return over the late window.
    pub reward_variance: f64,
    /// Median R_f over the late window: the late-stage score.
    pub late_median: f64,
    /// Lowest trailing-window mean of R_f over the late window, from the episode the run first
    /// reached the threshold on (NaN if it never did, or the late window ends before).
    pub late_trailing_min: f64,
    /// First 1-based episode whose trailing mean of R_f reaches the threshold.
    pub episodes_to_threshold: Option<usize>,
    /// Episodes recorded (fewer than configured for a run that diverged).
    pub episodes: usize,
    /// First 1-based episode whose raw return reaches the threshold.
    pub episodes_to_threshold_raw: Option<usize>,
}

/// What the metrics are computed with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricSettings {
    /// The return to reach (-40).
    pub threshold: f64,
    /// Episodes in the trailing mean (10; fewer at the start of a run).
    pub window: usize,
    /// Where the late window starts, as a fraction of the run's length (0.5).
    pub late_from: f64,
    /// Where it ends (exclusive), as a fraction of the run's length (1.0).
    pub late_to: f64,
    /// A run that reached the threshold collapses late if its trailing mean of R_f falls
    /// below this in the late window (-100: worse than any tracker, near the untrained ~-150).
    pub collapse_below: f64,
}

impl Default for MetricSettings {
    fn default() -> Self {
        Self {
            threshold: -40.0,
            window: 10,
            late_from: 0.5,
            late_to: 1.0,
            collapse_below: -100.0,
        }
    }
}

impl RunMetrics {
    /// A late collapse: the run had learned (reached the threshold) and then fell below
    /// `collapse_below` in the late window.
    pub fn collapsed(&self, s: MetricSettings) -> bool {
        self.episodes_to_threshold.is_some() && self.late_trailing_min < s.collapse_below
    }
}

impl MetricSettings {
    /// The late window of a run of `episodes`, 0-based `[start, end)`: episodes 1000..1999
    /// of 2000 at the defaults (the second half), the same fractions of any other length.
    pub fn late_window(&self, episodes: usize) -> (usize, usize) {
        let at = |f: f64| ((f * episodes as f64).round() as usize).min(episodes);
        (at(self.late_from), at(self.late_to).max(at(self.late_from)))
    }
}

/// The definitions in plain Rust, for one run's returns in episode order: the independent
/// check of [`per_run`] in the tests.
pub fn reference(returns: &[f64], returns_final: &[f64], s: MetricSettings) -> RunMetrics {
    let (a, b) = s.late_window(returns.len());
    let late = &returns[a..b];
    let mut late_final = returns_final[a..b].to_vec();
    late_final.sort_by(f64::total_cmp);
    let trailing = |e: usize| {
        let w = &returns_final[(e + 1).saturating_sub(s.window)..=e];
        w.iter().sum::<f64>() / w.len() as f64
    };
    let crossed = (0..returns_final.len())
        .find(|&e| trailing(e) >= s.threshold)
        .map(|e| e + 1);
    RunMetrics {
        average_reward: crate::metrics::mean(late.iter().copied()),
        reward_variance: crate::metrics::population_variance(late),
        late_median: crate::metrics::quantile(&late_final, 0.5),
        late_trailing_min: crossed
            .map(|c| (a.max(c - 1)..b).map(trailing).fold(f64::NAN, f64::min))
            .unwrap_or(f64::NAN),
        episodes_to_threshold: crossed,
        episodes: returns.len(),
        episodes_to_threshold_raw: returns
            .iter()
            .position(|&r| r >= s.threshold)
            .map(|e| e + 1),
    }
}

/// The Table 2 metrics of every run of `episodes` (columns `run`, `episode`, `return`,
/// `return_final`, `late_start` and `late_end` = [`MetricSettings::late_window`] of the run's
/// length): the one place they are defined. Returns one row per run: `run, average_reward,
/// reward_variance, late_median, episodes_to_threshold, episodes_to_threshold_raw`.
pub fn per_run(episodes: LazyFrame, s: MetricSettings) -> PolarsResult<DataFrame> {
    let sorted = episodes.sort(["run", "episode"], SortMultipleOptions::default());
    let in_late = || {
        col("episode")
            .gt_eq(col("late_start"))
            .and(col("episode").lt(col("late_end")))
    };
    let late = sorted
        .clone()
        .filter(in_late())
        .group_by([col("run")])
        .agg([
            col("return").mean().alias("average_reward"),
            col("return").var(0).alias("reward_variance"),
            col("return_final").median().alias("late_median"),
        ]);
    // The trailing mean as an explicit sum, oldest episode first, over the episodes there are:
    // the same additions in the same order on every evaluation (polars' horizontal mean gave
    // last-bit differences between two reports of the same records).
    let shifted: Vec<Expr> = (0..s.window)
        .rev()
        .map(|k| col("return_final").shift(lit(k as i64)).over([col("run")]))
        .collect::<PolarsResult<_>>()?;
    let sum = shifted
        .iter()
        .map(|e| e.clone().fill_null(lit(0.0)))
        .reduce(|a, b| a + b)
        .expect("a window of at least one episode");
    let count = shifted
        .iter()
        .map(|e| e.clone().is_not_null().cast(DataType::Float64))
        .reduce(|a, b| a + b)
        .expect("a window of at least one episode");
    let first = |lf: LazyFrame, pred: Expr, name: &str| {
        lf.filter(pred)
            .group_by([col("run")])
            .agg([(col("episode").min() + lit(1u64)).alias(name)])
    };
    let trailing = sorted.clone().with_column((sum / count).alias("trailing"));
    let crossed = first(
        trailing.clone(),
        col("trailing").gt_eq(lit(s.threshold)),
        "episodes_to_threshold",
    );
    // After the run first reached the threshold (1-based episode c: from index c - 1 on).
    let late_trailing = trailing
        .join(
            crossed.clone(),
            [col("run")],
            [col("run")],
            JoinArgs::new(JoinType::Inner),
        )
        .filter(in_late().and((col("episode") + lit(1u64)).gt_eq(col("episodes_to_threshold"))))
        .group_by([col("run")])
        .agg([col("trailing").min().alias("late_trailing_min")]);
    let lengths = sorted
        .clone()
        .group_by([col("run")])
        .agg([col("episode").count().alias("episodes")]);
    let crossed_raw = first(
        sorted,
        col("return").gt_eq(lit(s.threshold)),
        "episodes_to_threshold_raw",
    );
    let left = || JoinArgs::new(JoinType::Left);
    lengths
        .join(late, [col("run")], [col("run")], left())
        .join(late_trailing, [col("run")], [col("run")], left())
        .join(crossed, [col("run")], [col("run")], left())
        .join(crossed_raw, [col("run")], [col("run")], left())
        .sort(["run"], SortMultipleOptions::default())
        .collect()
}

/// The metrics of one run's curve held in memory (`auvtrack train`'s summary), through
/// [`per_run`].
pub fn of_curve(
    returns: &[f64],
    returns_final: &[f64],
    s: MetricSettings,
) -> PolarsResult<RunMetrics> {
    let n = returns.len();
    let (a, b) = s.late_window(n);
    let lf = df!(
        "run" => vec!["run"; n],
        "episode" => (0..n as u64).collect::<Vec<u64>>(),
        "return" => returns,
        "return_final" => returns_final,
        "late_start" => vec![a as u64; n],
        "late_end" => vec![b as u64; n],
    )?
    .lazy();
    Ok(row(&per_run(lf, s)?, 0)?.1)
}

/// Reads the metrics of `run` out of a [`per_run`] frame.
pub fn row(df: &DataFrame, i: usize) -> PolarsResult<(String, RunMetrics)> {
    let f = |name: &str| -> PolarsResult<Option<f64>> {
        Ok(df.column(name)?.cast(&DataType::Float64)?.f64()?.get(i))
    };
    let run = df
        .column("run")?
        .str()?
        .get(i)
        .unwrap_or_default()
        .to_string();
    Ok((
        run,
        RunMetrics {
            average_reward: f("average_reward")?.unwrap_or(f64::NAN),
            reward_variance: f("reward_variance")?.unwrap_or(f64::NAN),
            late_median: f("late_median")?.unwrap_or(f64::NAN),
            late_trailing_min: f("late_trailing_min")?.unwrap_or(f64::NAN),
            episodes_to_threshold: f("episodes_to_threshold")?.map(|v| v as usize),
            episodes: f("episodes")?.map_or(0, |v| v as usize),
            episodes_to_threshold_raw: f("episodes_to_threshold_raw")?.map(|v| v as usize),
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn frame(runs: &[(&str, Vec<f64>, Vec<f64>)], s: MetricSettings) -> LazyFrame {
        let mut run = vec![];
        let mut episode = vec![];
        let (mut ret, mut retf, mut n, mut m) = (vec![], vec![], vec![], vec![]);
        // Rows out of order: the polars path must sort.
        for (name, r, rf) in runs.iter().rev() {
            for e in (0..r.len()).rev() {
                run.push(name.to_string());
                episode.push(e as u64);
                ret.push(r[e]);
                retf.push(rf[e]);
                let (a, b) = s.late_window(r.len());
                n.push(a as u64);
                m.push(b as u64);
            }
        }
        df!("run" => run, "episode" => episode, "return" => ret, "return_final" => retf, "late_start" => n, "late_end" => m).unwrap().lazy()
    }

    fn check(runs: &[(&str, Vec<f64>, Vec<f64>)], s: MetricSettings) {
        let df = per_run(frame(runs, s), s).unwrap();
        assert_eq!(df.height(), runs.len());
        for i in 0..df.height() {
            let (name, got) = row(&df, i).unwrap();
            let (_, r, rf) = runs.iter().find(|x| x.0 == name).unwrap();
            let want = reference(r, rf, s);
            assert!((got.late_median - want.late_median).abs() < 1e-9, "{name}");
            assert!(
                (got.late_trailing_min - want.late_trailing_min).abs() < 1e-9
                    || (got.late_trailing_min.is_nan() && want.late_trailing_min.is_nan()),
                "{name}: {} vs {}",
                got.late_trailing_min,
                want.late_trailing_min
            );
            assert!(
                (got.average_reward - want.average_reward).abs() < 1e-9,
                "{name}"
            );
            assert!(
                (got.reward_variance - want.reward_variance).abs() < 1e-6,
                "{name}"
            );
            assert_eq!(
                got.episodes_to_threshold, want.episodes_to_threshold,
                "{name}"
            );
            assert_eq!(got.episodes, want.episodes, "{name}");
            assert_eq!(
                got.episodes_to_threshold_raw, want.episodes_to_threshold_raw,
                "{name}"
            );
        }
    }

    #[test]
    fn polars_path_equals_the_reference_on_synthetic_runs() {
        let mut rng = crate::rng::RunRng::seed_from_u64(5);
        let mut runs = vec![];
        for (k, len) in [40usize, 41, 100, 7].into_iter().enumerate() {
            let r: Vec<f64> = (0..len)
                .map(|e| -200.0 + 4.0 * e as f64 + rng.random_range(-30.0..30.0))
                .collect();
            let rf: Vec<f64> = r.iter().map(|v| v - rng.random_range(0.0..20.0)).collect();
            runs.push((["a", "b", "c", "d"][k], r, rf));
        }
        // A run that reaches -40 at its first episode, and one that never does.
        runs.push(("first", vec![-10.0; 12], vec![-20.0; 12]));
        runs.push(("never", vec![-90.0; 12], vec![-95.0; 12]));
        // The defaults, and a late window that is not the second half.
        for s in [
            MetricSettings::default(),
            MetricSettings {
                late_from: 0.25,
                late_to: 0.8,
                ..Default::default()
            },
        ] {
            check(&runs, s);
        }
        let s = MetricSettings::default();
        let first = reference(&runs[4].1, &runs[4].2, s);
        assert_eq!(
            (first.episodes_to_threshold, first.episodes_to_threshold_raw),
            (Some(1), Some(1))
        );
        let never = reference(&runs[5].1, &runs[5].2, s);
        assert_eq!(
            (never.episodes_to_threshold, never.episodes_to_threshold_raw),
            (None, None)
        );
    }

    #[test]
    fn a_late_collapse_comes_after_the_run_reached_the_threshold() {
        let s = MetricSettings {
            window: 1,
            ..Default::default()
        };
        // Slow at the start of the late window (-130), reaches -40 later: no collapse.
        let mut slow = vec![-200.0; 10];
        slow.extend([
            -130.0, -90.0, -35.0, -30.0, -30.0, -30.0, -30.0, -30.0, -30.0, -30.0,
        ]);
        let m = reference(&slow, &slow, s);
        assert_eq!(m.episodes_to_threshold, Some(13));
        assert!(!m.collapsed(s), "{m:?}");
        // Learned early, then fell to -150 in the late window: a collapse.
        let mut fell = vec![-30.0; 15];
        fell.extend([-150.0, -30.0, -30.0, -30.0, -30.0]);
        let m = reference(&fell, &fell, s);
        assert!(m.collapsed(s), "{m:?}");
        // Never learned: no collapse either.
        let never = vec![-300.0; 20];
        assert!(!reference(&never, &never, s).collapsed(s));
    }

    #[test]
    fn trailing_mean_uses_the_last_ten_episodes() {
        // R_f: 9 episodes at -100 then -30: the trailing mean reaches -40 only once 9 of the
        // last 10 are -30: episode 9 + 9 = 18 (1-based).
        let mut rf = vec![-100.0; 9];
        rf.extend(vec![-30.0; 20]);
        let m = reference(&rf, &rf, MetricSettings::default());
        // Trailing mean at e: (k * -30 + (10 - k) * -100) / 10 >= -40 needs k >= 9 (k = e - 8).
        assert_eq!(m.episodes_to_threshold, Some(18));
        assert_eq!(m.episodes_to_threshold_raw, Some(10));
    }
}
