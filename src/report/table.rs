//! One table, three renderings: Markdown, CSV and LaTeX.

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

/// A number for a CSV cell (empty for NaN or none).
pub fn raw(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x}"),
        _ => String::new(),
    }
}

/// A number rounded for a pretty cell.
pub fn pretty(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "n/a".into(),
    }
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
}
