//! Which of the paper's numbers a report reproduces (`reproduction.{md,csv,tex}`, with
//! `report.reproduction`): every number of its Tables 2-4 that a cell of the report stands for
//! (the paper's learner's cells, or TD3's with `report.td3_as_paper`), beside our mean over the
//! cell's seeds, its interval, the ratio ours / paper and whether the interval holds the
//! paper's number; Table 2's also under the SPEC reward where the runs read the reward
//! otherwise.

use std::path::Path;

use super::paper::{Beside, Interval};
use super::robustness_cells::median;
use super::runs::{run_metrics, RunInfo, Units};
use super::settings::ReportConfig;
use super::table::{pretty, raw, Columns, Table};
use super::table2::{self, table2_cells, Cell};
use super::tables34;

/// Ours / the paper's (None without ours).
fn ratio(ours: Option<Interval>, paper: f64) -> Option<f64> {
    ours.map(|o| o.mean / paper)
}

/// The factor between ours and the paper's, the larger of ours / paper and its inverse (1: the
/// paper's number; 2: off by a factor of two either way), or None where the signs differ.
pub fn factor(ours: Option<Interval>, paper: f64) -> Option<f64> {
    ratio(ours, paper)
        .filter(|r| *r > 0.0 && r.is_finite())
        .map(|r| r.max(1.0 / r))
}

/// One table's summary: how many of its numbers our intervals hold, of how many we have, and
/// the median factor between ours and the paper's ([`factor`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The paper's table.
    pub table: u8,
    /// Numbers whose interval holds the paper's.
    pub held: usize,
    /// Numbers we have.
    pub compared: usize,
    /// The median factor over them (None: none has one).
    pub median_factor: Option<f64>,
}

/// The summary of each table among `rows` that has numbers in the units `units` picks (own
/// or SPEC).
pub fn summaries(rows: &[Beside], units: fn(&Beside) -> Option<Interval>) -> Vec<Summary> {
    let mut tables: Vec<u8> = rows
        .iter()
        .filter(|r| units(r).is_some())
        .map(|r| r.table)
        .collect();
    tables.dedup();
    tables
        .into_iter()
        .map(|table| {
            let of: Vec<(Interval, f64)> = rows
                .iter()
                .filter(|r| r.table == table)
                .filter_map(|r| units(r).map(|i| (i, r.paper)))
                .collect();
            let factors: Vec<f64> = of
                .iter()
                .filter_map(|(i, p)| factor(Some(*i), *p))
                .collect();
            Summary {
                table,
                held: of.iter().filter(|(i, p)| i.holds(*p)).count(),
                compared: of.len(),
                median_factor: (!factors.is_empty()).then(|| median(&factors)),
            }
        })
        .collect()
}

/// "mean [lo, hi]" rounded to `digits`, or "n/a".
fn interval_text(i: Option<Interval>, digits: usize) -> String {
    i.map_or("n/a".into(), |i| {
        format!(
            "{} [{}, {}]",
            pretty(Some(i.mean), digits),
            pretty(Some(i.lo), digits),
            pretty(Some(i.hi), digits)
        )
    })
}

/// The interval's three CSV cells.
fn interval_raw(i: Option<Interval>) -> Vec<String> {
    [i.map(|i| i.mean), i.map(|i| i.lo), i.map(|i| i.hi)]
        .map(raw)
        .to_vec()
}

/// "yes", "no" or "" (nothing to compare).
fn held_text(i: Option<Interval>, paper: f64) -> String {
    i.map_or(String::new(), |i| {
        if i.holds(paper) { "yes" } else { "no" }.into()
    })
}

/// Our interval under the SPEC reward: Table 2's alone (Tables 3 and 4 measure no reward).
fn under_spec(r: &Beside) -> Option<Interval> {
    r.spec.filter(|_| r.table == 2)
}

/// The columns of an interval in one unit (own or SPEC): ours, the ratio, whether it holds the
/// paper's number; blank where `units` measures nothing of the row's table.
fn unit_columns<'a>(
    columns: Columns<'a, Beside>,
    name: &str,
    prefix: &str,
    pct: &str,
    units: fn(&Beside) -> Option<Interval>,
    measured: fn(&Beside) -> bool,
) -> Columns<'a, Beside> {
    let csv = ["mean", "ci_low", "ci_high"].map(|s| format!("{prefix}_{s}"));
    let blank = move |r: &Beside, text: String| if measured(r) { text } else { String::new() };
    columns
        .column(
            format!("ours, {name}: mean [{pct} CI]"),
            &csv.each_ref().map(String::as_str),
            move |r| {
                let text = interval_text(units(r), r.digits);
                (blank(r, text), interval_raw(units(r)))
            },
        )
        .column("ours / paper", &[&format!("{prefix}_ratio")], move |r| {
            let v = ratio(units(r), r.paper);
            (blank(r, pretty(v, 2)), vec![raw(v)])
        })
        .column("in the interval", &[&format!("{prefix}_holds")], move |r| {
            let t = held_text(units(r), r.paper);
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
        })
        .column("seeds", &["seeds", "seeds_of"], |r: &Beside| {
            let (n, of) = r.seeds;
            let text = if n < of {
                format!("{n} of {of}")
            } else {
                n.to_string()
            };
            (text, vec![n.to_string(), of.to_string()])
        });
    let units = match cfg.units {
        Units::Own => "own reward",
        Units::Spec => "SPEC reward",
    };
    columns = unit_columns(columns, units, "ours", &pct, |r| r.ours, |_| true);
    if spec {
        columns = unit_columns(columns, "SPEC reward", "spec", &pct, under_spec, |r| {
            r.table == 2
        });
    }
    columns.table(rows)
}

