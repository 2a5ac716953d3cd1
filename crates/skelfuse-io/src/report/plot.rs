//! Joint angles over time as a figure, the paper's Figure 2: one panel per
//! angle (both knees, both elbows by default), each with several named
//! series (fused, Kinect, reference) in distinct colours, a legend, and
//! axes labelled with units. PNG and SVG, both written atomically.
//!
//! The text font (DejaVu Sans, `assets/fonts`, Bitstream Vera licence) is
//! compiled in, so figures have their labels on machines without fonts.
//! A PNG is rendered into memory first (so callers and tests can look at
//! the pixels), then encoded by plotters through a scratch file, whose bytes
//! are written to the target atomically.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::atomic::{write_atomically, WriteError};
use crate::session::REFERENCE_COLUMNS;
use skelfuse_core::eval::angles::AngleSeries;

pub(super) const FONT: &str = "sans-serif";
static DEJAVU_SANS: &[u8] = include_bytes!("../../../../assets/fonts/DejaVuSans.ttf");

/// Tableau's ten colours, distinct from one another on white.
pub(super) const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// One named curve; NaN values are gaps (the line breaks there).
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry of the curve (e.g. `fused`, `Kinect`, `reference`).
    pub name: String,
    /// Sample times, s (the same clock for every curve of a figure).
    pub time_s: Vec<f64>,
    /// Values at `time_s`, degrees; NaN is a gap.
    pub values_deg: Vec<f64>,
}

/// One panel: a title (the joint angle) and its curves. A curve keeps its
/// colour by its position in `series`, so give every panel the same order.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title of the panel, the joint angle it shows.
    pub title: String,
    /// The curves, drawn in palette order.
    pub series: Vec<Series>,
}

/// Size and title of a figure.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotOptions {
    /// Figure width, pixels (100 to 16384).
    pub width: u32,
    /// Figure height, pixels (100 to 16384).
    pub height: u32,
    /// Drawn above the panels when present.
    pub title: Option<String>,
    /// Events drawn as vertical lines, one colour and legend entry per
    /// label.
    pub markers: Vec<Marker>,
}

/// An event on the figure: a vertical line at its time.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Time of the event, s, on the same clock as the curves.
    pub time_s: f64,
    /// Its kind (`initial_contact`, `landing`, ...): the legend's entry.
    pub label: String,
    /// The title of the panel it belongs to; `None`: every panel.
    pub panel: Option<String>,
}

impl Default for PlotOptions {
    fn default() -> Self {
        PlotOptions {
            width: 1600,
            height: 1000,
            title: None,
            markers: Vec::new(),
        }
    }
}

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The embedded DejaVu Sans font could not be loaded.
    #[error("the embedded font could not be loaded")]
    Font,
    /// The figure's width or height is outside 100 to 16384 pixels.
    #[error("a figure of {width}×{height} pixels is too small or too large")]
    Size {
        /// The width asked for, pixels.
        width: u32,
        /// The height asked for, pixels.
        height: u32,
    },
    /// The plotting backend failed while drawing; the message is its error.
    #[error("drawing the figure: {0}")]
    Draw(String),
    /// The PNG could not be encoded through the scratch file.
    #[error("{}: encoding the PNG: {message}", .path.display())]
    Encode {
        /// The PNG being written.
        path: PathBuf,
        /// The encoder's error.
        message: String,
    },
    /// The figure could not be written atomically to its target.
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// The Figure 2 panels: the four flexion angles, one curve per source that
/// has the column, in the order of `sources` (e.g. fused, Kinect,
/// reference).
pub fn flexion_panels(sources: &[(&str, &AngleSeries)]) -> Vec<Panel> {
    panels_for(&REFERENCE_COLUMNS, sources)
}

/// One panel per column, titled with the column's name.
pub fn panels_for<S: AsRef<str>>(columns: &[S], sources: &[(&str, &AngleSeries)]) -> Vec<Panel> {
    columns
        .iter()
        .map(|column| {
            let column = column.as_ref();
            Panel {
                title: panel_title(column),
                series: sources
                    .iter()
                    .filter_map(|(name, s)| {
                        s.column(column).map(|values| Series {
                            name: name.to_string(),
                            time_s: s.time_s.clone(),
                            values_deg: values.to_vec(),
                        })
                    })
                    .collect(),
            }
        })
        .collect()
}

