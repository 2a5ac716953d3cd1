//! `report.html`: the report as one self-contained page a clinician opens
//! by double-clicking and prints on A4: the tables of report.md, the
//! figures embedded as PNG data (no file beside it needed, no request
//! leaving it: its Content-Security-Policy allows none), then the steps'
//! notes.
//!
//! The tables and notes are report.md's own text turned into HTML by
//! pulldown-cmark, so the two files cannot say different things. Any raw
//! HTML in the text (a session name, a note) is shown as text, never
//! interpreted.

use std::path::Path;

use base64::Engine as _;
use pulldown_cmark::{html, Event, Options, Parser};

use crate::atomic::{write_atomically, WriteError};
use crate::report::session::{markdown_notes, markdown_tables, Report};

/// A figure of the report: its caption and its PNG bytes.
#[derive(Debug, Clone, Copy)]
pub struct Figure<'a> {
    /// E.g. "Figure 2: joint angles over the scored motion".
    pub caption: &'a str,
    /// A PNG file's bytes.
    pub png: &'a [u8],
}

/// The page's style: readable on screen, one column on A4 in print, no
/// table or figure split across pages.
const STYLE: &str = "\
@page { size: A4; margin: 14mm; }
body { font-family: system-ui, 'DejaVu Sans', sans-serif; color: #222; max-width: 60em; margin: 2em auto; padding: 0 1em; line-height: 1.4; }
h1 { font-size: 1.5em; border-bottom: 2px solid #1f77b4; padding-bottom: 0.2em; }
h2 { font-size: 1.15em; margin-top: 1.6em; color: #1f4e79; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.85em; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; }
th { background: #eef3f8; }
tr:nth-child(even) td { background: #fafafa; }
figure { margin: 1.2em 0; break-inside: avoid; page-break-inside: avoid; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; margin-top: 0.3em; }
table, li { break-inside: avoid; page-break-inside: avoid; }
ul { padding-left: 1.2em; }
li { font-size: 0.9em; }
@media print { body { margin: 0; max-width: none; font-size: 10pt; } h2 { break-after: avoid; } }
";

/// The page of `report` with `figures` between its tables and its notes.
pub fn render_html(report: &Report, figures: &[Figure<'_>]) -> String {
    let mut page =
        String::from("<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    page.push_str(
        "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; style-src 'unsafe-inline'\">\n",
    );
    page.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    page.push_str(&format!("<title>{}</title>\n", escape(&report.title)));
    page.push_str(&format!("<style>\n{STYLE}</style>\n</head>\n<body>\n"));
    page.push_str(&format!("<h1>{}</h1>\n", escape(&report.title)));
    page.push_str(&markdown_to_html(&markdown_tables(report)));
    if !figures.is_empty() {
        page.push_str("<h2>Figures</h2>\n");
    }
    for figure in figures {
        let data = base64::engine::general_purpose::STANDARD.encode(figure.png);
        page.push_str(&format!(
            "<figure><img src=\"data:image/png;base64,{data}\" alt=\"{caption}\"><figcaption>{caption}</figcaption></figure>\n",
            caption = escape(figure.caption)
        ));
    }
    page.push_str(&markdown_to_html(&markdown_notes(report)));
    page.push_str(&format!(
        "<p style=\"color:#888;font-size:0.8em\">skelfuse {}; input {}</p>\n</body>\n</html>\n",
        escape(&report.skelfuse_version),
        escape(&report.input)
    ));
    page
}

/// Writes the page atomically.
pub fn write_report_html(
    path: &Path,
    report: &Report,
    figures: &[Figure<'_>],
) -> Result<(), WriteError> {
    let page = render_html(report, figures);
    write_atomically(path, |out| out.write_all(page.as_bytes()))
}

/// GitHub-flavoured tables on; raw HTML turned into text.
fn markdown_to_html(markdown: &str) -> String {
    let events = Parser::new_ext(markdown, Options::ENABLE_TABLES).map(|event| match event {
        Event::Html(raw) | Event::InlineHtml(raw) => Event::Text(raw),
        other => other,
    });
    let mut out = String::new();
    html::push_html(&mut out, events);
    out
}

fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    // Writing into a String cannot fail.
    let _ = pulldown_cmark_escape::escape_html(&mut out, text);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::session::Note;
    use skelfuse_core::eval::angles::ColumnScore;

    fn report() -> Report {
        let mut report = Report::new("walk <b>1</b> & co");
        report.add_method(
            "fused",
            vec![ColumnScore {
                column: "right_knee_flexion_deg".into(),
                samples: 10,
                rmse_deg: 1.234,
                pearson_c: 0.9876,
                mean_offset_deg: 0.5,
                rmse_after_offset_deg: 1.0,
                limits_of_agreement_deg: (-1.0, 2.0),
                lag_s: 0.0,
            }],
        );
        report.notes.push(Note {
            heading: "Synchronisation".into(),
            lines: vec!["a note with <script>alert(1)</script> in it".into()],
        });
        report
    }

    #[test]
    fn tables_figures_then_notes_with_nothing_to_fetch_and_no_markup_from_the_text() {
        let png = [0x89, b'P', b'N', b'G', 1, 2, 3];
        let page = render_html(
            &report(),
            &[Figure {
                caption: "Figure 2: angles",
                png: &png,
            }],
        );
        // Table 1's row, as report.md has it, as an HTML table.
        let row = page.find(">Right knee flexion</td>").expect("Table 1 row");
        let line = page[row..].lines().next().unwrap_or_default();
        assert!(
            line.contains(">1.23</td>") && line.contains(">0.988</td>"),
            "{line}"
        );
        assert!(page.contains(">fused RMSE (°)</th>"));
        // The figure's bytes, base64 (of 89 50 4E 47 01 02 03).
        let figure = page
            .find("data:image/png;base64,iVBORwECAw==")
            .expect("embedded");
        let notes = page.find("Synchronisation").expect("notes");
        assert!(row < figure && figure < notes);
        // The title's and the note's markup are text, not elements.
        assert!(!page.contains("<script>") && !page.contains("<b>1</b>"));
        assert!(
            page.contains("&lt;script&gt;") && page.contains("walk &lt;b&gt;1&lt;/b&gt; &amp; co")
        );
        // Nothing it refers to is outside it.
        for attribute in ["src=\"http", "href=", "src=\"/", "url("] {
            assert!(!page.contains(attribute), "{attribute}");
        }
        assert!(page.contains("default-src 'none'"));
    }
}
