//! One table, three renderings: Markdown, CSV and LaTeX.

pub use super::format::{interval, pretty, raw};

/// A table of formatted cells (Markdown/LaTeX) and raw cells (CSV).
#[derive(Debug, Default, Clone)]
pub struct Table {
    /// Column names.
    pub headers: Vec<String>,
    /// Rows for Markdown and LaTeX (rounded, with intervals).
    pub pretty: Vec<Vec<String>>,
    /// CSV header.
    pub csv_headers: Vec<String>,
    /// Rows for CSV (full precision, one value per column).
    pub raw: Vec<Vec<String>>,
    /// Markdown after the table (in `stem.md` only).
    pub notes: String,
}

/// `text` as LaTeX source that typesets it literally: each of `& % $ # _ { } ~ ^ \` (and `|`,
/// which the OT1 font has no glyph for outside math) becomes its escape; all else passes through.
pub fn latex_escape(text: &str) -> String {
    let mut s = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' | '%' | '$' | '#' | '_' | '{' | '}' => {
                s.push('\\');
                s.push(c);
            }
            '~' => s.push_str("\\textasciitilde{}"),
            '^' => s.push_str("\\^{}"),
            '\\' => s.push_str("\\textbackslash{}"),
            '|' => s.push_str("$|$"),
            _ => s.push(c),
        }
    }
    s
}

impl Table {
    /// Writes `stem.md` (with `intro` above the table), `stem.csv` and `stem.tex` into `dir`
    /// (each atomically); returns the Markdown.
    pub fn write_all(
        &self,
        dir: &std::path::Path,
        stem: &str,
        intro: &str,
        caption: &str,
    ) -> std::io::Result<String> {
        let md = format!("{intro}{}{}", self.markdown(), self.notes);
        crate::fsutil::write_atomic(&dir.join(format!("{stem}.md")), md.as_bytes())?;
        crate::fsutil::write_atomic(&dir.join(format!("{stem}.csv")), self.csv().as_bytes())?;
        crate::fsutil::write_atomic(
            &dir.join(format!("{stem}.tex")),
            self.latex(caption).as_bytes(),
        )?;
        Ok(md)
    }

    /// GitHub Markdown.
    pub fn markdown(&self) -> String {
        let row = |cells: &[String]| {
            cells
                .iter()
                .map(|c| c.replace('|', "\\|"))
                .collect::<Vec<_>>()
                .join(" | ")
        };
        let mut s = format!("| {} |\n", row(&self.headers));
        s += &format!("|{}|\n", vec!["---"; self.headers.len()].join("|"));
        for r in &self.pretty {
            s += &format!("| {} |\n", row(r));
        }
        s
    }

    /// CSV (RFC 4180 quoting where needed).
    pub fn csv(&self) -> String {
        let quote = |c: &String| {
            if c.contains([',', '"', '\n']) {
                format!("\"{}\"", c.replace('"', "\"\""))
            } else {
                c.clone()
            }
        };
        let line = |r: &Vec<String>| r.iter().map(quote).collect::<Vec<_>>().join(",") + "\n";
        let mut s = line(&self.csv_headers);
        self.raw.iter().for_each(|r| s += &line(r));
        s
    }

    /// A LaTeX tabular (booktabs).
    pub fn latex(&self, caption: &str) -> String {
        let esc = latex_escape;
        let mut s = format!(
            "% {caption}\n\\begin{{tabular}}{{{}}}\n\\toprule\n",
            "l".repeat(self.headers.len())
        );
        s += &format!(
            "{} \\\\\n\\midrule\n",
            self.headers
                .iter()
                .map(|h| esc(h))
                .collect::<Vec<_>>()
                .join(" & ")
        );
        for r in &self.pretty {
            s += &format!(
                "{} \\\\\n",
                r.iter().map(|c| esc(c)).collect::<Vec<_>>().join(" & ")
            );
        }
        s + "\\bottomrule\n\\end{tabular}\n"
    }
}

/// A column (or a group of columns) of a table of rows `R`: its Markdown/LaTeX headers, its
/// CSV headers, and a row's cells for each, defined together so that they cannot fall out of
/// step. A group may have CSV columns only (no Markdown header), or more CSV columns than
/// Markdown ones (an interval's bounds).
struct Column<'a, R> {
    headers: Vec<String>,
    csv_headers: Vec<String>,
    cells: Box<dyn Fn(&R) -> RowCells + 'a>,
}

/// A row's cells of one column group: Markdown/LaTeX cells, then CSV cells.
type RowCells = (Vec<String>, Vec<String>);

/// The columns of a table whose rows are values of `R`, in order; [`Columns::table`] renders
/// the rows as a [`Table`] (Markdown, CSV and LaTeX).
pub struct Columns<'a, R> {
    columns: Vec<Column<'a, R>>,
}

impl<R> Default for Columns<'_, R> {
    fn default() -> Self {
        Self {
            columns: Vec::new(),
        }
    }
}

