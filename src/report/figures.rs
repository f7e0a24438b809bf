//! The Figure 6 analogue: mean smoothed return per algorithm with its band across seeds, one
//! panel per p, the threshold drawn; PNG and SVG.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::cells::{cells, CellKey};
use super::runs::{curves, RunInfo, Units};
use super::settings::{ReportConfig, Resamples};
use super::stats::{bootstrap_ci, iqm, mean};
use crate::experiment::RunState;
use crate::replay::Algorithm;

/// One line of a panel: label, colour, and per-episode (mean, lo, hi).
#[derive(Clone)]
pub struct Band {
    /// Legend label.
    pub label: String,
    /// Line colour.
    pub color: RGBColor,
    /// Per-episode mean and interval.
    pub points: Vec<(f64, f64, f64)>,
}

/// A panel: title and bands.
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// Lines with bands.
    pub bands: Vec<Band>,
}

/// Axes of a figure.
pub struct Axes<'a> {
    /// X-axis label.
    pub x_label: &'a str,
    /// X value of point i is `x_origin + i * x_step`.
    pub x_step: f64,
    /// X value of the first point.
    pub x_origin: f64,
    /// The label of each point's tick, where the points are not numbers on a scale (empty:
    /// the x values themselves).
    pub x_ticks: &'a [String],
    /// Y-axis label.
    pub y_label: &'a str,
    /// A horizontal reference line (the -40 threshold, or 0).
    pub reference: Option<f64>,
    /// Lowest and highest y shown (values beyond are clipped).
    pub y_limits: (f64, f64),
}

/// Colour of each algorithm in every figure.
pub fn color(a: Algorithm) -> RGBColor {
    match a {
        Algorithm::Ddpg => RGBColor(31, 119, 180),
        Algorithm::PerDdpg => RGBColor(214, 39, 40),
        Algorithm::Aerdpg => RGBColor(44, 160, 44),
        Algorithm::Lap => RGBColor(148, 103, 189),
    }
}

/// Whether the cells `keys` can be told apart by their algorithm's colour: they share one
/// setting and one learner (else two cells of an algorithm would share a colour, and each cell
/// takes its own from the palette).
pub fn colour_by_algorithm<'a>(mut keys: impl Iterator<Item = &'a CellKey>) -> bool {
    let Some(first) = keys.next() else {
        return true;
    };
    keys.all(|k| k.setting == first.setting && k.same_learner(first))
}

/// Trailing mean over the last `w` values (fewer at the start).
pub fn smooth(v: &[f64], w: usize) -> Vec<f64> {
    (0..v.len())
        .map(|e| mean(&v[(e + 1).saturating_sub(w.max(1))..=e]))
        .collect()
}

