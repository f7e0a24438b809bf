//! Which of the paper's numbers a report reproduces (`reproduction.{md,csv,tex}`, with
//! `report.reproduction`): every number of its Tables 2-4 that a cell of the report stands for
//! (the paper's learner's cells, or TD3's with `report.td3_as_paper`), beside our mean over the
//! cell's seeds, its interval, the ratio ours / paper and whether the interval holds the
//! paper's number; Table 2's also under the SPEC reward where the runs read the reward
//! otherwise.

use std::path::Path;

use super::paper::{Beside, Interval, Measured};
use super::robustness_cells::median;
use super::runs::{has_spec_returns, run_metrics, RunInfo, Units};
use super::settings::ReportConfig;
use super::table::{interval, pretty, raw, Columns, Table};
use super::table2::{self, table2_cells, Cell};
use super::tables34;

/// Ours / the paper's (None without ours).
fn ratio(ours: &Measured, paper: f64) -> Option<f64> {
    ours.interval.map(|i| i.mean / paper)
}

/// The factor between ours and the paper's, the larger of ours / paper and its inverse (1: the
/// paper's number; 2: off by a factor of two either way), or None where the signs differ.
pub fn factor(ours: &Measured, paper: f64) -> Option<f64> {
    ratio(ours, paper)
        .filter(|r| *r > 0.0 && r.is_finite())
        .map(|r| r.max(1.0 / r))
}

/// One table's summary: how many of its numbers our intervals hold, of how many have an
/// interval over 2 seeds or more ([`Measured::holds`]), and the median factor over every
/// number we have ([`factor`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The paper's table.
    pub table: u8,
    /// Numbers whose interval holds the paper's.
    pub held: usize,
    /// Numbers with an interval to hold it.
    pub compared: usize,
    /// The median factor (None: no number has one).
    pub median_factor: Option<f64>,
}

/// The summary of each table among `rows` that has numbers in the units `units` picks (own
/// or SPEC).
pub fn summaries(rows: &[Beside], units: fn(&Beside) -> Option<&Measured>) -> Vec<Summary> {
    let mut tables: Vec<u8> = rows
        .iter()
        .filter(|r| units(r).is_some_and(|m| m.interval.is_some()))
        .map(|r| r.table)
        .collect();
    tables.sort_unstable();
    tables.dedup();
    tables
        .into_iter()
        .map(|table| {
            let of: Vec<(&Measured, f64)> = rows
                .iter()
                .filter(|r| r.table == table)
                .filter_map(|r| units(r).map(|m| (m, r.paper)))
                .collect();
            let verdicts: Vec<bool> = of.iter().filter_map(|(m, p)| m.holds(*p)).collect();
            let factors: Vec<f64> = of.iter().filter_map(|(m, p)| factor(m, *p)).collect();
            Summary {
                table,
                held: verdicts.iter().filter(|h| **h).count(),
                compared: verdicts.len(),
                median_factor: (!factors.is_empty()).then(|| median(&factors)),
            }
        })
        .collect()
}

/// "mean [lo, hi]" rounded to `digits`, or "n/a".
fn interval_text(i: Option<Interval>, digits: usize) -> String {
    i.map_or("n/a".into(), |i| interval(Some(i.mean), i.lo, i.hi, digits))
}

/// The interval's three CSV cells.
fn interval_raw(i: Option<Interval>) -> Vec<String> {
    [i.map(|i| i.mean), i.map(|i| i.lo), i.map(|i| i.hi)]
        .map(raw)
        .to_vec()
}

/// Ours under the SPEC reward: Table 2's alone (Tables 3 and 4 measure no reward).
fn under_spec(r: &Beside) -> Option<&Measured> {
    r.spec.as_ref().filter(|_| r.table == 2)
}

