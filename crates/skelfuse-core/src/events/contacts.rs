//! Foot contacts from a shank sensor by the ankle's height: initial contact
//! (IC) is when the ankle comes down to within `contact_margin_m` of where
//! it rests in the following stance, foot-off (reported as toe-off, TO) when
//! it last leaves that margin above its lowest height in the preceding one.
//! That is the same definition a motion-capture lab applies to a foot
//! marker's height (e.g. the foot-velocity/height algorithms compared by
//! O'Connor et al. 2007, Gait Posture 25:469), measured here by the shank's
//! inertial sensor instead of cameras.
//!
//! Why not the gyroscope template (Aminian et al. 2002, J Biomech 35:689,
//! tried here first and measured): its
//! minima mark when the shank's rotation reverses, which is tied to contact
//! only in ordinary level walking; high, slow or turning steps put them
//! 50–400 ms away from the contact. The ankle's vertical motion is the
//! contact itself.
//!
//! Method (strapdown integration with zero-velocity updates, Foxlin 2005,
//! IEEE CG&A 25(6):38; rest detection by the acceleration magnitude, Skog
//! et al. 2010, IEEE TBME 57:2657):
//! 1. The ankle's acceleration in the sensor frame from the sensor's:
//!    `a + α × r + ω × (ω × r)` with `r` the sensor-to-ankle lever (along
//!    the sensor's x axis, down the bone); rotated into the camera frame by
//!    the fused orientation; its vertical (y, up) part minus gravity.
//! 2. Rest (stance): every sample within `rest_half_window_s` has a
//!    vertical ankle acceleration below `rest_acc_m_s2`.
//! 3. Between two rests (a swing) the vertical acceleration is integrated
//!    twice; the velocity is zero at both rests, so its drift (bias, gravity
//!    leaking through the orientation error) is removed as a ramp.
//! 4. A swing is a step when the ankle rose at least `min_lift_m` above both
//!    rests (a smaller rise is a heel raise or a weight shift: the foot does
//!    not leave the floor). Its IC and TO follow from the height, between
//!    samples by linear interpolation.
//!
//! Everything is on one time grid (the fused output's); samples with a
//! non-finite value are neither rest nor integrable, so a swing through
//! them is skipped.

use nalgebra::{UnitQuaternion, Vector3};

use super::gait::{GaitEvent, GaitKind};
use crate::sync::STANDARD_GRAVITY;

/// Settings of the ankle-height contact detection.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactSettings {
    /// Rest: the ankle's vertical acceleration stays below this, m/s².
    pub rest_acc_m_s2: f64,
    /// ... over this either side of the sample, s.
    pub rest_half_window_s: f64,
    /// IC/TO: the ankle is within this of its resting height, m.
    pub contact_margin_m: f64,
    /// A step lifts the ankle at least this above both stances, m.
    pub min_lift_m: f64,
    /// A longer swing is not integrated (the drift grows with its square), s.
    pub max_swing_s: f64,
    /// The ankle is this fraction of the shank's length below the sensor.
    pub lever_fraction: f64,
}

impl Default for ContactSettings {
    fn default() -> Self {
        Self {
            // 0.1 g: a stance ankle barely moves vertically, a swinging one
            // accelerates by several m/s² except for instants, which the
            // window excludes.
            rest_acc_m_s2: 1.0,
            rest_half_window_s: 0.05,
            // The ankle is about 1 cm higher at heel strike (foot
            // dorsiflexed on its heel) than at foot-flat.
            contact_margin_m: 0.01,
            // Clearance of a walking step is several cm at the ankle; a
            // heel raise lifts it 2–4 cm with the toes down.
            min_lift_m: 0.05,
            // A walking or running swing lasts under a second; twice that
            // still allows slow, high steps. Longer is not usable: with 3 s
            // the CMU kick's right shank (2.26 s between rests: a kick and
            // two brief taps) gives 5 ICs, 4 of them 0.3 s off a contact.
            max_swing_s: 2.0,
            // Sensors are strapped around mid-shank (spec: on the side of
            // the segment; the mounting position along it is not known).
            lever_fraction: 0.5,
        }
    }
}

