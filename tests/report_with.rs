//! A study reported beside another directory's runs (`auvtrack report DIR --with OTHER`): the
//! cells of both in every table, written to DIR/subsets/with=OTHER/, and each TD3 cell compared
//! with the paper's learner's cell of the same sampler, with P equal to the Mann-Whitney
//! statistic computed here from the late-stage scores in `runs.csv`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::tiny::Tiny;
use common::{numbers, read_csv, strings};
use polars::prelude::*;

/// Uniform and PER replay at p = 0, `seeds` seeds, with the paper's learner or TD3's.
fn spec(name: &'static str, agent: &'static str, seeds: usize) -> String {
    Tiny {
        name,
        seeds,
        algorithms: &["ddpg", "per-ddpg"],
        p: &[0.0],
        agent,
        ..Tiny::report_sized()
    }
    .toml()
}

/// Both sweeps, 3 seeds each, into one results directory: (paper, td3).
fn sweeps(dir: &Path) -> (PathBuf, PathBuf) {
    sweeps_of(dir, 3)
}

/// Both sweeps with `seeds` seeds each.
fn sweeps_of(dir: &Path, seeds: usize) -> (PathBuf, PathBuf) {
    let results = dir.join("results");
    for (name, agent) in [("paper", ""), ("td3", "learner = \"td3\"\n")] {
        let spec_path = dir.join(format!("{name}.toml"));
        std::fs::write(&spec_path, spec(name, agent, seeds)).unwrap();
        common::run_ok(&spec_path, &results, "2");
    }
    (results.join("paper"), results.join("td3"))
}