/// The columns of ours in one unit (own or SPEC, `units`; None: blank): the mean with its
/// interval, the seeds it is over, the ratio, whether the interval holds the paper's number.
fn unit_columns<'a>(
    columns: Columns<'a, Beside>,
    header: &str,
    prefix: &str,
    units: fn(&Beside) -> Option<&Measured>,
) -> Columns<'a, Beside> {
    let csv = ["mean", "ci_low", "ci_high"].map(|s| format!("{prefix}_{s}"));
    columns
        .column(header, &csv.each_ref().map(String::as_str), move |r| {
            let i = units(r).and_then(|m| m.interval);
            let text = units(r).map_or(String::new(), |_| interval_text(i, r.digits));
            (text, interval_raw(i))
        })
        .column(
            "seeds",
            &[&format!("{prefix}_seeds"), &format!("{prefix}_seeds_of")],
            move |r| {
                let Some(Measured { seeds: (n, of), .. }) = units(r) else {
                    return (String::new(), vec![String::new(), String::new()]);
                };
                let text = if n < of {
                    format!("{n} of {of}")
                } else {
                    n.to_string()
                };
                (text, vec![n.to_string(), of.to_string()])
            },
        )
        .column("ours / paper", &[&format!("{prefix}_ratio")], move |r| {
            let v = units(r).and_then(|m| ratio(m, r.paper));
            (
                units(r).map_or(String::new(), |_| pretty(v, 2)),
                vec![raw(v)],
            )
        })
        .column("in the interval", &[&format!("{prefix}_holds")], move |r| {
            let held = units(r).and_then(|m| m.holds(r.paper));
            let t = held
                .map_or("", |h| if h { "yes" } else { "no" })
                .to_string();
            (t.clone(), vec![t])
        })
}

/// The table of `rows` (with the SPEC columns where `spec`).
fn table(rows: &[Beside], spec: bool, cfg: &ReportConfig) -> Table {
    let pct = format!("{:.0} %", cfg.confidence * 100.0);
    let mut columns = Columns::new()
        .column("table", &["table"], |r: &Beside| {
            (r.table.to_string(), vec![r.table.to_string()])
        })
        .column("paper's cell", &["algorithm", "p"], |r: &Beside| {
            (
                format!("{} p = {}", r.algorithm.label(), r.p),
                vec![r.algorithm.name().to_string(), r.p.to_string()],
            )
        })
        .column("our cell", &["cell"], |r: &Beside| {
            (r.cell.clone(), vec![r.cell.clone()])
        })
        .column("quantity", &["quantity"], |r: &Beside| {
            (r.quantity.clone(), vec![r.quantity.clone()])
        })
        .column("paper", &["paper"], |r: &Beside| {
            (pretty(Some(r.paper), r.digits), vec![raw(Some(r.paper))])
        });
    columns = unit_columns(columns, &format!("ours: mean [{pct} CI]"), "ours", |r| {
        Some(&r.ours)
    });
    if spec {
        let header = format!("Table 2 under the SPEC reward: mean [{pct} CI]");
        columns = unit_columns(columns, &header, "spec", under_spec);
    }
    columns.table(rows)
}

/// The notes below the table: per table, how many numbers our intervals hold and the median
/// factor, Table 2's in the report's units and, where `spec`, under the SPEC reward.
fn notes(rows: &[Beside], spec: bool, cfg: &ReportConfig) -> String {
    let line = |s: &Summary, units: &str| {
        let factor = s
            .median_factor
            .map_or(String::new(), |f| format!(", median factor {f:.2}"));
        let table = if s.table == 2 {
            format!("Table 2 ({units})")
        } else {
            format!("Table {}", s.table)
        };
        format!(
            "{table}: {} of {} in the interval{factor}",
            s.held, s.compared
        )
    };
    let mut lines: Vec<String> = summaries(rows, |r| Some(&r.ours))
        .iter()
        .map(|s| line(s, cfg.units.reward()))
        .collect();
    if spec {
        lines.extend(
            summaries(rows, under_spec)
                .iter()
                .map(|s| line(s, Units::Spec.reward())),
        );
    }
    format!(
        "\n{}.\n\nA number counts as in the interval or not only where its interval is over 2 seeds or more; the median \
         factor is over every number we have.\n",
        lines.join("; ")
    )
}

/// The cells of `runs` under the SPEC reward, where some run reads the reward otherwise (its
/// Table 2 in the paper's units if the paper's reward is SPEC's); none where every run is of
/// the SPEC reading, or where the report reads every return under it already.
fn spec_cells(runs: &[RunInfo], cfg: &ReportConfig) -> anyhow::Result<Vec<Cell>> {
    let other_reading = |r: &RunInfo| r.config.as_ref().is_some_and(|c| !c.env.reward.is_spec());
    if cfg.units == Units::Spec || !runs.iter().any(other_reading) {
        return Ok(Vec::new());
    }
    let with_spec: Vec<RunInfo> = runs
        .iter()
        .filter(|r| has_spec_returns(r))
        .cloned()
        .collect();
    let metrics = run_metrics(&with_spec, cfg.metrics(), Units::Spec)?;
    Ok(table2_cells(&with_spec, &metrics, cfg))
}