impl<'a, R> Columns<'a, R> {
    /// No columns yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a column with the Markdown header `header` and the CSV columns `csv`: `cells`
    /// gives a row's Markdown cell and its CSV cells (one per name of `csv`).
    pub fn column(
        self,
        header: impl Into<String>,
        csv: &[&str],
        cells: impl Fn(&R) -> (String, Vec<String>) + 'a,
    ) -> Self {
        self.group(
            vec![header.into()],
            csv.iter().map(|c| c.to_string()).collect(),
            move |r| {
                let (pretty, raw) = cells(r);
                (vec![pretty], raw)
            },
        )
    }

    /// Appends a group of Markdown columns `headers` and CSV columns `csv_headers`: `cells`
    /// gives a row's cells for each (as many as there are headers).
    pub fn group(
        mut self,
        headers: Vec<String>,
        csv_headers: Vec<String>,
        cells: impl Fn(&R) -> (Vec<String>, Vec<String>) + 'a,
    ) -> Self {
        self.columns.push(Column {
            headers,
            csv_headers,
            cells: Box::new(cells),
        });
        self
    }

    /// The rows as a table, one line per row in the order given. Panics if a group gives a
    /// row a different number of cells than it has headers (a bug in the table's definition).
    pub fn table(&self, rows: &[R]) -> Table {
        let mut t = Table::default();
        for c in &self.columns {
            t.headers.extend(c.headers.iter().cloned());
            t.csv_headers.extend(c.csv_headers.iter().cloned());
        }
        for r in rows {
            let (mut pretty, mut raw) = (Vec::new(), Vec::new());
            for c in &self.columns {
                let (p, w) = (c.cells)(r);
                assert_eq!(p.len(), c.headers.len(), "cells of {:?}", c.headers);
                assert_eq!(w.len(), c.csv_headers.len(), "cells of {:?}", c.csv_headers);
                pretty.extend(p);
                raw.extend(w);
            }
            t.pretty.push(pretty);
            t.raw.push(raw);
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latex_escapes_every_special_character_once() {
        let name = r"a&b%c$d#e_f{g}h~i^j\k|l";
        let want = r"a\&b\%c\$d\#e\_f\{g\}h\textasciitilde{}i\^{}j\textbackslash{}k$|$l";
        assert_eq!(latex_escape(name), want);
        let t = Table {
            headers: vec!["variant".into(), "x".into()],
            pretty: vec![vec![name.into(), "-0.5 [-1, 0]".into()]],
            ..Default::default()
        };
        let tex = t.latex("cap");
        assert!(
            tex.contains(&format!("{want} & -0.5 [-1, 0] \\\\\n")),
            "{tex}"
        );
        assert!(tex.starts_with("% cap\n\\begin{tabular}{ll}\n"), "{tex}");
    }

    /// A row type with an interval column: its Markdown cell and its CSV cells come from one
    /// definition, and read back in place.
    #[test]
    fn typed_rows_render_to_markdown_csv_and_latex_in_step() {
        struct Row {
            name: &'static str,
            value: f64,
            interval: (f64, f64),
        }
        let columns = Columns::new()
            .group(vec!["name".into()], vec!["name".into()], |r: &Row| {
                (vec![r.name.to_string()], vec![r.name.to_string()])
            })
            .column(
                "value [95 % CI]",
                &["value", "ci_low", "ci_high"],
                |r: &Row| {
                    let text = |v| pretty(Some(v), 1);
                    (
                        format!(
                            "{} [{}, {}]",
                            text(r.value),
                            text(r.interval.0),
                            text(r.interval.1)
                        ),
                        vec![
                            raw(Some(r.value)),
                            raw(Some(r.interval.0)),
                            raw(Some(r.interval.1)),
                        ],
                    )
                },
            )
            .group(Vec::new(), vec!["csv_only".into()], |_: &Row| {
                (Vec::new(), vec!["x".into()])
            });
        let rows = [
            Row {
                name: "a_b",
                value: 0.3,
                interval: (0.125, 0.5),
            },
            Row {
                name: "c",
                value: f64::NAN,
                interval: (f64::NAN, 1.0),
            },
        ];
        let t = columns.table(&rows);
        assert_eq!(
            t.markdown(),
            "| name | value [95 % CI] |\n|---|---|\n| a_b | 0.3 [0.1, 0.5] |\n| c | n/a [n/a, 1.0] |\n"
        );
        let csv = t.csv();
        let lines: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
        assert_eq!(lines[0], ["name", "value", "ci_low", "ci_high", "csv_only"]);
        assert_eq!(lines[1], ["a_b", "0.3", "0.125", "0.5", "x"]);
        assert_eq!(lines[2], ["c", "", "", "1", "x"]);
        let values: Vec<f64> = lines[1][1..4].iter().map(|v| v.parse().unwrap()).collect();
        assert_eq!(
            values,
            [rows[0].value, rows[0].interval.0, rows[0].interval.1]
        );
        let tex = t.latex("cap");
        assert!(tex.starts_with("% cap\n\\begin{tabular}{ll}\n"), "{tex}");
        assert!(tex.contains("a\\_b & 0.3 [0.1, 0.5] \\\\\n"), "{tex}");
    }
}
