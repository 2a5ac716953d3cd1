//! Whole skeletons at chosen instants, the paper's Figure 3: per instant,
//! the fused skeleton beside the Kinect's, drawn at one scale from one
//! oblique viewpoint, with the instant's angles printed under them (the
//! reference's where the session has one). PNG, written atomically, with
//! the Figure 2 module's font and colours.
//!
//! The view is turned [`VIEW_TURN_DEG`] about the vertical from the
//! camera's own: straight from the camera a knee or elbow that bends
//! toward it hides its flexion, and from the side one leg hides the other.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::report::plot::{draw_error, render_panel_grid, write_png, PlotError, FONT, PALETTE};
use skelfuse_core::skeleton::{Joint, Pose, JOINT_TREE};

/// How far the drawing's viewpoint is turned from the camera's, degrees.
pub const VIEW_TURN_DEG: f64 = 35.0;

/// One angle at the instant, by each source.
#[derive(Debug, Clone, PartialEq)]
pub struct InstantAngle {
    /// E.g. "right knee flexion".
    pub label: String,
    /// The gold standard's, where the session has one.
    pub reference_deg: Option<f64>,
    /// NaN when unknown.
    pub fused_deg: f64,
    /// NaN when unknown.
    pub kinect_deg: f64,
}

/// One instant of the figure.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonPanel {
    /// The instant and why it is shown.
    pub title: String,
    /// The fused skeleton (drawn left).
    pub fused: Pose,
    /// The camera's (drawn right).
    pub kinect: Pose,
    /// The angles printed under the skeletons.
    pub angles: Vec<InstantAngle>,
}

/// The fused skeleton's colour (the first of Figure 2's series).
const FUSED: RGBColor = PALETTE[0];
/// The Kinect's (the second).
const KINECT: RGBColor = PALETTE[1];

/// Renders the figure into an RGB buffer (`3 × width × height` bytes):
/// the panels in a grid of up to three columns.
pub fn render_rgb(
    panels: &[SkeletonPanel],
    title: &str,
    size: (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    let scale = common_scale(panels);
    render_panel_grid(title, size, panels, 3, |cell, panel| {
        draw_panel(cell, panel, scale)
    })
}

/// Writes the figure as a PNG; returns its bytes.
pub fn plot_skeletons_png(
    path: &Path,
    panels: &[SkeletonPanel],
    title: &str,
    size: (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    let rgb = render_rgb(panels, title, size)?;
    write_png(path, &rgb, size)
}

/// The drawing's coordinates of a camera-frame point: horizontal (to the
/// right as the camera sees it, turned) and up, metres.
pub fn project(p: &nalgebra::Vector3<f64>) -> (f64, f64) {
    let (s, c) = VIEW_TURN_DEG.to_radians().sin_cos();
    // The camera frame's x points to the camera's left, z away from it.
    (-p.x * c + p.z * s, p.y)
}

/// The vertical extent every skeleton of the figure fits in, metres (so
/// all are drawn at one scale and heights compare across panels).
fn common_scale(panels: &[SkeletonPanel]) -> f64 {
    let extent = |pose: &Pose| {
        let ys = pose.joints.iter().flatten().map(|p| project(p).1);
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        });
        (hi - lo).is_finite().then_some(hi - lo)
    };
    panels
        .iter()
        .flat_map(|p| [extent(&p.fused), extent(&p.kinect)])
        .flatten()
        .fold(1.0, f64::max)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &SkeletonPanel,
    extent_m: f64,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let (w, h) = area.dim_in_pixel();
    let text_rows = panel.angles.len() as i32 + 1;
    let line = 20;
    let title_h = 30;
    let figure_h = (h as i32 - title_h - line * text_rows - 10).max(40);
    area.draw(&Text::new(
        panel.title.clone(),
        (10, 8),
        (FONT, 18).into_font().color(&BLACK),
    ))
    .map_err(draw_error)?;
    let px_per_m = f64::from(figure_h) / (extent_m * 1.1);
    // The two skeletons share a vertical position: the lower joint of
    // either sits near the bottom, so a floating or sunken one shows.
    let lowest = [&panel.fused, &panel.kinect]
        .iter()
        .flat_map(|p| p.joints.iter().flatten())
        .map(|p| project(p).1)
        .fold(f64::INFINITY, f64::min);
    let lowest = if lowest.is_finite() { lowest } else { 0.0 };
    let base_y = title_h + figure_h - (0.05 * f64::from(figure_h)) as i32;
    for (pose, colour, centre_x, name) in [
        (&panel.fused, FUSED, w as i32 / 4, "fused"),
        (&panel.kinect, KINECT, 3 * w as i32 / 4, "Kinect"),
    ] {
        let Some(torso) = pose.position(Joint::Torso) else {
            continue;
        };
        let torso_h = project(&torso).0;
        let to_px = |p: &nalgebra::Vector3<f64>| {
            let (x, y) = project(p);
            (
                centre_x + ((x - torso_h) * px_per_m) as i32,
                base_y - ((y - lowest) * px_per_m) as i32,
            )
        };
        let style = ShapeStyle::from(&colour).stroke_width(4);
        for (joint, parent) in JOINT_TREE {
            let (Some(a), Some(b)) = (pose.position(joint), parent.and_then(|p| pose.position(p)))
            else {
                continue;
            };
            area.draw(&PathElement::new(vec![to_px(&a), to_px(&b)], style))
                .map_err(draw_error)?;
        }
        for p in pose.joints.iter().flatten() {
            area.draw(&Circle::new(to_px(p), 4, colour.filled()))
                .map_err(draw_error)?;
        }
        area.draw(&Text::new(
            name,
            (centre_x - 20, title_h + 4),
            (FONT, 16).into_font().color(&colour),
        ))
        .map_err(draw_error)?;
    }
    let header = "angle: reference / fused / Kinect (°)";
    let top = title_h + figure_h + 4;
    area.draw(&Text::new(
        header,
        (10, top),
        (FONT, 15).into_font().color(&BLACK.mix(0.7)),
    ))
    .map_err(draw_error)?;
    for (k, a) in panel.angles.iter().enumerate() {
        let row = format!(
            "{}: {} / {} / {}",
            a.label,
            degrees(a.reference_deg.unwrap_or(f64::NAN)),
            degrees(a.fused_deg),
            degrees(a.kinect_deg)
        );
        area.draw(&Text::new(
            row,
            (10, top + line * (k as i32 + 1)),
            (FONT, 15).into_font().color(&BLACK),
        ))
        .map_err(draw_error)?;
    }
    Ok(())
}

