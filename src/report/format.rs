//! How a number is written in a table: rounded in a Markdown or LaTeX cell, in full in a CSV
//! cell. Below every other module of the report, so that the statistics can word their
//! numbers too; [`crate::report::table`] re-exports both for the tables.

/// A number for a CSV cell (empty for NaN or none).
pub fn raw(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x}"),
        _ => String::new(),
    }
}

/// A value and its interval for a pretty cell, "v [lo, hi]", each rounded to `digits`.
pub fn interval(v: Option<f64>, lo: f64, hi: f64, digits: usize) -> String {
    format!(
        "{} [{}, {}]",
        pretty(v, digits),
        pretty(Some(lo), digits),
        pretty(Some(hi), digits)
    )
}

/// A number rounded for a pretty cell.
pub fn pretty(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "n/a".into(),
    }
}
