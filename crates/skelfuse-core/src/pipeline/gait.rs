//! Gait of a fused session, per leg: the shank sensor's foot contacts
//! ([`crate::events::contacts`]) within the motion after the jumps, the strides
//! between them with the fused knee flexion's range, a summary, and the
//! events as rows for events.csv. Everything it needs is in the session and
//! the fusion's output (orientations, skeleton, angles).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::{event_row, EventRow, FuseOutput};
use crate::events::contacts::{
    ankle_vertical_acceleration, contact_search, ContactSearch, ContactSettings,
};
use crate::events::gait::{gait_summary, strides, GaitEvent, GaitKind, GaitSummary, Stride};
use crate::events::kicks::{ball_contacts, KickSettings};
use crate::events::{Event, EventKind};
use crate::session::Session;
use crate::skeleton::{Joint, Segment};

/// A stride longer than this is a pause, not a stride, s.
const MAX_STRIDE_S: f64 = 2.5;

/// The gait of one leg.
#[derive(Debug, Clone, PartialEq)]
pub struct LegGait {
    /// `right` or `left`.
    pub leg: &'static str,
    /// The shank sensor's name.
    pub sensor: String,
    /// IC and TO in time order, within the motion.
    pub events: Vec<GaitEvent>,
    /// The strides between consecutive initial contacts (see [`crate::events::gait::strides`]).
    pub strides: Vec<Stride>,
    /// The strides' summary: cadence, stance, swing, knee range of motion.
    pub summary: GaitSummary,
    /// Why no contact was found, when none was: a leg that yields nothing
    /// says so in the report instead of vanishing from it.
    pub note: Option<String>,
}

/// Each leg that has a shank sensor, right first.
pub fn session_gait(
    session: &Session,
    output: &FuseOutput,
    settings: &ContactSettings,
) -> Vec<LegGait> {
    let times = &output.sensor_times_s;
    let legs = [
        (
            "right",
            Segment::RightShank,
            Joint::RightKnee,
            Joint::RightFoot,
        ),
        ("left", Segment::LeftShank, Joint::LeftKnee, Joint::LeftFoot),
    ];
    let grid = &output.angles.time_s;
    let mut result = Vec::new();
    for (leg, segment, knee, foot) in legs {
        let Some(i) = session.imus.iter().position(|r| r.segment == segment) else {
            continue;
        };
        let recording = &session.imus[i];
        let Some(orientation) = orientation_column(output, &recording.name) else {
            continue;
        };
        let samples = &recording.series.samples;
        let axis = |f: &dyn Fn(&crate::imu::ImuSample) -> f64| {
            let values: Vec<f64> = samples.iter().map(f).collect();
            resample_finite(&times[i], &values, grid)
        };
        let acc = vectors(axis(&|s| s.acc.x), axis(&|s| s.acc.y), axis(&|s| s.acc.z));
        let gyr = vectors(axis(&|s| s.gyr.x), axis(&|s| s.gyr.y), axis(&|s| s.gyr.z));
        let shank_m = median_distance(output, knee, foot);
        if !shank_m.is_finite() {
            continue;
        }
        let lever = Vector3::new(settings.lever_fraction * shank_m, 0.0, 0.0);
        let vertical = ankle_vertical_acceleration(grid, &acc, &gyr, &orientation, lever);
        let (from, to) = output.motion_s;
        let search = contact_search(grid, &vertical, settings);
        let events: Vec<GaitEvent> = search
            .events
            .iter()
            .filter(|e| e.time_s >= from && e.time_s <= to)
            .cloned()
            .collect();
        let note = (!events.iter().any(|e| e.kind == GaitKind::InitialContact))
            .then(|| no_contact_note(&search, (from, to), settings));
        let knee_column = format!("{leg}_knee_flexion_deg");
        let knee_deg = output.angles.column(&knee_column).unwrap_or(&[]);
        let strides = strides(
            &events,
            (&grid[..knee_deg.len().min(grid.len())], knee_deg),
            MAX_STRIDE_S,
        );
        result.push(LegGait {
            leg,
            sensor: recording.name.clone(),
            summary: gait_summary(&strides),
            events,
            strides,
            note,
        });
    }
    result
}

