//! LAP taken apart in a report (issue 47): TD3 under uniform and LAP sampling with the MSE and
//! Huber losses, PAL under uniform, and the paper's learner with LAP and uniform replay, in one
//! tiny sweep; `decomposition.csv`'s probabilities are the Mann-Whitney statistics computed
//! here from the late-stage scores in `runs.csv`, an averaged row the mean of its two strata,
//! and the interaction the difference of the loss's two effects; `decomposition_units.csv`'s
//! effects the differences of the cells' means computed here.

mod common;

use std::collections::BTreeMap;

use common::read_csv;
use common::tiny::Tiny;
use polars::prelude::*;

/// The six cells, each a variant naming its learner, sampler and loss.
const VARIANTS: &str = r#"
[[variant]]
name = "uni-mse"
algorithm = "ddpg"
agent.learner = "td3"
[[variant]]
name = "uni-huber"
algorithm = "ddpg"
agent.learner = "td3"
agent.critic_loss = "huber"
[[variant]]
name = "lap-mse"
algorithm = "lap"
agent.learner = "td3"
agent.critic_loss = "mse"
[[variant]]
name = "lap-huber"
algorithm = "lap"
agent.learner = "td3"
[[variant]]
name = "uni-pal"
algorithm = "ddpg"
agent.learner = "td3"
agent.critic_loss = "pal"
[[variant]]
name = "paper-lap"
algorithm = "lap"
[[variant]]
name = "paper-uniform"
algorithm = "ddpg"
"#;

fn column<T>(df: &DataFrame, name: &str, f: impl Fn(&AnyValue) -> T) -> Vec<T> {
    let c = df.column(name).unwrap();
    (0..c.len()).map(|i| f(&c.get(i).unwrap())).collect()
}

fn text(v: &AnyValue) -> String {
    v.get_str().map_or_else(|| v.to_string(), str::to_string)
}

fn number(v: &AnyValue) -> f64 {
    v.try_extract::<f64>().unwrap_or(f64::NAN)
}