/// The vertical (camera y, up) acceleration of the ankle, gravity removed,
/// m/s², at `times`. `acc` (specific force, m/s²) and `gyr` (rad/s) are in
/// the sensor frame, `orientation` rotates sensor into camera; `lever_m` is
/// the sensor-to-ankle vector in the sensor frame. NaN where an input is
/// missing or not finite.
pub fn ankle_vertical_acceleration(
    times: &[f64],
    acc: &[Vector3<f64>],
    gyr: &[Vector3<f64>],
    orientation: &[Option<UnitQuaternion<f64>>],
    lever_m: Vector3<f64>,
) -> Vec<f64> {
    let n = times
        .len()
        .min(acc.len())
        .min(gyr.len())
        .min(orientation.len());
    (0..n)
        .map(|i| {
            let (Some(q), Some(alpha)) = (orientation[i], angular_acceleration(times, gyr, i))
            else {
                return f64::NAN;
            };
            let w = gyr[i];
            let ankle = acc[i] + alpha.cross(&lever_m) + w.cross(&w.cross(&lever_m));
            let vertical = (q * ankle).y - STANDARD_GRAVITY;
            if vertical.is_finite() {
                vertical
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// Central difference of the rate (one-sided at the ends), on the samples'
/// own times.
fn angular_acceleration(times: &[f64], gyr: &[Vector3<f64>], i: usize) -> Option<Vector3<f64>> {
    let n = times.len().min(gyr.len());
    let (a, b) = (i.saturating_sub(1), (i + 1).min(n.checked_sub(1)?));
    let dt = times[b] - times[a];
    let d = (gyr[b] - gyr[a]) / dt;
    (dt > 0.0 && d.iter().all(|v| v.is_finite())).then_some(d)
}

/// IC and TO events from the ankle's vertical acceleration (see the module
/// notes), in time order.
pub fn foot_contacts(
    times: &[f64],
    vertical_acc: &[f64],
    settings: &ContactSettings,
) -> Vec<GaitEvent> {
    contact_search(times, vertical_acc, settings).events
}

/// What [`contact_search`] found, with the movements it could not measure,
/// so a leg without steps says why.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactSearch {
    /// The initial contacts and toe-offs found, in time order.
    pub events: Vec<GaitEvent>,
    /// Each movement between two rests, `(start, end)` in s.
    pub swings: Vec<(f64, f64)>,
    /// Those longer than `max_swing_s`, not integrated.
    pub too_long: Vec<(f64, f64)>,
    /// Those through a missing sample, not integrated.
    pub with_gaps: Vec<(f64, f64)>,
}

/// [`foot_contacts`] with the account of the movements between rests.
pub fn contact_search(
    times: &[f64],
    vertical_acc: &[f64],
    settings: &ContactSettings,
) -> ContactSearch {
    let n = times.len().min(vertical_acc.len());
    let rests = rest_runs(&times[..n], &vertical_acc[..n], settings);
    let mut search = ContactSearch {
        events: Vec::new(),
        swings: Vec::new(),
        too_long: Vec::new(),
        with_gaps: Vec::new(),
    };
    for pair in rests.windows(2) {
        let (from, to) = (pair[0].1, pair[1].0);
        if to <= from + 1 {
            continue;
        }
        let span = (times[from], times[to]);
        search.swings.push(span);
        if span.1 - span.0 > settings.max_swing_s {
            search.too_long.push(span);
            continue;
        }
        if vertical_acc[from..=to].iter().any(|a| !a.is_finite()) {
            search.with_gaps.push(span);
            continue;
        }
        search.events.extend(swing_events(
            &times[from..=to],
            &vertical_acc[from..=to],
            settings,
        ));
    }
    search
}

/// Runs `(first, last)` of rest samples.
fn rest_runs(times: &[f64], acc: &[f64], settings: &ContactSettings) -> Vec<(usize, usize)> {
    let quiet: Vec<bool> = acc
        .iter()
        .map(|a| a.is_finite() && a.abs() < settings.rest_acc_m_s2)
        .collect();
    let n = times.len();
    // A sample is at rest when every sample within the window is quiet; the
    // window's ends move forward with the sample, so this is linear.
    let mut rest = vec![false; n];
    let (mut lo, mut hi, mut loud) = (0usize, 0usize, 0usize);
    for i in 0..n {
        while hi < n && times[hi] - times[i] <= settings.rest_half_window_s {
            loud += usize::from(!quiet[hi]);
            hi += 1;
        }
        while times[i] - times[lo] > settings.rest_half_window_s {
            loud = loud.saturating_sub(usize::from(!quiet[lo]));
            lo += 1;
        }
        rest[i] = loud == 0;
    }
    let mut runs = Vec::new();
    let mut i = 0;
    while i < n {
        if !rest[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && rest[i] {
            i += 1;
        }
        runs.push((start, i - 1));
    }
    runs
}

/// The TO and IC of one swing, from the rest sample before it to the rest
/// sample after it, if it is a step.
fn swing_events(times: &[f64], acc: &[f64], settings: &ContactSettings) -> Vec<GaitEvent> {
    if acc.iter().any(|a| !a.is_finite()) || times.len() < 3 {
        return Vec::new();
    }
    let trapezoid = |values: &[f64]| {
        let mut out = vec![0.0; values.len()];
        for k in 1..values.len() {
            out[k] = out[k - 1] + 0.5 * (values[k] + values[k - 1]) * (times[k] - times[k - 1]);
        }
        out
    };
    let (t0, t1) = (times[0], times[times.len() - 1]);
    let mut velocity = trapezoid(acc);
    let end_velocity = velocity[velocity.len() - 1];
    for (v, t) in velocity.iter_mut().zip(times) {
        *v -= end_velocity * (t - t0) / (t1 - t0);
    }
    let height = trapezoid(&velocity);
    let (start_h, end_h) = (height[0], height[height.len() - 1]);
    let lift = settings.min_lift_m;
    let (Some(first_high), Some(last_high)) = (
        height.iter().position(|&h| h - start_h >= lift),
        height.iter().rposition(|&h| h - end_h >= lift),
    ) else {
        return Vec::new();
    };
    // TO is measured from the lowest height before the swing, IC from the
    // rest after it. A rest ends when the ankle's acceleration first
    // exceeds the threshold, which in push-off is after the heel began to
    // rise (slowly: the ankle's vertical acceleration stays below 1 m/s²
    // for the first few cm), and the integration from there can dip below
    // its start; a rest begins at foot-flat, the stance's lowest point.
    let start_level = height[..first_high].iter().fold(start_h, |m, &h| m.min(h));
    let above_start: Vec<f64> = height.iter().map(|h| h - start_level).collect();
    let above_end: Vec<f64> = height.iter().map(|h| h - end_h).collect();
    let margin = settings.contact_margin_m;
    let mut events = Vec::new();
    // TO: the last crossing of the margin before the ankle is first high.
    if let Some(k) = (0..first_high).rev().find(|&k| above_start[k] <= margin) {
        events.push(GaitEvent {
            time_s: crossing(times, &above_start, k, margin),
            kind: GaitKind::ToeOff,
        });
    }
    // IC: the first crossing of the margin after the ankle is last high.
    if let Some(k) = (last_high..above_end.len()).find(|&k| above_end[k] <= margin) {
        events.push(GaitEvent {
            time_s: crossing(times, &above_end, k - 1, margin),
            kind: GaitKind::InitialContact,
        });
    }
    events
}

/// Where `values` crosses `level` between samples `k` and `k + 1`, by
/// linear interpolation (the sample's time when it does not).
fn crossing(times: &[f64], values: &[f64], k: usize, level: f64) -> f64 {
    let (v0, v1) = (values[k], values[k + 1]);
    let w = (level - v0) / (v1 - v0);
    if w.is_finite() && (0.0..=1.0).contains(&w) {
        times[k] + w * (times[k + 1] - times[k])
    } else {
        times[k]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An ankle that rests, lifts by `lift` m in a smooth bump over
    /// `swing_s`, and rests again, three times; sampled at 256 Hz.
    fn ankle(lift: f64, swing_s: f64) -> (Vec<f64>, Vec<f64>, Vec<(f64, f64)>) {
        let starts = [1.0, 3.0, 5.0];
        let height = |t: f64| -> f64 {
            starts
                .iter()
                .map(|&s| {
                    let x = (t - s) / swing_s;
                    if (0.0..=1.0).contains(&x) {
                        // A raised cosine squared: zero velocity and
                        // acceleration at both ends.
                        lift * (0.5 - 0.5 * (2.0 * std::f64::consts::PI * x).cos()).powi(2)
                    } else {
                        0.0
                    }
                })
                .sum()
        };
        let times: Vec<f64> = (0..(7.0 * 256.0) as usize)
            .map(|k| k as f64 / 256.0)
            .collect();
        let h = 1e-4;
        let acc = times
            .iter()
            .map(|&t| (height(t + h) - 2.0 * height(t) + height(t - h)) / (h * h))
            .collect();
        // The true crossings of the margin, found on a fine grid.
        let margin = ContactSettings::default().contact_margin_m;
        let truth = starts
            .iter()
            .map(|&s| {
                let fine = |from: f64, step: f64| {
                    let mut t = from;
                    while height(t) <= margin {
                        t += step;
                    }
                    t
                };
                (fine(s, 1e-5), fine(s + swing_s, -1e-5))
            })
            .collect();
        (times, acc, truth)
    }

    #[test]
    fn contacts_of_known_steps_within_a_sample() {
        let (times, acc, truth) = ankle(0.15, 0.6);
        let events = foot_contacts(&times, &acc, &ContactSettings::default());
        let of = |kind| -> Vec<f64> {
            events
                .iter()
                .filter(|e| e.kind == kind)
                .map(|e| e.time_s)
                .collect()
        };
        let (tos, ics) = (of(GaitKind::ToeOff), of(GaitKind::InitialContact));
        assert_eq!((tos.len(), ics.len()), (3, 3), "{events:?}");
        for ((to, ic), (true_to, true_ic)) in tos.iter().zip(&ics).zip(&truth) {
            assert!((to - true_to).abs() < 1.0 / 256.0, "TO {to} vs {true_to}");
            assert!((ic - true_ic).abs() < 1.0 / 256.0, "IC {ic} vs {true_ic}");
        }
    }

    #[test]
    fn a_constant_bias_is_removed_by_the_rests() {
        let (times, acc, truth) = ankle(0.15, 0.6);
        let biased: Vec<f64> = acc.iter().map(|a| a + 0.2).collect();
        let events = foot_contacts(&times, &biased, &ContactSettings::default());
        let ics: Vec<f64> = events
            .iter()
            .filter(|e| e.kind == GaitKind::InitialContact)
            .map(|e| e.time_s)
            .collect();
        assert_eq!(ics.len(), 3);
        for (ic, (_, true_ic)) in ics.iter().zip(&truth) {
            assert!((ic - true_ic).abs() < 0.005, "IC {ic} vs {true_ic}");
        }
    }

    #[test]
    fn heel_raises_and_gaps_are_not_steps() {
        let (times, acc, _) = ankle(0.03, 0.6);
        assert!(foot_contacts(&times, &acc, &ContactSettings::default()).is_empty());
        let (times, mut acc, _) = ankle(0.15, 0.6);
        for a in acc.iter_mut().skip(256 + 60).take(5) {
            *a = f64::NAN;
        }
        let events = foot_contacts(&times, &acc, &ContactSettings::default());
        assert_eq!(events.len(), 4, "the swing through the gap is skipped");
        assert!(foot_contacts(&[], &[], &ContactSettings::default()).is_empty());
    }

    #[test]
    fn swings_too_long_to_integrate_are_accounted_for() {
        // Three 0.6 s steps: measured with the default limit, skipped with
        // a shorter one.
        let (times, acc, _) = ankle(0.15, 0.6);
        let search = contact_search(&times, &acc, &ContactSettings::default());
        assert!(search.too_long.is_empty() && search.with_gaps.is_empty());
        assert_eq!((search.swings.len(), search.events.len()), (3, 6));
        let settings = ContactSettings {
            max_swing_s: 0.5,
            ..ContactSettings::default()
        };
        let search = contact_search(&times, &acc, &settings);
        assert!(search.events.is_empty());
        assert_eq!(search.too_long, search.swings);
        assert_eq!(search.too_long.len(), 3);
    }

    #[test]
    fn ankle_acceleration_of_a_still_and_a_spinning_sensor() {
        let times: Vec<f64> = (0..10).map(|k| k as f64 / 256.0).collect();
        // Still, x up in the camera frame: the ankle (along x) is still.
        let up = UnitQuaternion::rotation_between(&Vector3::x(), &Vector3::y());
        let acc = vec![Vector3::new(STANDARD_GRAVITY, 0.0, 0.0); 10];
        let gyr = vec![Vector3::zeros(); 10];
        let a = ankle_vertical_acceleration(
            &times,
            &acc,
            &gyr,
            &vec![up; 10],
            Vector3::new(0.2, 0.0, 0.0),
        );
        assert!(a.iter().all(|v| v.abs() < 1e-9), "{a:?}");
        // Spinning at 5 rad/s about z with x pointing down: the ankle's
        // centripetal acceleration (ω² r = 5 m/s²) points up, to the axis.
        let down = UnitQuaternion::rotation_between(&Vector3::x(), &-Vector3::y());
        let acc = vec![Vector3::new(-STANDARD_GRAVITY, 0.0, 0.0); 10];
        let gyr = vec![Vector3::new(0.0, 0.0, 5.0); 10];
        let mut q = vec![down; 10];
        q[3] = None;
        let a = ankle_vertical_acceleration(&times, &acc, &gyr, &q, Vector3::new(0.2, 0.0, 0.0));
        assert!((a[0] - 5.0).abs() < 1e-9, "{a:?}");
        assert!(a[3].is_nan());
    }
}
