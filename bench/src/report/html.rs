//! `index.html`: one page with the table and every plot, no scripts or external styles; the
//! plots and CSVs it shows are files of the same folder, referenced by relative paths.

use super::table::{Line, COLUMNS};

/// A plot as the page shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Heading above it.
    pub caption: String,
    /// PNG path relative to the page.
    pub png: String,
    /// SVG path relative to the page.
    pub svg: String,
}

/// Escapes text for HTML element content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

fn cell(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "&ndash;".to_owned(), |x| format!("{x:.decimals$}"))
}

/// The page: `intro` paragraphs (plain text), the table of `lines`, links to `files`, and the
/// figures.
pub fn render(
    title: &str,
    intro: &[String],
    lines: &[Line],
    sections: &[(String, String)],
    files: &[String],
    figures: &[Figure],
) -> String {
    let mut h = open_page(title, intro);
    let mut w = |s: &str| h.push_str(s);
    w("<h2>Step figures</h2>\n<table>\n<tr>");
    for c in COLUMNS {
        w(&format!("<th>{}</th>", escape(c)));
    }
    w("</tr>\n");
    for l in lines {
        let class = match l.signal {
            super::table::Signal::Pose(_) => " class=\"pose\"",
            super::table::Signal::Leg(_) => "",
        };
        w(&format!(
            "<tr{class}><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td>{}</td></tr>\n",
            escape(l.scenario.name()),
            escape(&l.controller),
            escape(l.source.name()),
            escape(&l.signal.label()),
            cell(l.settling_s, 3),
            cell(l.overshoot_mm, 3),
            cell(l.steady_state_error_mm, 4),
            cell(l.peak_v, 2),
            escape(&l.note),
        ));
    }
    w("</table>\n");
    for (heading, text) in sections {
        w(&format!(
            "<h2>{}</h2>\n<pre>{}</pre>\n",
            escape(heading),
            escape(text)
        ));
    }
    close_page(&mut h, files, figures);
    h
}

/// A table of text cells as the page shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct HtmlTable {
    /// Heading above it.
    pub caption: String,
    /// Column headings.
    pub header: Vec<String>,
    /// Rows of cells (plain text), as many as the header.
    pub rows: Vec<Vec<String>>,
}

/// A page of `intro` paragraphs (plain text), `tables`, links to `files` and the figures.
pub fn render_tables(
    title: &str,
    intro: &[String],
    tables: &[HtmlTable],
    files: &[String],
    figures: &[Figure],
) -> String {
    let mut h = open_page(title, intro);
    for t in tables {
        h.push_str(&format!("<h2>{}</h2>\n", escape(&t.caption)));
        push_table(&mut h, &t.header, &t.rows, 0);
    }
    close_page(&mut h, files, figures);
    h
}

/// Appends a table of `headings` over `rows` (plain text) to `h`; the cells after the first
/// `text_columns` of each row are numbers, aligned right.
pub fn push_table<H: AsRef<str>>(
    h: &mut String,
    headings: &[H],
    rows: &[Vec<String>],
    text_columns: usize,
) {
    h.push_str("<table>\n<tr>");
    for c in headings {
        h.push_str(&format!("<th>{}</th>", escape(c.as_ref())));
    }
    h.push_str("</tr>\n");
    for r in rows {
        h.push_str("<tr>");
        for (i, c) in r.iter().enumerate() {
            let class = if i < text_columns { "" } else { " class=\"n\"" };
            h.push_str(&format!("<td{class}>{}</td>", escape(c)));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
}

/// The page's head, styles, title and intro paragraphs.
fn open_page(title: &str, intro: &[String]) -> String {
    let mut h = String::new();
    let mut w = |s: &str| h.push_str(s);
    w("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    w(&format!("<title>{}</title>\n", escape(title)));
    w(
        "<style>\nbody{font-family:sans-serif;margin:2em;max-width:1100px}\n\
       table{border-collapse:collapse;font-size:0.9em}\n\
       td,th{border:1px solid #bbb;padding:2px 6px}\ntd.n{text-align:right}\n\
       tr.pose{font-weight:bold;background:#f3f3f3}\nimg{max-width:100%;border:1px solid #ddd}\n\
       </style>\n</head>\n<body>\n",
    );
    w(&format!("<h1>{}</h1>\n", escape(title)));
    for p in intro {
        w(&format!("<p>{}</p>\n", escape(p)));
    }
    h
}

/// The links to `files`, the figures and the end of the page.
fn close_page(h: &mut String, files: &[String], figures: &[Figure]) {
    let mut w = |s: &str| h.push_str(s);
    w("<h2>Files</h2>\n<ul>\n");
    for f in files {
        let f = escape(f);
        w(&format!("<li><a href=\"{f}\">{f}</a></li>\n"));
    }
    w("</ul>\n<h2>Plots</h2>\n");
    for fig in figures {
        let (png, svg) = (escape(&fig.png), escape(&fig.svg));
        w(&format!(
            "<h3>{}</h3>\n<p><a href=\"{svg}\"><img src=\"{png}\" alt=\"{}\"></a></p>\n",
            escape(&fig.caption),
            escape(&fig.caption)
        ));
    }
    w("</body>\n</html>\n");
}