#[test]
fn the_sampling_by_loss_square_is_read_from_the_runs_scores() {
    let dir = tempfile::tempdir().unwrap();
    let spec = Tiny {
        name: "decomposed",
        seeds: 3,
        algorithms: &["ddpg"],
        p: &[0.25],
        tail: VARIANTS,
        ..Tiny::report_sized()
    }
    .toml()
    // The variants name their samplers; a grid axis would override them.
    .replace("algorithm = [\"ddpg\"]\n", "");
    let spec_path = dir.path().join("decomposed.toml");
    std::fs::write(&spec_path, spec).unwrap();
    let results = dir.path().join("results");
    common::run_ok(&spec_path, &results, "2");
    let exp = results.join("decomposed");
    let out = std::process::Command::new(common::bin())
        .arg("report")
        .arg(&exp)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", common::stderr(&out));

    // Each variant's late-stage scores, from runs.csv.
    let runs = read_csv(&exp.join("runs.csv"));
    let mut scores: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (variant, score) in
        column(&runs, "variant", text)
            .into_iter()
            .zip(column(&runs, "late_median", number))
    {
        scores.entry(variant).or_default().push(score);
    }
    assert_eq!(scores.len(), 7, "{runs}");
    let p = |a: &str, b: &str| common::mann_whitney(&scores[a], &scores[b]);

    let t = read_csv(&exp.join("decomposition.csv"));
    let rows: Vec<(String, String, f64)> = column(&t, "measure", text)
        .into_iter()
        .zip(column(&t, "comparison", text))
        .zip(column(&t, "p_better", number))
        .map(|((m, c), p)| (m, c, p))
        .collect();
    let of = |comparison: &str| -> Vec<f64> {
        rows.iter()
            .filter(|(m, c, _)| m == "score" && c == comparison)
            .map(|r| r.2)
            .collect()
    };
    let close = |got: &[f64], want: &[f64]| {
        assert_eq!(got.len(), want.len(), "{t}");
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{got:?} against {want:?}: {t}");
        }
    };
    let (loss_uni, loss_lap) = (p("uni-huber", "uni-mse"), p("lap-huber", "lap-mse"));
    close(&of("loss: Huber over MSE, uniform sampling"), &[loss_uni]);
    close(&of("loss: Huber over MSE, LAP sampling"), &[loss_lap]);
    close(
        &of("loss: Huber over MSE, averaged over sampling"),
        &[(loss_uni + loss_lap) / 2.0],
    );
    close(
        &of("sampling: LAP over uniform, MSE"),
        &[p("lap-mse", "uni-mse")],
    );
    close(
        &of("sampling: LAP over uniform, Huber"),
        &[p("lap-huber", "uni-huber")],
    );
    close(
        &of("PAL under uniform against LAP + Huber"),
        &[p("uni-pal", "lap-huber")],
    );
    close(
        &of("the paper's learner: LAP against its sampler"),
        &[p("paper-lap", "paper-uniform")],
    );
    // Both measures, the same eight comparisons: six of the square, PAL, the paper's learner.
    assert_eq!(rows.len(), 2 * 8, "{t}");

    // The interaction as the Markdown states it.
    let md = std::fs::read_to_string(exp.join("decomposition.md")).unwrap();
    let line = md
        .lines()
        .find(|l| l.starts_with("- p = 0.25, late-stage score: "))
        .unwrap_or_else(|| panic!("{md}"));
    let stated: f64 = line
        .trim_start_matches("- p = 0.25, late-stage score: ")
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (stated - (loss_lap - loss_uni)).abs() < 0.005 + 1e-12,
        "{line}: {}",
        loss_lap - loss_uni
    );
    // The cells named by learner, sampler and loss.
    assert!(md.contains("| TD3 + LAP + Huber |"), "{md}");
    assert!(
        md.contains("| LAP DDPG + Huber |") || md.contains("+ Huber |"),
        "{md}"
    );

    // The measured scale: each effect the contrast of the cells' means computed here, the
    // episodes with a run that never reaches -40 counted at the longest run's length.
    let reached = column(&runs, "episodes_to_threshold", number);
    let length = column(&runs, "episodes", number)
        .into_iter()
        .fold(0.0, f64::max);
    let mut episodes: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (variant, e) in column(&runs, "variant", text).into_iter().zip(reached) {
        let e = if e.is_nan() { length } else { e };
        episodes.entry(variant).or_default().push(e);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let units = read_csv(&exp.join("decomposition_units.csv"));
    let estimates: Vec<(String, String, f64)> = column(&units, "measure", text)
        .into_iter()
        .zip(column(&units, "quantity", text))
        .zip(column(&units, "estimate", number))
        .map(|((m, q), e)| (m, q, e))
        .collect();
    for (measure, of) in [("score", &scores), ("sooner", &episodes)] {
        let m = |v: &str| mean(&of[v]);
        let want = [
            (
                "loss: Huber - MSE, uniform sampling",
                m("uni-huber") - m("uni-mse"),
            ),
            (
                "loss: Huber - MSE, LAP sampling",
                m("lap-huber") - m("lap-mse"),
            ),
            ("sampling: LAP - uniform, MSE", m("lap-mse") - m("uni-mse")),
            (
                "interaction: the loss's effect under LAP - under uniform",
                (m("lap-huber") - m("lap-mse")) - (m("uni-huber") - m("uni-mse")),
            ),
            (
                "PAL under uniform - LAP + Huber",
                m("uni-pal") - m("lap-huber"),
            ),
        ];
        for (quantity, value) in want {
            let got: Vec<f64> = estimates
                .iter()
                .filter(|(me, q, _)| me == measure && q == quantity)
                .map(|r| r.2)
                .collect();
            close(&got, &[value]);
        }
    }
    // Per measure: four cell means, seven effects, PAL's mean and its difference.
    assert_eq!(estimates.len(), 2 * 13, "{units}");

    // The learning curves, a panel per question, each cell under its name with its seeds.
    let svg = std::fs::read_to_string(exp.join("figures/decomposition.svg")).unwrap();
    for label in [
        "TD3 + uniform + PAL (n=3)",
        "TD3 + LAP + MSE (n=3)",
        "sampling x loss",
        "the paper&apos;s learner",
    ] {
        assert!(
            svg.contains(label) || svg.contains(&label.replace("&apos;", "'")),
            "{label}"
        );
    }
}