/// Per-episode IQM and its bootstrap interval across the seeds' curves (rliable's
/// sample-efficiency curves): one diverging seed would otherwise carry a mean off the scale.
pub fn band(curves: &[Vec<f64>], cfg: &ReportConfig) -> Vec<(f64, f64, f64)> {
    let len = curves.iter().map(Vec::len).min().unwrap_or(0);
    let reps = cfg.resamples(Resamples::Band);
    (0..len)
        .map(|e| {
            let at: Vec<f64> = curves.iter().map(|c| c[e]).collect();
            let (lo, hi) = bootstrap_ci(&at, iqm, reps, cfg.confidence, cfg.bootstrap_seed);
            (iqm(&at), lo, hi)
        })
        .collect()
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    panels: &[Panel],
    axes: &Axes<'_>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("{e:?}");
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (area, panel) in areas.iter().zip(panels) {
        let len = panel
            .bands
            .iter()
            .map(|b| b.points.len())
            .max()
            .unwrap_or(1)
            .max(2) as f64;
        let x_min = axes.x_origin;
        let x_max = x_min + (len - 1.0) * axes.x_step;
        let finite = |v: &f64| v.is_finite();
        let lows = panel
            .bands
            .iter()
            .flat_map(|b| b.points.iter().map(|p| p.1))
            .filter(finite);
        let highs = panel
            .bands
            .iter()
            .flat_map(|b| b.points.iter().map(|p| p.2))
            .filter(finite);
        let r = axes.reference.unwrap_or(f64::NAN);
        let (lo, hi) = (lows.fold(r, f64::min), highs.fold(r, f64::max));
        let pad = 0.05 * (hi - lo).abs().max(1e-3);
        let y_min = (lo - pad).max(axes.y_limits.0);
        let y_max = (hi + pad).min(axes.y_limits.1).max(y_min + 1e-3);
        // Values beyond the limits are drawn at the edge; the title says so.
        let clipped = panel
            .bands
            .iter()
            .flat_map(|b| &b.points)
            .any(|p| p.0.is_finite() && (p.0 < axes.y_limits.0 || p.0 > axes.y_limits.1));
        let title = if clipped {
            format!(
                "{} (beyond [{}, {}]: at the edge)",
                panel.title,
                tick(axes.y_limits.0, 0),
                tick(axes.y_limits.1, 0)
            )
        } else {
            panel.title.clone()
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x_min..x_max, y_min..y_max)
            .map_err(err)?;
        // Ticks as a reader writes them: integers where the axis counts, no "-0".
        let x_digits = if axes.x_step.fract() == 0.0 { 0 } else { 1 };
        let y_digits = digits_for(y_max - y_min);
        let named = |v: &f64| {
            let i = (*v - axes.x_origin) / axes.x_step;
            let near = (i - i.round()).abs() < 1e-6 && i >= -0.5;
            let label = near.then(|| axes.x_ticks.get(i.round() as usize)).flatten();
            label.cloned().unwrap_or_default()
        };
        let x_fmt = move |v: &f64| {
            if axes.x_ticks.is_empty() {
                tick(*v, x_digits)
            } else {
                named(v)
            }
        };
        let y_fmt = move |v: &f64| tick(*v, y_digits);
        chart
            .configure_mesh()
            .x_desc(axes.x_label)
            .y_desc(axes.y_label)
            .x_labels(if axes.x_ticks.is_empty() {
                11
            } else {
                axes.x_ticks.len()
            })
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(err)?;
        let clip = |v: f64| v.clamp(y_min, y_max);
        let x = |i: usize| x_min + i as f64 * axes.x_step;
        for b in &panel.bands {
            if b.points.iter().any(|p| p.1 != p.2) {
                let upper = b.points.iter().enumerate().map(|(i, p)| (x(i), clip(p.2)));
                let lower = b
                    .points
                    .iter()
                    .enumerate()
                    .rev()
                    .map(|(i, p)| (x(i), clip(p.1)));
                let outline: Vec<(f64, f64)> =
                    upper.chain(lower).filter(|p| p.1.is_finite()).collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(outline, b.color.mix(0.18))))
                    .map_err(err)?;
            }
            let line = b.points.iter().enumerate().map(|(i, p)| (x(i), clip(p.0)));
            let color = b.color;
            chart
                // Width 1: the bitmap backend draws a wider polyline with miter joins, which at the
                // sharp reversals of a noisy curve become spikes through the axes.
                .draw_series(LineSeries::new(line, color.stroke_width(1)))
                .map_err(err)?
                .label(b.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        if let Some(r) = axes.reference {
            chart
                .draw_series(DashedLineSeries::new(
                    [(x_min, r), (x_max, r)],
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(err)?
                .label(format!("{r}"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Decimals that tell ticks apart over a span.
fn digits_for(span: f64) -> usize {
    if span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else {
        2
    }
}

/// A tick label with at most `digits` decimals, as a reader writes it: no trailing zeros
/// ("2", "0.1", not "2.0", "0.10") and never "-0".
fn tick(v: f64, digits: usize) -> String {
    let s = format!("{v:.digits$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Writes `stem.png` and `stem.svg` of the panels.
pub fn save(dir: &Path, stem: &str, panels: &[Panel], axes: &Axes<'_>) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    draw(
        BitMapBackend::new(&dir.join(format!("{stem}.png")), size(panels)).into_drawing_area(),
        panels,
        axes,
    )?;
    save_svg(dir, stem, panels, axes)
}

/// Writes `stem.svg` of the panels only (for figures many enough that their PNGs would weigh
/// on the repository: an SVG is a fifth of the PNG's size, and compresses).
pub fn save_svg(dir: &Path, stem: &str, panels: &[Panel], axes: &Axes<'_>) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    draw(
        SVGBackend::new(&dir.join(format!("{stem}.svg")), size(panels)).into_drawing_area(),
        panels,
        axes,
    )
}

/// A figure's size in pixels: 520 x 440 a panel, side by side.
fn size(panels: &[Panel]) -> (u32, u32) {
    (520 * panels.len().max(1) as u32, 440)
}

/// A colour per line: the algorithm's where each algorithm has one setting, else a palette of
/// 20 (matplotlib's tab10, then tab20's light shades), so that a panel of up to 20 lines
/// never draws two in one colour.
pub fn palette(i: usize) -> RGBColor {
    const P: [RGBColor; 20] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
        RGBColor(174, 199, 232),
        RGBColor(255, 152, 150),
        RGBColor(152, 223, 138),
        RGBColor(255, 187, 120),
        RGBColor(197, 176, 213),
        RGBColor(196, 156, 148),
        RGBColor(247, 182, 210),
        RGBColor(199, 199, 199),
        RGBColor(219, 219, 141),
        RGBColor(158, 218, 229),
    ];
    P[i % P.len()]
}

/// `figures/learning_curves.{png,svg}` of the experiment's finished runs: one panel per p,
/// one band per cell (algorithm, variant and other grid values).
pub fn learning_curves(
    experiment_dir: &Path,
    runs: &[RunInfo],
    cfg: &ReportConfig,
) -> anyhow::Result<()> {
    let done: Vec<RunInfo> = runs
        .iter()
        .filter(|r| r.state == RunState::Done)
        .cloned()
        .collect();
    if done.is_empty() {
        return Ok(());
    }
    let refs: Vec<&RunInfo> = done.iter().collect();
    let all = curves(&refs, "return", cfg.units)?;
    let groups = cells(&done);
    let by_algorithm = colour_by_algorithm(groups.iter().map(|(k, _)| k));
    let mut ps: Vec<f64> = done
        .iter()
        .filter_map(|r| r.config.as_ref().map(|c| c.env.p))
        .collect();
    ps.sort_by(f64::total_cmp);
    ps.dedup();
    let mut panels = Vec::new();
    for p in ps {
        let mut bands = Vec::new();
        for (i, (key, members)) in groups
            .iter()
            .filter(|(_, m)| m[0].config.as_ref().is_some_and(|c| c.env.p == p))
            .enumerate()
        {
            let seeds: Vec<Vec<f64>> = all
                .iter()
                .filter(|(id, _)| members.iter().any(|m| m.id == *id))
                .map(|(_, c)| smooth(c, cfg.window))
                .collect();
            bands.push(Band {
                label: format!("{} (n={})", key.label(), seeds.len()),
                color: if by_algorithm {
                    color(key.algorithm())
                } else {
                    palette(i)
                },
                points: band(&seeds, cfg),
            });
        }
        panels.push(Panel {
            title: format!("p = {p}"),
            bands,
        });
    }
    save_learning_curves(
        &experiment_dir.join("figures"),
        "learning_curves",
        &panels,
        cfg,
    )
}

/// Writes `stem.png` and `stem.svg` of learning-curve panels into `dir`: the trailing mean of
/// the return per episode (in `report.units`), the threshold drawn.
pub fn save_learning_curves(
    dir: &Path,
    stem: &str,
    panels: &[Panel],
    cfg: &ReportConfig,
) -> anyhow::Result<()> {
    let units = match cfg.units {
        Units::Own => "",
        Units::Spec => "SPEC-reward ",
    };
    let label = format!(
        "{units}return, trailing {}-episode mean (IQM of seeds)",
        cfg.window
    );
    let axes = Axes {
        x_label: "episode",
        x_step: 1.0,
        x_origin: 0.0,
        x_ticks: &[],
        y_label: &label,
        reference: Some(cfg.threshold),
        // The converged region and the way there; a collapse shows as a line on the floor.
        y_limits: (-150.0, 0.0),
    };
    save(dir, stem, panels, &axes)
}

#[cfg(test)]
mod tests {
    use super::{band, palette, tick};
    use crate::report::settings::ReportConfig;

    #[test]
    fn twenty_lines_get_twenty_colours() {
        let colours: Vec<(u8, u8, u8)> = (0..20)
            .map(|i| {
                let c = palette(i);
                (c.0, c.1, c.2)
            })
            .collect();
        for (i, a) in colours.iter().enumerate() {
            assert!(!colours[..i].contains(a), "line {i} repeats {a:?}");
        }
    }

    #[test]
    fn a_diverging_seed_does_not_carry_the_learning_curve_off_the_scale() {
        // Four seeds, one diverged at episode 1: the IQM drops the outer value of each end.
        let curves = vec![
            vec![-30.0, -30.0],
            vec![-32.0, -32.0],
            vec![-34.0, -34.0],
            vec![-36.0, -1e6],
        ];
        let points = band(&curves, &ReportConfig::default());
        assert_eq!(points[0].0, -33.0);
        assert_eq!(points[1].0, -33.0);
        for (centre, lo, hi) in points {
            assert!(lo <= centre && centre <= hi && lo >= -1e6 && hi <= -30.0);
        }
    }

    #[test]
    fn ticks_read_as_written_by_hand() {
        assert_eq!(tick(200.0, 0), "200");
        assert_eq!(tick(2.0, 1), "2");
        assert_eq!(tick(0.1, 2), "0.1");
        assert_eq!(tick(-0.25, 2), "-0.25");
        assert_eq!(tick(-0.001, 2), "0");
        assert_eq!(tick(-0.0, 0), "0");
        assert_eq!(tick(-40.0, 0), "-40");
        assert_eq!(tick(1500.0, 0), "1500");
    }
}