/// Writes `reproduction.{md,csv,tex}` from Table 2's `cells` and the controller tests of
/// `runs`; returns the Markdown (empty where no cell stands for one of the paper's).
pub fn write(
    out: &Path,
    runs: &[RunInfo],
    cells: &[Cell],
    cfg: &ReportConfig,
) -> anyhow::Result<String> {
    let spec = spec_cells(runs, cfg)?;
    let mut rows = table2::paper_beside(cells, &spec, cfg);
    rows.extend(tables34::paper_beside(runs, cfg)?);
    if rows.is_empty() {
        return Ok(String::new());
    }
    let with_spec = !spec.is_empty();
    let learner = if cfg.td3_as_paper {
        "TD3's cells, each under its sampler's algorithm (`report.td3_as_paper`)"
    } else {
        "the paper's learner's cells"
    };
    let intro = format!(
        "# The paper's numbers, reproduced or not\n\n\
         Each number of the paper's Tables 2-4 that a cell of this report stands for ({learner}): our mean over the cell's seeds \
         with its {:.0} % interval over seeds (Table 2 as in `table2.md`, in {}: episodes over the runs that reach the threshold; \
         Tables 3 and 4 as in `table3.md` and `table4.md`: over the seeds that have a value), the ratio ours / paper, and \
         whether the interval holds the paper's number.{}\n\n",
        cfg.confidence * 100.0,
        cfg.units.reward(),
        if with_spec {
            " Table 2 also under the SPEC reward, from the SPEC-reward returns the runs of another reading record."
        } else {
            ""
        }
    );
    let mut t = table(&rows, with_spec, cfg);
    t.notes = notes(&rows, with_spec, cfg);
    Ok(t.write_all(
        out,
        "reproduction",
        &intro,
        "The paper's numbers, reproduced or not",
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::Algorithm;

    fn beside(table: u8, paper: f64, ours: Option<(f64, f64, f64)>, seeds: usize) -> Beside {
        Beside {
            table,
            algorithm: Algorithm::Aerdpg,
            p: 0.0,
            cell: "TD3 + AER".into(),
            quantity: "q".into(),
            digits: 2,
            paper,
            ours: Measured {
                interval: ours.map(|(mean, lo, hi)| Interval { mean, lo, hi }),
                seeds: (seeds, 10),
            },
            spec: None,
        }
    }

    /// A worked example: Table 2's -20 against the paper's -16 is a factor 1.25 and its
    /// interval [-22, -18] misses -16; 800 against 400 is a factor 2 and [300, 900] holds it;
    /// one seed's -16 is the paper's number but no interval to hold it; Table 3's 0.5 against 1
    /// is a factor 2 (either way) and holds nothing; a number we do not have counts in neither.
    #[test]
    fn each_table_counts_what_its_intervals_hold_and_the_median_factor() {
        let rows = [
            beside(2, -16.0, Some((-20.0, -22.0, -18.0)), 10),
            beside(2, 400.0, Some((800.0, 300.0, 900.0)), 10),
            beside(2, -16.0, Some((-16.0, -16.0, -16.0)), 1),
            beside(2, 647.0, None, 0),
            beside(3, 1.0, Some((0.5, 0.4, 0.6)), 10),
        ];
        assert_eq!(factor(&rows[0].ours, -16.0), Some(1.25));
        assert_eq!(factor(&rows[4].ours, 1.0), Some(2.0));
        assert_eq!(factor(&rows[0].ours, 16.0), None);
        assert_eq!(rows[2].ours.holds(-16.0), None);
        let s = summaries(&rows, |r| Some(&r.ours));
        let summary = |table, held, compared, f| Summary {
            table,
            held,
            compared,
            median_factor: Some(f),
        };
        assert_eq!(s, [summary(2, 1, 2, 1.25), summary(3, 0, 1, 2.0)]);
        let t = table(&rows, false, &ReportConfig::default());
        let cell = |row: usize, name: &str| {
            let i = t.csv_headers.iter().position(|h| h == name).unwrap();
            t.raw[row][i].clone()
        };
        assert_eq!(cell(0, "ours_holds"), "no");
        assert_eq!(cell(1, "ours_holds"), "yes");
        assert_eq!(cell(1, "ours_ratio"), "2");
        assert_eq!(cell(2, "ours_holds"), "");
        assert_eq!(cell(2, "ours_seeds"), "1");
        assert_eq!(cell(3, "ours_holds"), "");
        assert_eq!(cell(3, "ours_mean"), "");
    }
}