/// `right_knee_flexion_deg` → `right knee flexion`: the figures' panel
/// titles (angles.png, bland_altman.png).
pub fn panel_title(column: &str) -> String {
    column
        .strip_suffix("_deg")
        .unwrap_or(column)
        .replace('_', " ")
}

/// Renders the figure into an RGB buffer, `3 × width × height` bytes, rows
/// top to bottom.
pub fn render_rgb(panels: &[Panel], options: &PlotOptions) -> Result<Vec<u8>, PlotError> {
    check_size(options)?;
    register_font()?;
    let (w, h) = (options.width, options.height);
    let mut buffer = vec![255u8; 3 * w as usize * h as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        draw_figure(&root, panels, options)?;
        root.present().map_err(draw_error)?;
    }
    Ok(buffer)
}

/// Renders a figure of panels into an RGB buffer (`3 × width × height`
/// bytes, rows top to bottom): white, `title` on top, the rest split into
/// a grid of up to `max_cols` columns, `draw` called once per panel and
/// its cell.
pub(super) fn render_panel_grid<P>(
    title: &str,
    (width, height): (u32, u32),
    panels: &[P],
    max_cols: usize,
    mut draw: impl FnMut(&DrawingArea<BitMapBackend<'_>, Shift>, &P) -> Result<(), PlotError>,
) -> Result<Vec<u8>, PlotError> {
    check_pixels(width, height)?;
    register_font()?;
    let mut buffer = vec![255u8; 3 * width as usize * height as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let area = root.titled(title, (FONT, 28)).map_err(draw_error)?;
        let cols = panels.len().clamp(1, max_cols);
        let rows = panels.len().div_ceil(cols).max(1);
        for (panel, cell) in panels.iter().zip(area.split_evenly((rows, cols))) {
            draw(&cell, panel)?;
        }
        root.present().map_err(draw_error)?;
    }
    Ok(buffer)
}

/// Writes the figure as a PNG; returns its bytes.
pub fn plot_angles_png(
    path: &Path,
    panels: &[Panel],
    options: &PlotOptions,
) -> Result<Vec<u8>, PlotError> {
    let rgb = render_rgb(panels, options)?;
    write_png(path, &rgb, (options.width, options.height))
}

/// Encodes an RGB buffer (`3 × width × height` bytes) as `path`'s PNG,
/// written atomically: every figure's last step. Returns the PNG's bytes
/// (report.html embeds them without reading the file back).
pub(super) fn write_png(path: &Path, rgb: &[u8], size: (u32, u32)) -> Result<Vec<u8>, PlotError> {
    let png = encode_png(path, rgb, size)?;
    write_atomically(path, |out| out.write_all(&png))?;
    Ok(png)
}

/// Writes the figure as an SVG (text as text: the viewer's sans-serif font
/// shows it).
pub fn plot_angles_svg(
    path: &Path,
    panels: &[Panel],
    options: &PlotOptions,
) -> Result<(), PlotError> {
    check_size(options)?;
    register_font()?;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (options.width, options.height)).into_drawing_area();
        draw_figure(&root, panels, options)?;
        root.present().map_err(draw_error)?;
    }
    write_atomically(path, |out| out.write_all(svg.as_bytes()))?;
    Ok(())
}

fn check_size(options: &PlotOptions) -> Result<(), PlotError> {
    check_pixels(options.width, options.height)
}

pub(super) fn check_pixels(width: u32, height: u32) -> Result<(), PlotError> {
    let ok = |v: u32| (100..=16384).contains(&v);
    if ok(width) && ok(height) {
        Ok(())
    } else {
        Err(PlotError::Size { width, height })
    }
}

pub(super) fn register_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, DEJAVU_SANS).is_ok()
    });
    ok.then_some(()).ok_or(PlotError::Font)
}