/// Why a leg has no contact in the motion `phase`, from what the search
/// met there.
fn no_contact_note(
    search: &ContactSearch,
    phase: (f64, f64),
    settings: &ContactSettings,
) -> String {
    let inside = |spans: &[(f64, f64)]| -> Vec<(f64, f64)> {
        spans
            .iter()
            .filter(|(a, b)| *b >= phase.0 && *a <= phase.1)
            .copied()
            .collect()
    };
    let (swings, long, gaps) = (
        inside(&search.swings),
        inside(&search.too_long),
        inside(&search.with_gaps),
    );
    if swings.is_empty() {
        return format!(
            "no contact found: the ankle was never at rest twice in the motion (its vertical \
             acceleration below {} m/s² for ±{:.0} ms), so no movement could be integrated",
            settings.rest_acc_m_s2,
            settings.rest_half_window_s * 1e3
        );
    }
    let mut parts = Vec::new();
    if !long.is_empty() {
        let longest = long.iter().map(|(a, b)| b - a).fold(0.0, f64::max);
        parts.push(format!(
            "{} of {} movements between rests lasted longer than {:.1} s (up to {:.2} s) and were \
             not integrated (the height's drift grows with the square of the time; stances too \
             short to be rests join several steps into one movement)",
            long.len(),
            swings.len(),
            settings.max_swing_s,
            longest
        ));
    }
    if !gaps.is_empty() {
        parts.push(format!(
            "{} of {} movements run through missing samples",
            gaps.len(),
            swings.len()
        ));
    }
    if parts.len() < 2 && long.len() + gaps.len() < swings.len() {
        parts.push(format!(
            "no other movement lifted the ankle {:.0} cm above both rests",
            settings.min_lift_m * 1e2
        ));
    }
    format!("no contact found: {}", parts.join("; "))
}

/// The gait events as events.csv rows: kind `initial_contact` or
/// `toe_off`, the shank sensor, the largest acceleration norm on it within
/// ±50 ms, and the fused angles, velocities and pose at the instant.
pub fn gait_event_rows(session: &Session, output: &FuseOutput, legs: &[LegGait]) -> Vec<EventRow> {
    let times = &output.sensor_times_s;
    let mut rows: Vec<EventRow> = legs
        .iter()
        .flat_map(|leg| {
            let i = session.imus.iter().position(|r| r.name == leg.sensor);
            let times = &times;
            leg.events.iter().map(move |e| {
                let peak = i.map_or(f64::NAN, |i| {
                    peak_norm(&times[i], &session.imus[i].series.samples, e.time_s, 0.05)
                });
                event_row(
                    output,
                    Event {
                        time_s: e.time_s,
                        kind: match e.kind {
                            GaitKind::InitialContact => EventKind::InitialContact,
                            GaitKind::ToeOff => EventKind::ToeOff,
                        },
                        sensor: leg.sensor.clone(),
                        peak_acc_m_s2: peak,
                    },
                )
            })
        })
        .collect();
    rows.sort_by(|a, b| a.event.time_s.total_cmp(&b.event.time_s));
    rows
}