fn degrees(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.1}")
    } else {
        "–".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// A standing figure 1.7 m tall, at `x` metres across the camera's
    /// view and 2.5 m from it.
    fn standing(x: f64) -> Pose {
        let mut joints = [None; Joint::COUNT];
        for (joint, (dx, y)) in [
            (Joint::Head, (0.0, 0.75)),
            (Joint::Neck, (0.0, 0.55)),
            (Joint::Torso, (0.0, 0.3)),
            (Joint::RightShoulder, (0.2, 0.55)),
            (Joint::RightElbow, (0.25, 0.3)),
            (Joint::RightHand, (0.25, 0.05)),
            (Joint::LeftShoulder, (-0.2, 0.55)),
            (Joint::LeftElbow, (-0.25, 0.3)),
            (Joint::LeftHand, (-0.25, 0.05)),
            (Joint::RightHip, (0.1, 0.0)),
            (Joint::RightKnee, (0.1, -0.45)),
            (Joint::RightFoot, (0.1, -0.9)),
            (Joint::LeftHip, (-0.1, 0.0)),
            (Joint::LeftKnee, (-0.1, -0.45)),
            (Joint::LeftFoot, (-0.1, -0.9)),
        ] {
            joints[joint.index()] = Some(Vector3::new(x + dx, y, 2.5));
        }
        Pose { joints }
    }

    fn count(rgb: &[u8], colour: RGBColor) -> usize {
        rgb.chunks(3)
            .filter(|p| (p[0], p[1], p[2]) == (colour.0, colour.1, colour.2))
            .count()
    }

    #[test]
    fn the_view_is_the_camera_s_turned_about_the_vertical() {
        let torso = project(&Vector3::new(0.0, 0.3, 2.5));
        // The subject's right (camera +x, facing the camera) is drawn on
        // the left, as the camera sees it.
        let right_hand = project(&Vector3::new(0.25, 0.05, 2.5));
        assert!(right_hand.0 < torso.0);
        assert_eq!(right_hand.1, 0.05);
        // A foot swung 0.4 m toward the camera (a bent knee) moves in the
        // drawing by 0.4 sin(35°), where straight on it would not move.
        let swung = project(&Vector3::new(0.0, 0.3, 2.1));
        let moved = (swung.0 - torso.0).abs();
        assert!((moved - 0.4 * VIEW_TURN_DEG.to_radians().sin()).abs() < 1e-12);
        assert_eq!(swung.1, torso.1);
    }

    #[test]
    fn each_skeleton_in_its_colour_one_panel_per_instant() {
        let panel = |kinect: Pose| SkeletonPanel {
            title: "t = 1.00 s".into(),
            fused: standing(0.0),
            kinect,
            angles: vec![InstantAngle {
                label: "right knee flexion".into(),
                reference_deg: Some(10.0),
                fused_deg: 11.0,
                kinect_deg: f64::NAN,
            }],
        };
        let one = render_rgb(&[panel(standing(0.4))], "figure", (600, 500)).unwrap();
        assert!(count(&one, FUSED) > 500, "{}", count(&one, FUSED));
        assert!(count(&one, KINECT) > 500);
        // A Kinect skeleton with no torso is not drawn (nothing to centre on).
        let mut lost = standing(0.0);
        lost.joints[Joint::Torso.index()] = None;
        let without = render_rgb(&[panel(lost)], "figure", (600, 500)).unwrap();
        // Only its label is left in the Kinect colour.
        assert!(count(&without, KINECT) < count(&one, KINECT) / 5);
        let six = render_rgb(&vec![panel(standing(0.0)); 6], "figure", (1500, 1000)).unwrap();
        assert!(count(&six, FUSED) > 5 * count(&one, FUSED) / 2);
        assert!(render_rgb(&[], "figure", (20, 20)).is_err());
    }
}