/// plotters encodes PNG only into a file named *.png; its bytes are then
/// copied, so the target still appears atomically.
pub(super) fn encode_png(
    target: &Path,
    rgb: &[u8],
    (w, h): (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    let fail = |message: String| PlotError::Encode {
        path: target.to_path_buf(),
        message,
    };
    let scratch = tempfile::tempdir().map_err(|e| fail(e.to_string()))?;
    let file = scratch.path().join("figure.png");
    {
        let mut backend = BitMapBackend::new(&file, (w, h));
        backend
            .blit_bitmap((0, 0), (w, h), rgb)
            .map_err(|e| fail(e.to_string()))?;
        backend.present().map_err(|e| fail(e.to_string()))?;
    }
    std::fs::read(&file).map_err(|e| fail(e.to_string()))
}

pub(super) fn draw_error<E: std::error::Error>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel],
    options: &PlotOptions,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(draw_error)?;
    let area = match &options.title {
        Some(title) => root.titled(title, (FONT, 28)).map_err(draw_error)?,
        None => root.clone(),
    };
    let cols = panels.len().clamp(1, 2);
    let rows = panels.len().div_ceil(cols).max(1);
    // Marker colours follow the curves' from the palette's other end, so
    // one kind has one colour in every panel.
    let mut labels: Vec<&str> = Vec::new();
    for m in &options.markers {
        if !labels.contains(&m.label.as_str()) {
            labels.push(&m.label);
        }
    }
    for (panel, cell) in panels.iter().zip(area.split_evenly((rows, cols))) {
        draw_panel(&cell, panel, &options.markers, &labels)?;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    markers: &[Marker],
    labels: &[&str],
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let (x_range, y_range) = ranges(panel);
    let mut chart = panel_chart(
        area,
        &panel.title,
        (x_range.clone(), y_range.clone()),
        ("time (s)", "angle (°)"),
    )?;
    let mut labelled = false;
    for (i, series) in panel.series.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let style = ShapeStyle::from(&colour).stroke_width(2);
        for (k, run) in runs(series).into_iter().enumerate() {
            let drawn = chart
                .draw_series(LineSeries::new(run, style))
                .map_err(draw_error)?;
            if k == 0 {
                labelled = true;
                drawn
                    .label(&series.name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            }
        }
    }
    for (k, label) in labels.iter().enumerate() {
        let colour = PALETTE[(PALETTE.len() - 1 - k % PALETTE.len()) % PALETTE.len()];
        let style = ShapeStyle::from(&colour).stroke_width(1);
        let lines: Vec<Vec<(f64, f64)>> = markers
            .iter()
            .filter(|m| m.label == *label && m.time_s.is_finite())
            .filter(|m| m.panel.as_ref().is_none_or(|p| *p == panel.title))
            .filter(|m| x_range.contains(&m.time_s))
            .map(|m| vec![(m.time_s, y_range.start), (m.time_s, y_range.end)])
            .collect();
        if lines.is_empty() {
            continue;
        }
        let drawn = chart
            .draw_series(lines.into_iter().map(|l| PathElement::new(l, style)))
            .map_err(draw_error)?;
        labelled = true;
        drawn
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x + 10, y - 6), (x + 10, y + 6)], style));
    }
    if labelled {
        draw_legend(&mut chart)?;
    }
    Ok(())
}

/// A panel's chart with the figures' one look: its title, both axes
/// described with their units, a light grid.
pub(super) fn panel_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    (x_range, y_range): (Range<f64>, Range<f64>),
    (x_desc, y_desc): (&str, &str),
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>, PlotError>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(x_range, y_range)
        .map_err(draw_error)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(draw_error)?;
    Ok(chart)
}

/// The series' legend, upper right, over a veil.
pub(super) fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .label_font((FONT, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(200, 200, 200))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(draw_error)
}