/// A kick's ball contacts ([`crate::events::kicks`]) on each shank sensor within
/// the motion, as events.csv rows (kind `ball_contact`), in time order.
pub fn ball_contact_rows(
    session: &Session,
    output: &FuseOutput,
    settings: &KickSettings,
) -> Vec<EventRow> {
    let times = &output.sensor_times_s;
    let (from, to) = output.motion_s;
    let mut rows: Vec<EventRow> = session
        .imus
        .iter()
        .enumerate()
        .filter(|(_, r)| matches!(r.segment, Segment::RightShank | Segment::LeftShank))
        .flat_map(|(i, recording)| {
            let samples = &recording.series.samples;
            let gyr: Vec<Vector3<f64>> = samples.iter().map(|s| s.gyr).collect();
            let n = times[i].len().min(gyr.len());
            ball_contacts(&times[i][..n], &gyr[..n], settings)
                .into_iter()
                .filter(|t| *t >= from && *t <= to)
                .map(|t| {
                    event_row(
                        output,
                        Event {
                            time_s: t,
                            kind: EventKind::BallContact,
                            sensor: recording.name.clone(),
                            peak_acc_m_s2: peak_norm(&times[i], samples, t, 0.05),
                        },
                    )
                })
                .collect::<Vec<_>>()
        })
        .collect();
    rows.sort_by(|a, b| a.event.time_s.total_cmp(&b.event.time_s));
    rows
}

/// The sensor's orientation at the output times, `None` where unknown.
fn orientation_column(
    output: &FuseOutput,
    sensor: &str,
) -> Option<Vec<Option<UnitQuaternion<f64>>>> {
    let column = |c: &str| output.orientations.column(&format!("{sensor}_q{c}"));
    let (w, x, y, z) = (column("w")?, column("x")?, column("y")?, column("z")?);
    Some(
        (0..w.len().min(x.len()).min(y.len()).min(z.len()))
            .map(|k| {
                let q = Quaternion::new(w[k], x[k], y[k], z[k]);
                (q.coords.iter().all(|c| c.is_finite()) && q.norm() > 0.5)
                    .then(|| UnitQuaternion::from_quaternion(q))
            })
            .collect(),
    )
}

/// Linear interpolation of the finite samples onto `at` (NaN outside them).
fn resample_finite(times: &[f64], values: &[f64], at: &[f64]) -> Vec<f64> {
    let (t, v): (Vec<f64>, Vec<f64>) = times
        .iter()
        .zip(values)
        .filter(|(t, v)| t.is_finite() && v.is_finite())
        .map(|(t, v)| (*t, *v))
        .unzip();
    if t.len() < 2 {
        return vec![f64::NAN; at.len()];
    }
    at.iter()
        .map(|&x| {
            if x < t[0] || x > t[t.len() - 1] {
                return f64::NAN;
            }
            let k = t.partition_point(|&s| s <= x).clamp(1, t.len() - 1);
            let w = (x - t[k - 1]) / (t[k] - t[k - 1]);
            v[k - 1] + w * (v[k] - v[k - 1])
        })
        .collect()
}

fn vectors(x: Vec<f64>, y: Vec<f64>, z: Vec<f64>) -> Vec<Vector3<f64>> {
    x.into_iter()
        .zip(y)
        .zip(z)
        .map(|((x, y), z)| Vector3::new(x, y, z))
        .collect()
}

/// The fused shank's length: the median knee-to-foot distance.
fn median_distance(output: &FuseOutput, a: Joint, b: Joint) -> f64 {
    let mut d: Vec<f64> = output
        .skeleton
        .iter()
        .filter_map(|p| Some((p.position(a)? - p.position(b)?).norm()))
        .filter(|d| d.is_finite())
        .collect();
    if d.is_empty() {
        return f64::NAN;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

/// The largest acceleration norm within `half_s` of `t`.
fn peak_norm(times: &[f64], samples: &[crate::imu::ImuSample], t: f64, half_s: f64) -> f64 {
    times
        .iter()
        .zip(samples)
        .filter(|(s, _)| (**s - t).abs() <= half_s)
        .map(|(_, x)| x.acc.norm())
        .filter(|v| v.is_finite())
        .fold(f64::NAN, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_skips_missing_values() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let v = [0.0, f64::NAN, 2.0, 3.0];
        let r = resample_finite(&t, &v, &[-1.0, 0.5, 2.5, 4.0]);
        assert!(r[0].is_nan() && r[3].is_nan());
        assert!((r[1] - 0.5).abs() < 1e-12 && (r[2] - 2.5).abs() < 1e-12);
    }
}
