//! The Bland–Altman figure (Bland & Altman, Lancet 1986): per joint angle,
//! each method's difference from the reference against the mean of the
//! two, with its mean offset (bias) and 95 % limits of agreement as
//! horizontal lines: how clinicians read agreement with a gold standard
//! (whether the error grows with the angle, how wide it is). The limits are
//! the ones the report gives ([`skelfuse_core::eval::angles::ColumnScore`]). PNG,
//! written atomically, with the Figure 2 module's font and colours.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::report::plot::{
    draw_error, draw_legend, panel_chart, render_panel_grid, write_png, PlotError, PALETTE,
};

/// One method's agreement on one angle.
#[derive(Debug, Clone, PartialEq)]
pub struct Agreement {
    /// Name of the method (e.g. `fused`, `Kinect`), as the legend shows it.
    pub method: String,
    /// (estimate, reference) pairs, degrees.
    pub pairs: Vec<(f64, f64)>,
    /// Mean difference (estimate − reference), degrees: the bias line.
    pub bias_deg: f64,
    /// 95 % limits of agreement (lower, upper), degrees.
    pub limits_deg: (f64, f64),
}

/// One panel: an angle and each method's agreement (colours by position).
#[derive(Debug, Clone, PartialEq)]
pub struct AgreementPanel {
    /// Title of the panel, the joint angle it shows.
    pub title: String,
    /// Each method's agreement, coloured by position in the palette.
    pub methods: Vec<Agreement>,
}

/// At most this many points per method and panel: a session has thousands
/// of instants, and evenly thinned they show the same cloud.
pub const MAX_POINTS: usize = 1500;

/// The points drawn: (mean, difference) of evenly spaced pairs.
pub fn points(pairs: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let step = pairs.len().div_ceil(MAX_POINTS).max(1);
    pairs
        .iter()
        .step_by(step)
        .filter(|(e, r)| e.is_finite() && r.is_finite())
        .map(|(e, r)| (0.5 * (e + r), e - r))
        .collect()
}

/// Renders the figure into an RGB buffer (`3 × width × height` bytes).
pub fn render_rgb(
    panels: &[AgreementPanel],
    title: &str,
    size: (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    render_panel_grid(title, size, panels, 2, |cell, panel| {
        draw_panel(cell, panel)
    })
}

/// Writes the figure as a PNG; returns its bytes.
pub fn plot_bland_altman_png(
    path: &Path,
    panels: &[AgreementPanel],
    title: &str,
    size: (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    let rgb = render_rgb(panels, title, size)?;
    write_png(path, &rgb, size)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &AgreementPanel,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let clouds: Vec<Vec<(f64, f64)>> = panel.methods.iter().map(|m| points(&m.pairs)).collect();
    let (x_range, y_range) = ranges(&clouds, &panel.methods);
    let mut chart = panel_chart(
        area,
        &panel.title,
        (x_range.clone(), y_range),
        (
            "mean of estimate and reference (°)",
            "estimate − reference (°)",
        ),
    )?;
    // The first method's cloud last, on top: the Kinect's spreads widely
    // and would hide the fused one.
    for (k, cloud) in clouds.iter().enumerate().rev() {
        let colour = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(
                cloud
                    .iter()
                    .map(|&p| Circle::new(p, 2, colour.mix(0.35).filled())),
            )
            .map_err(draw_error)?;
    }
    for (k, method) in panel.methods.iter().enumerate() {
        let colour = PALETTE[k % PALETTE.len()];
        let line = |y: f64, width: u32| {
            PathElement::new(
                vec![(x_range.start, y), (x_range.end, y)],
                ShapeStyle::from(&colour).stroke_width(width),
            )
        };
        let (low, high) = method.limits_deg;
        let lines = [method.bias_deg, low, high]
            .into_iter()
            .filter(|v| v.is_finite());
        let style = ShapeStyle::from(&colour).stroke_width(2);
        chart
            .draw_series(lines.zip([3, 1, 1]).map(|(y, w)| line(y, w)))
            .map_err(draw_error)?
            .label(format!(
                "{}: bias {:.2}°, limits {:.2} to {:.2}°",
                method.method, method.bias_deg, low, high
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    draw_legend(&mut chart)?;
    Ok(())
}

/// Ranges covering every point and line, the difference axis padded and
/// symmetric about zero (so a bias shows as an offset from the middle).
fn ranges(
    clouds: &[Vec<(f64, f64)>],
    methods: &[Agreement],
) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut reach: f64 = 1.0;
    for cloud in clouds {
        for &(m, d) in cloud {
            (x0, x1) = (x0.min(m), x1.max(m));
            reach = reach.max(d.abs());
        }
    }
    for m in methods {
        for v in [m.bias_deg, m.limits_deg.0, m.limits_deg.1] {
            if v.is_finite() {
                reach = reach.max(v.abs());
            }
        }
    }
    if x0 > x1 {
        (x0, x1) = (0.0, 1.0);
    }
    let pad = (x1 - x0).max(1.0) * 0.03;
    (x0 - pad..x1 + pad, -1.1 * reach..1.1 * reach)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn points_are_means_and_differences_thinned_to_the_cap() {
        let pairs: Vec<(f64, f64)> = (0..4000)
            .map(|i| (f64::from(i) + 2.0, f64::from(i)))
            .collect();
        let p = points(&pairs);
        assert!(
            p.len() <= MAX_POINTS && p.len() >= MAX_POINTS / 2,
            "{}",
            p.len()
        );
        assert_relative_eq!(p[1].0, 3.0 + 1.0, epsilon = 1e-12); // pair 3: (5, 3)
        assert!(p.iter().all(|&(_, d)| d == 2.0));
        assert_eq!(points(&[(1.0, f64::NAN)]), vec![]);
    }

    #[test]
    fn the_figure_has_each_methods_colour_and_is_written_as_png() {
        let panel = |title: &str| AgreementPanel {
            title: title.into(),
            methods: vec![
                Agreement {
                    method: "fused".into(),
                    pairs: (0..500)
                        .map(|i| (f64::from(i % 90) + 1.0, f64::from(i % 90)))
                        .collect(),
                    bias_deg: 1.0,
                    limits_deg: (0.5, 1.5),
                },
                Agreement {
                    method: "Kinect".into(),
                    pairs: (0..500)
                        .map(|i| (f64::from(i % 90) - 8.0, f64::from(i % 90)))
                        .collect(),
                    bias_deg: -8.0,
                    limits_deg: (-20.0, 4.0),
                },
            ],
        };
        let panels = [panel("right knee flexion"), panel("left knee flexion")];
        let (w, h) = (800, 500);
        let rgb = render_rgb(&panels, "t", (w, h)).expect("render");
        assert_eq!(rgb.len(), 3 * 800 * 500);
        let has = |c: RGBColor| rgb.chunks(3).any(|p| p == [c.0, c.1, c.2]);
        assert!(
            has(PALETTE[0]) && has(PALETTE[1]),
            "both methods' lines drawn"
        );
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("bland_altman.png");
        plot_bland_altman_png(&path, &panels, "t", (w, h)).expect("png");
        let bytes = std::fs::read(&path).expect("read");
        assert_eq!(&bytes[1..4], b"PNG");
        assert!(matches!(
            render_rgb(&panels, "t", (10, 10)),
            Err(PlotError::Size { .. })
        ));
    }
}