/// The unbroken stretches of a curve, split at gaps.
fn runs(series: &Series) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut current = Vec::new();
    for (&t, &v) in series.time_s.iter().zip(&series.values_deg) {
        if t.is_finite() && v.is_finite() {
            current.push((t, v));
        } else if !current.is_empty() {
            runs.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// Axis ranges covering every finite point, the angle axis padded by 5 %.
fn ranges(panel: &Panel) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let points = panel.series.iter().flat_map(|s| {
        s.time_s
            .iter()
            .zip(&s.values_deg)
            .filter(|(t, v)| t.is_finite() && v.is_finite())
    });
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (&t, &v) in points {
        (x0, x1, y0, y1) = (x0.min(t), x1.max(t), y0.min(v), y1.max(v));
    }
    if x0 > x1 {
        return (0.0..1.0, 0.0..1.0);
    }
    let widen = |lo: f64, hi: f64, pad: f64| {
        if hi - lo > 1e-9 {
            (lo - pad * (hi - lo), hi + pad * (hi - lo))
        } else {
            (lo - 1.0, hi + 1.0)
        }
    };
    let (x0, x1) = widen(x0, x1, 0.0);
    let (y0, y1) = widen(y0, y1, 0.05);
    (x0..x1, y0..y1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    fn panels() -> Vec<Panel> {
        let t: Vec<f64> = (0..500).map(|i| i as f64 * 0.02).collect();
        let wave = |phase: f64, gap: bool| -> Vec<f64> {
            t.iter()
                .enumerate()
                .map(|(i, t)| {
                    if gap && (200..230).contains(&i) {
                        f64::NAN
                    } else {
                        40.0 + 30.0 * (t + phase).sin()
                    }
                })
                .collect()
        };
        let fused = AngleSeries {
            time_s: t.clone(),
            columns: REFERENCE_COLUMNS
                .iter()
                .map(|c| (c.to_string(), wave(0.1, false)))
                .collect(),
        };
        let reference = AngleSeries {
            time_s: t.clone(),
            columns: REFERENCE_COLUMNS
                .iter()
                .map(|c| (c.to_string(), wave(0.0, true)))
                .collect(),
        };
        flexion_panels(&[("fused", &fused), ("reference", &reference)])
    }

    fn small() -> PlotOptions {
        PlotOptions {
            width: 800,
            height: 500,
            title: Some("kick".into()),
            markers: Vec::new(),
        }
    }

    #[test]
    fn four_panels_with_one_curve_per_source() {
        let p = panels();
        assert_eq!(p.len(), 4);
        assert_eq!(p[0].title, "right knee flexion");
        assert_eq!(p[3].series.len(), 2);
        assert_eq!(runs(&p[0].series[1]).len(), 2);
    }

    #[test]
    fn the_render_has_curves_in_their_colours_and_antialiased_text() {
        let rgb = render_rgb(&panels(), &small()).unwrap();
        assert_eq!(rgb.len(), 3 * 800 * 500);
        let pixels: Vec<[u8; 3]> = rgb.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
        let count = |c: RGBColor| pixels.iter().filter(|p| **p == [c.0, c.1, c.2]).count();
        assert!(count(PALETTE[0]) > 1000, "fused curve");
        assert!(count(PALETTE[1]) > 1000, "reference curve");
        let white = pixels.iter().filter(|p| **p == [255, 255, 255]).count();
        assert!(white < pixels.len() * 95 / 100);
        // Glyph edges blend into the background: many distinct greys.
        let distinct: HashSet<[u8; 3]> = pixels.iter().copied().collect();
        assert!(distinct.len() > 50, "{} colours", distinct.len());
    }

    #[test]
    fn markers_are_drawn_in_their_own_colour_on_their_panel_only() {
        let count = |options: &PlotOptions, c: RGBColor| {
            let rgb = render_rgb(&panels(), options).unwrap();
            rgb.chunks_exact(3)
                .filter(|p| *p == [c.0, c.1, c.2])
                .count()
        };
        let colour = PALETTE[PALETTE.len() - 1];
        let marked = |panel: Option<&str>| PlotOptions {
            markers: (1..9)
                .map(|k| Marker {
                    time_s: k as f64,
                    label: "initial_contact".into(),
                    panel: panel.map(String::from),
                })
                .collect(),
            ..small()
        };
        assert_eq!(count(&small(), colour), 0);
        let one = count(&marked(Some("right knee flexion")), colour);
        let all = count(&marked(None), colour);
        assert!(one > 300, "{one} marker pixels");
        assert!(all > 3 * one, "{all} vs {one}: every panel");
    }

    #[test]
    fn png_is_written_with_the_right_size() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("figure.png");
        plot_angles_png(&path, &panels(), &small()).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
        assert_eq!((be(&bytes[16..20]), be(&bytes[20..24])), (800, 500));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn svg_is_written_with_labels_as_text() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("figure.svg");
        plot_angles_svg(&path, &panels(), &small()).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..50]);
        for text in [
            "time (s)",
            "angle (°)",
            "left elbow flexion",
            "fused",
            "reference",
        ] {
            assert!(svg.contains(text), "{text}");
        }
    }

    #[test]
    fn empty_panels_and_bad_sizes() {
        let empty = [Panel {
            title: "nothing".into(),
            series: vec![],
        }];
        assert!(render_rgb(&empty, &small()).is_ok());
        let tiny = PlotOptions {
            width: 10,
            ..small()
        };
        assert!(matches!(
            render_rgb(&empty, &tiny),
            Err(PlotError::Size { width: 10, .. })
        ));
    }
}
