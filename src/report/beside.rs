//! `verdicts_beside`: a report's verdicts on the paper's Table 2 claims set beside another
//! report's (`auvtrack report DIR --beside OTHER`), claim by claim: the paper's learner's
//! verdicts beside those of a learner that reproduces the paper's numbers (issue 44).

use std::path::Path;

use polars::prelude::*;

use super::table::Table;

/// The claim's columns of `verdicts.csv` that name it.
const KEY: [&str; 3] = ["p", "claim", "other"];

/// One side's reading of a claim.
const READING: [&str; 8] = [
    "p_better",
    "p_better_ci_low",
    "p_better_ci_high",
    "runs_aerdpg",
    "runs_other",
    "verdict",
    "family_verdict",
    "large_effect",
];

/// A report's `verdicts.csv`, every column as its text.
fn read(path: &Path) -> anyhow::Result<DataFrame> {
    CsvReadOptions::default()
        .with_has_header(true)
        .with_infer_schema_length(Some(0))
        .try_into_reader_with_file_path(Some(path.to_path_buf()))
        .and_then(|r| r.finish())
        .map_err(|e| {
            anyhow::anyhow!(
                "cannot read {}: {e} (report that directory first: `auvtrack report DIR`)",
                path.display()
            )
        })
}

/// Column `name` of `df` as text ("" for a missing value).
fn text(df: &DataFrame, name: &str) -> anyhow::Result<Vec<String>> {
    let c = df
        .column(name)
        .map_err(|_| anyhow::anyhow!("verdicts.csv has no column {name}"))?
        .str()?
        .clone();
    Ok((0..c.len())
        .map(|i| c.get(i).unwrap_or_default().to_string())
        .collect())
}

/// A side's P cell: "P [lo, hi] (n vs m runs)".
fn p_cell(r: &[String]) -> String {
    let num = |s: &String| s.parse::<f64>().map_or(s.clone(), |v| format!("{v:.2}"));
    format!(
        "{} [{}, {}] ({} vs {} runs)",
        num(&r[0]),
        num(&r[1]),
        num(&r[2]),
        r[3],
        r[4]
    )
}

/// Writes `verdicts_beside.{md,csv,tex}` into `out`: each claim of `out/verdicts.csv` (this
/// report's) with the same claim (p, claim, other algorithm) of `other/verdicts.csv`, the
/// first of its rows with the same variant, else any; returns the Markdown.
pub fn write(out: &Path, other: &Path) -> anyhow::Result<String> {
    anyhow::ensure!(
        out.join("verdicts.csv").is_file(),
        "{}: this report has no verdicts on the paper's Table 2 claims to set beside {} (they need AERDPG cells beside DDPG's or PER-DDPG's)",
        out.display(),
        other.display()
    );
    let ours = read(&out.join("verdicts.csv"))?;
    let theirs = read(&other.join("verdicts.csv"))?;
    let columns = |df: &DataFrame, names: &[&str]| -> anyhow::Result<Vec<Vec<String>>> {
        names.iter().map(|n| text(df, n)).collect()
    };
    let (our_key, their_key) = (columns(&ours, &KEY)?, columns(&theirs, &KEY)?);
    let (our_variant, their_variant) = (text(&ours, "variant")?, text(&theirs, "variant")?);
    let (our_reading, their_reading) = (columns(&ours, &READING)?, columns(&theirs, &READING)?);
    let (our_ahead, their_ahead) = (
        text(&ours, "paper_aerdpg_ahead")?,
        text(&theirs, "paper_aerdpg_ahead")?,
    );
    // A report pooling both learners names each row's.
    let learner = text(&ours, "learner").ok();
    let row =
        |cols: &[Vec<String>], i: usize| cols.iter().map(|c| c[i].clone()).collect::<Vec<_>>();
    let name = other.display().to_string();
    let lead = || learner.iter().map(|_| "learner".to_string());
    let mut t = Table {
        headers: lead()
            .chain(
                [
                    "p",
                    "claim",
                    "other",
                    "paper: AERDPG ahead",
                    "P (this report)",
                    "family-wise (this report)",
                    "large effect (this report)",
                ]
                .map(String::from),
            )
            .chain([
                format!("P ({name})"),
                format!("family-wise ({name})"),
                format!("large effect ({name})"),
            ])
            .collect(),
        csv_headers: lead()
            .chain(["p", "variant", "claim", "other", "paper_aerdpg_ahead"].map(String::from))
            .chain(READING.iter().map(|c| c.to_string()))
            .chain(READING.iter().map(|c| format!("beside_{c}")))
            .collect(),
        ..Table::default()
    };
    for i in 0..ours.height() {
        let key = row(&our_key, i);
        let matching: Vec<usize> = (0..theirs.height())
            .filter(|&j| row(&their_key, j) == key)
            .collect();
        let j = (matching.iter().copied())
            .find(|&j| their_variant[j] == our_variant[i])
            .or(matching.first().copied());
        let mine = row(&our_reading, i);
        let beside = j.map_or(vec![String::new(); READING.len()], |j| {
            row(&their_reading, j)
        });
        // The paper's reading of the claim, from the other report where this one has no paper
        // numbers (a learner of its own).
        let ahead = match (&our_ahead[i][..], j) {
            ("", Some(j)) => their_ahead[j].clone(),
            _ => our_ahead[i].clone(),
        };
        let lead: Vec<String> = learner.iter().map(|l| l[i].clone()).collect();
        let shown = |r: &[String]| -> [String; 3] {
            if r[0].is_empty() {
                ["-".into(), "-".into(), "-".into()]
            } else {
                [p_cell(r), r[6].clone(), r[7].clone()]
            }
        };
        let claim = [
            key[0].clone(),
            key[1].clone(),
            key[2].clone(),
            ahead.clone(),
        ];
        t.pretty.push(
            (lead.iter().cloned())
                .chain(claim)
                .chain(shown(&mine))
                .chain(shown(&beside))
                .collect(),
        );
        let claim = [
            key[0].clone(),
            our_variant[i].clone(),
            key[1].clone(),
            key[2].clone(),
            ahead,
        ];
        t.raw.push(
            lead.into_iter()
                .chain(claim)
                .chain(mine)
                .chain(beside)
                .collect(),
        );
    }
    let intro = format!(
        "# The paper's Table 2 claims, beside {name}\n\nEach claim of the paper's Table 2 for AERDPG (`verdicts.md`: P that an \
         AERDPG run is better by the claim's measure, with its interval, runs and readings) as this report reads it and as \
         {name}'s report does (`{name}/verdicts.csv`), matched by p, claim and the other algorithm. Family-wise: kept by \
         Holm's step-down over each report's own table of claims.\n\n"
    );
    Ok(t.write_all(
        out,
        "verdicts_beside",
        &intro,
        "Table 2 claims beside another report",
    )?)
}