/// The notes below the table: per table, how many numbers our intervals hold and the median
/// factor, in each unit.
fn notes(rows: &[Beside], spec: bool, cfg: &ReportConfig) -> String {
    let line = |units: fn(&Beside) -> Option<Interval>| {
        summaries(rows, units)
            .iter()
            .map(|s| {
                let factor = s
                    .median_factor
                    .map_or(String::new(), |f| format!(", median factor {f:.2}"));
                format!(
                    "Table {}: {} of {} in the interval{factor}",
                    s.table, s.held, s.compared
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    let units = match cfg.units {
        Units::Own => "In the runs' own reward",
        Units::Spec => "Under the SPEC reward",
    };
    let mut s = format!("\n{units}: {}.\n", line(|r| r.ours));
    if spec {
        s += &format!(
            "Under the SPEC reward (Tables 3 and 4 measure no reward): {}.\n",
            line(under_spec)
        );
    }
    s
}

/// The cells of `runs` under the SPEC reward, where some run reads the reward otherwise (its
/// Table 2 in the paper's units if the paper's reward is SPEC's); none where every run is of
/// the SPEC reading, or where the report reads every return under it already.
fn spec_cells(runs: &[RunInfo], cfg: &ReportConfig) -> anyhow::Result<Vec<Cell>> {
    if cfg.units == Units::Spec {
        return Ok(Vec::new());
    }
    let reading = |r: &RunInfo| {
        r.config
            .as_ref()
            .map(|c| (c.env.reward.is_spec(), c.train.spec_return))
    };
    if runs.iter().all(|r| reading(r).is_none_or(|(spec, _)| spec)) {
        return Ok(Vec::new());
    }
    let with_spec: Vec<RunInfo> = runs
        .iter()
        .filter(|r| reading(r).is_some_and(|(spec, recorded)| spec || recorded))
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
         with its {:.0} % interval over seeds (Table 2 as in `table2.md`: episodes over the runs that reach the threshold; \
         Tables 3 and 4 as in `table3.md` and `table4.md`: over the seeds that have a value), the ratio ours / paper, and \
         whether the interval holds the paper's number.{}\n\n",
        cfg.confidence * 100.0,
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

    fn beside(table: u8, paper: f64, ours: Option<(f64, f64, f64)>) -> Beside {
        Beside {
            table,
            algorithm: Algorithm::Aerdpg,
            p: 0.0,
            cell: "TD3 + AER".into(),
            quantity: "q".into(),
            digits: 2,
            paper,
            ours: ours.map(|(mean, lo, hi)| Interval { mean, lo, hi }),
            seeds: (10, 10),
            spec: None,
        }
    }

    /// A worked example: Table 2's -20 against the paper's -16 is a factor 1.25 and its
    /// interval [-22, -18] misses -16; 800 against 400 is a factor 2 and [300, 900] holds it;
    /// Table 3's 0.5 against 1 is a factor 2 (either way) and holds nothing; a number we do not
    /// have counts in neither.
    #[test]
    fn each_table_counts_what_its_intervals_hold_and_the_median_factor() {
        let rows = [
            beside(2, -16.0, Some((-20.0, -22.0, -18.0))),
            beside(2, 400.0, Some((800.0, 300.0, 900.0))),
            beside(2, 647.0, None),
            beside(3, 1.0, Some((0.5, 0.4, 0.6))),
        ];
        assert_eq!(factor(rows[0].ours, -16.0), Some(1.25));
        assert!((factor(rows[3].ours, 1.0).unwrap() - 2.0).abs() < 1e-12);
        assert_eq!(
            factor(
                Some(Interval {
                    mean: 5.0,
                    lo: 4.0,
                    hi: 6.0
                }),
                -5.0
            ),
            None
        );
        let s = summaries(&rows, |r| r.ours);
        assert_eq!(
            s,
            [
                Summary {
                    table: 2,
                    held: 1,
                    compared: 2,
                    median_factor: Some(1.625),
                },
                Summary {
                    table: 3,
                    held: 0,
                    compared: 1,
                    median_factor: Some(2.0),
                },
            ]
        );
        let t = table(&rows, false, &ReportConfig::default());
        assert_eq!(
            t.raw[0][t
                .csv_headers
                .iter()
                .position(|h| h == "ours_holds")
                .unwrap()],
            "no"
        );
        assert_eq!(
            t.raw[1][t
                .csv_headers
                .iter()
                .position(|h| h == "ours_ratio")
                .unwrap()],
            "2"
        );
        assert_eq!(
            t.raw[2][t
                .csv_headers
                .iter()
                .position(|h| h == "ours_holds")
                .unwrap()],
            ""
        );
    }
}