fn report(args: &[&Path]) -> Output {
    Command::new(common::bin())
        .arg("report")
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_td3_study_reported_with_the_paper_learner_compares_the_learners_per_sampler() {
    let dir = tempfile::tempdir().unwrap();
    let (paper, td3) = sweeps(dir.path());

    // Alone, a study of one learner has no learners table, no learner column, and no paper
    // figures: those are the paper's learner's.
    let out = report(&[&td3]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    assert!(!td3.join("learners.csv").exists());
    assert!(read_csv(&td3.join("runs.csv")).column("learner").is_err());
    let table3 = std::fs::read_to_string(td3.join("table3.md")).unwrap();
    assert!(!table3.contains("(paper)"), "{table3}");

    let out = report(&[&td3, Path::new("--with"), &paper]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let pooled = td3.join("subsets").join("with=paper");
    let table = std::fs::read_to_string(pooled.join("table2.md")).unwrap();
    assert!(table.starts_with("# Table 2: td3 with paper"), "{table}");
    for cell in [
        "| DDPG |",
        "| PER DDPG |",
        "| TD3 + uniform |",
        "| TD3 + PER |",
    ] {
        assert!(table.contains(cell), "{cell} missing: {table}");
    }
    // The paper's figures stand beside its own learner's cells only.
    let row = |cell: &str| {
        table
            .lines()
            .find(|l| l.starts_with(cell))
            .unwrap()
            .to_string()
    };
    assert!(row("| DDPG | 0 |").contains("| -18.44 |"), "{table}");
    assert!(!row("| TD3 + uniform | 0 |").contains("-18.44"), "{table}");
    let table3 = std::fs::read_to_string(pooled.join("table3.md")).unwrap();
    assert!(table3.contains("| DDPG (paper) |"), "{table3}");
    // The CSVs name each cell's learner, since the algorithm alone no longer tells them apart.
    let csv = read_csv(&pooled.join("table2.csv"));
    let cells: Vec<(String, String)> = strings(&csv, "learner")
        .into_iter()
        .zip(strings(&csv, "algorithm"))
        .collect();
    for cell in [
        ("ddpg", "ddpg"),
        ("td3", "ddpg"),
        ("ddpg", "per-ddpg"),
        ("td3", "per-ddpg"),
    ] {
        assert!(
            cells.contains(&(cell.0.to_string(), cell.1.to_string())),
            "{cell:?}: {csv}"
        );
    }
    // The report of the study's own directory is left as it was.
    assert!(!td3.join("learners.csv").exists());

    // Every run of both directories, once.
    let runs = read_csv(&pooled.join("runs.csv"));
    assert_eq!(runs.height(), 12, "{runs}");
    let ids = strings(&runs, "run");
    let score = |id: &str| numbers(&runs, "late_median")[ids.iter().position(|r| r == id).unwrap()];
    // Each run's learner as runs.csv gives it, and as its directory does.
    let learners = strings(&runs, "learner");
    for (id, learner) in ids.iter().zip(&learners) {
        let in_td3 = td3.join(id).join("DONE").exists();
        assert!(
            in_td3 != paper.join(id).join("DONE").exists(),
            "{id} in both"
        );
        assert_eq!(learner, if in_td3 { "td3" } else { "ddpg" }, "{id}");
    }
    let algorithms = strings(&runs, "algorithm");
    let scores = |algorithm: &str, learner: &str| -> Vec<f64> {
        ids.iter()
            .zip(&algorithms)
            .zip(&learners)
            .filter(|((_, a), l)| *a == algorithm && *l == learner)
            .map(|((id, _), _)| score(id))
            .collect()
    };

    let t = read_csv(&pooled.join("learners.csv"));
    assert_eq!(t.height(), 2, "{t}");
    let samplers = strings(&t, "sampler");
    let p_better = numbers(&t, "p_better");
    let (lo, hi) = (
        numbers(&t, "p_better_ci_low"),
        numbers(&t, "p_better_ci_high"),
    );
    for (i, sampler) in samplers.iter().enumerate() {
        let (a, b) = (scores(sampler, "td3"), scores(sampler, "ddpg"));
        assert_eq!((a.len(), b.len()), (3, 3), "{sampler}");
        let want = common::mann_whitney(&a, &b);
        assert!(
            (p_better[i] - want).abs() < 1e-12,
            "{sampler}: {} vs {want}",
            p_better[i]
        );
        assert!(lo[i] <= p_better[i] && p_better[i] <= hi[i], "{t}");
    }
    assert_eq!(numbers(&t, "runs_td3"), vec![3.0, 3.0]);
    assert_eq!(numbers(&t, "runs_paper"), vec![3.0, 3.0]);
    let md = std::fs::read_to_string(pooled.join("learners.md")).unwrap();
    assert!(md.contains("| TD3 + PER against PER DDPG |"), "{md}");
    // Three runs a side decide nothing, and the table says so.
    assert!(md.contains("too few runs"), "{md}");
}

#[test]
fn a_cell_reads_the_same_beside_another_study_as_in_its_own_report() {
    let dir = tempfile::tempdir().unwrap();
    // Six runs a cell: with three, a bootstrap of the mean has ten distinct values and its
    // 2.5 % and 97.5 % points are nearly the same whatever the draws.
    let (paper, td3) = sweeps_of(dir.path(), 6);
    for study in [&paper, &td3] {
        let out = report(&[study]);
        assert!(out.status.success(), "{}", common::stderr(&out));
    }
    let out = report(&[&td3, Path::new("--with"), &paper]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let pooled = td3.join("subsets").join("with=paper");
    // Every interval of every cell, bound for bound, whichever study's cells the pooled report
    // draws first: a cell's resamples depend on its own runs only.
    for (study, learner) in [(&paper, "ddpg"), (&td3, "td3")] {
        for table in ["table2.csv", "statistics.csv"] {
            let alone = read_csv(&study.join(table));
            let beside = read_csv(&pooled.join(table));
            let cell = |df: &DataFrame, i: usize| {
                (
                    strings(df, "algorithm")[i].clone(),
                    strings(df, "p")[i].clone(),
                )
            };
            let learners = strings(&beside, "learner");
            for i in 0..alone.height() {
                let j = (0..beside.height())
                    .find(|&j| learners[j] == learner && cell(&beside, j) == cell(&alone, i))
                    .unwrap_or_else(|| panic!("{table}: {learner} {:?} missing", cell(&alone, i)));
                for name in alone.get_column_names() {
                    assert_eq!(
                        strings(&alone, name)[i],
                        strings(&beside, name)[j],
                        "{table}, {learner} {:?}, {name}",
                        cell(&alone, i)
                    );
                }
            }
        }
    }
}

#[test]
fn a_run_in_both_directories_is_reported_once_and_a_missing_one_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let (paper, td3) = sweeps(dir.path());
    // A record copied into the other directory.
    let copied = common::run_dirs(&paper).remove(0);
    let id = copied.file_name().unwrap();
    let copy = td3.join(id);
    std::fs::create_dir(&copy).unwrap();
    for f in std::fs::read_dir(&copied).unwrap() {
        let f = f.unwrap().path();
        if f.is_file() {
            std::fs::copy(&f, copy.join(f.file_name().unwrap())).unwrap();
        }
    }
    let out = report(&[&td3, Path::new("--with"), &paper]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let err = common::stderr(&out);
    assert!(err.contains("is in two directories"), "{err}");
    let runs = read_csv(&td3.join("subsets").join("with=paper").join("runs.csv"));
    assert_eq!(runs.height(), 12, "{runs}");

    let missing = dir.path().join("results").join("nowhere");
    let out = report(&[&td3, Path::new("--with"), &missing]);
    assert!(!out.status.success());
    let err = common::stderr(&out);
    assert!(
        err.contains("nowhere") && err.contains("not an experiment directory"),
        "{err}"
    );
}

#[test]
fn a_cell_split_between_two_directories_reads_the_same_either_way_round() {
    let dir = tempfile::tempdir().unwrap();
    let results = dir.path().join("results");
    for (name, seeds) in [("early", "[0, 1, 2]"), ("late", "[3, 4, 5]")] {
        let text = spec(name, "", 3).replace("seeds = 3\n", &format!("seeds = {seeds}\n"));
        assert!(text.contains(seeds), "{text}");
        let spec_path = dir.path().join(format!("{name}.toml"));
        std::fs::write(&spec_path, text).unwrap();
        common::run_ok(&spec_path, &results, "2");
    }
    let (early, late) = (results.join("early"), results.join("late"));
    for (a, b) in [(&early, &late), (&late, &early)] {
        let out = report(&[a, Path::new("--with"), b]);
        assert!(out.status.success(), "{}", common::stderr(&out));
    }
    // Every cell holds six runs, three from each directory; the runs are ordered by id
    // whichever directory names the report, so each cell resamples the same sample.
    let pooled = |a: &Path, b: &str| a.join("subsets").join(format!("with={b}"));
    for table in ["runs.csv", "table2.csv", "statistics.csv"] {
        let one = std::fs::read_to_string(pooled(&early, "late").join(table)).unwrap();
        let other = std::fs::read_to_string(pooled(&late, "early").join(table)).unwrap();
        assert_eq!(one, other, "{table}");
    }
    let t = read_csv(&pooled(&early, "late").join("table2.csv"));
    assert_eq!(numbers(&t, "seeds_done"), vec![6.0, 6.0], "{t}");
}

#[test]
fn a_studys_claims_stand_beside_anothers_claim_by_claim() {
    let dir = tempfile::tempdir().unwrap();
    let results = dir.path().join("results");
    for (name, agent) in [("paper", ""), ("td3", "learner = \"td3\"\n")] {
        let spec = Tiny {
            name,
            seeds: 3,
            algorithms: &["ddpg", "aerdpg"],
            p: &[0.0],
            agent,
            ..Tiny::report_sized()
        };
        let spec_path = dir.path().join(format!("{name}.toml"));
        std::fs::write(&spec_path, spec.toml()).unwrap();
        common::run_ok(&spec_path, &results, "2");
    }
    let (paper, td3) = (results.join("paper"), results.join("td3"));
    // The other report must exist first; the error names the file it needs.
    let out = report(&[&td3, Path::new("--beside"), &paper]);
    assert!(!out.status.success());
    let err = common::stderr(&out);
    assert!(
        err.contains(&paper.join("verdicts.csv").display().to_string())
            && err.contains("report that directory first"),
        "{err}"
    );
    assert!(report(&[&paper]).status.success());
    let out = report(&[&td3, Path::new("--beside"), &paper]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let (ours, theirs) = (
        read_csv(&td3.join("verdicts.csv")),
        read_csv(&paper.join("verdicts.csv")),
    );
    let beside = read_csv(&td3.join("verdicts_beside.csv"));
    assert_eq!(beside.height(), ours.height(), "{beside}");
    let key = |df: &DataFrame, i: usize| ["p", "claim", "other"].map(|c| strings(df, c)[i].clone());
    for i in 0..beside.height() {
        // Each row is this report's claim, read as it reads it ...
        assert_eq!(key(&beside, i), key(&ours, i));
        assert_eq!(
            numbers(&beside, "p_better")[i],
            numbers(&ours, "p_better")[i]
        );
        // ... beside the other report's reading of the same claim.
        let j = (0..theirs.height())
            .find(|&j| key(&theirs, j) == key(&beside, i))
            .unwrap();
        assert_eq!(
            numbers(&beside, "beside_p_better")[i],
            numbers(&theirs, "p_better")[j]
        );
        assert_eq!(
            strings(&beside, "beside_family_verdict")[i],
            strings(&theirs, "family_verdict")[j]
        );
        // The paper's reading of the claim comes from the report that has the paper's numbers.
        assert_eq!(
            strings(&beside, "paper_aerdpg_ahead")[i],
            strings(&theirs, "paper_aerdpg_ahead")[j]
        );
    }
}
