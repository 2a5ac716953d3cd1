//! The live engine's heading re-anchoring after a drop-out: step 2 of the
//! module notes, made causal. After a sensor's link comes back, each
//! camera frame that shows its segment adds sightings (the direction as the
//! sensor now carries it, and as the camera sees it), and the one-angle fit
//! over the sightings so far turns every later sample about the vertical.
//! The turn is applied from the first fit with enough weight on (about a
//! second of frames), refined with every frame for [`MAX_SIGHTINGS`], then
//! held: instants already emitted are never changed.
//!
//! A knee's or elbow's partner sensor adds its sightings too (step 3): the
//! hinge axis as this sensor carries it, and as the partner does
//! ([`LiveReanchor::partner`]); the engine offers them while the partner is
//! itself settled. Both kinds go into the one fit, weighted by their
//! horizontal extent, so a shank hanging near vertical (which the camera's
//! bone hardly orients) is turned by its knee axis.
//!
//! What differs from offline: the directions' sensor-frame coordinates come
//! from the calibration's reference skeleton (the live engine keeps no
//! history before the drop-out), and the fit uses the sightings since the
//! drop-out only, camera and partner together.

use nalgebra::{UnitQuaternion, Vector3};

use super::{heading_fit, off_vertical, seen, seen_directions, ReanchorSettings};
use crate::skeleton::{Joint, KinectFrame, Segment};

/// The fit stops taking sightings after this many (ten seconds or more of
/// camera frames and partner samples): the estimate is settled, and each
/// sighting's cost stays bounded.
pub const MAX_SIGHTINGS: usize = 1000;

/// One sensor's causal heading re-anchoring.
#[derive(Debug, Clone)]
pub struct LiveReanchor {
    /// (joints seen, the direction's unit vector in the sensor frame).
    directions: Vec<((Joint, Joint), Vector3<f64>)>,
    drop_out_s: f64,
    /// Drop-outs before this instant are the calibration's business.
    active_from_s: f64,
    settings: ReanchorSettings,
    /// The latest raw (uncorrected) orientation, session clock.
    last: Option<(f64, UnitQuaternion<f64>)>,
    /// Since the latest drop-out: camera directions waiting for the sensor's
    /// samples to bracket their time, (time, direction index, observed).
    pending: Vec<(f64, usize, Vector3<f64>)>,
    sightings: Vec<(Vector3<f64>, Vector3<f64>)>,
    recovering: bool,
    /// The turn about the vertical (camera y) applied to new samples, rad.
    turn: Option<f64>,
}

impl LiveReanchor {
    /// A sensor on `segment` whose orientation at the reference instant
    /// (`reference_time_s`) was `at_reference`, with the calibration's
    /// `reference_positions`; a drop-out is a step longer than `drop_out_s`
    /// between its samples, from the reference instant on. Why not before
    /// it: the sensor may not be on its segment yet (plank, mounting), and
    /// the heading at the reference instant, whatever happened before, is
    /// what the calibration was made with.
    pub fn new(
        segment: Segment,
        (reference_time_s, at_reference): (f64, &UnitQuaternion<f64>),
        reference_positions: &[Vector3<f64>; Joint::COUNT],
        drop_out_s: f64,
        settings: ReanchorSettings,
    ) -> Self {
        let directions = seen_directions(segment)
            .into_iter()
            .filter_map(|(from, to)| {
                let d = reference_positions[to.index()] - reference_positions[from.index()];
                Some(((from, to), at_reference.inverse() * d.try_normalize(1e-6)?))
            })
            .collect();
        Self {
            directions,
            drop_out_s,
            active_from_s: reference_time_s,
            settings,
            last: None,
            pending: Vec::new(),
            sightings: Vec::new(),
            recovering: false,
            turn: None,
        }
    }

    /// The turn now applied to new samples, degrees (`None`: none yet).
    pub fn turn_deg(&self) -> Option<f64> {
        self.turn.map(f64::to_degrees)
    }

    /// Whether its heading can be leant on: no drop-out yet, or a turn
    /// fitted since the latest one.
    pub fn is_settled(&self) -> bool {
        !self.recovering || self.turn.is_some()
    }

    /// Whether it is taking sightings (after a drop-out, until the fit has
    /// [`MAX_SIGHTINGS`]).
    pub fn wants_sightings(&self) -> bool {
        self.recovering && self.sightings.len() < MAX_SIGHTINGS
    }

    /// A partner's sighting, camera frame: a direction fixed in this sensor
    /// as its latest raw orientation carries it (`carried`), and the same
    /// direction as the settled partner carries it (`observed`).
    pub fn partner(&mut self, carried: Vector3<f64>, observed: Vector3<f64>) {
        if !self.wants_sightings() {
            return;
        }
        let pair = (carried, observed);
        if off_vertical(&pair, &self.settings) {
            self.sightings.push(pair);
            self.refit();
        }
    }

    /// The raw orientation of the latest sample.
    pub fn latest_raw(&self) -> Option<UnitQuaternion<f64>> {
        self.last.map(|(_, q)| q)
    }

    /// One raw orientation sample (sensor → camera), session clock, in time
    /// order; returns the orientation to use.
    pub fn sample(&mut self, time_s: f64, raw: UnitQuaternion<f64>) -> UnitQuaternion<f64> {
        if let Some((before_s, before)) = self.last {
            if time_s - before_s > self.drop_out_s && before_s >= self.active_from_s {
                // The heading is unknown again; the turn so far stays until
                // the new fit (it is the best guess of the old error).
                self.recovering = true;
                self.sightings.clear();
                self.pending.clear();
            } else if self.recovering {
                self.pair_pending((before_s, before), (time_s, raw));
            }
        }
        self.last = Some((time_s, raw));
        match self.turn {
            Some(angle) => UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle) * raw,
            None => raw,
        }
    }

    /// One camera frame, session clock, in time order.
    pub fn camera(&mut self, frame: &KinectFrame) {
        if !self.wants_sightings() {
            return;
        }
        for (k, &(joints, _)) in self.directions.iter().enumerate() {
            if let Some(observed) = seen(frame, joints) {
                self.pending.push((frame.time_s, k, observed));
            }
        }
        // A frame the sensor has already passed pairs with its latest
        // sample, when that is close enough in time.
        if let Some(last) = self.last {
            self.pair_pending(last, last);
        }
    }

    /// Pairs the pending directions whose time lies within `(a, b]` (or at
    /// `a` itself, within the interpolation's reach) with the orientation
    /// interpolated there, and refits.
    fn pair_pending(&mut self, a: (f64, UnitQuaternion<f64>), b: (f64, UnitQuaternion<f64>)) {
        let reach = self.settings.max_gap_s;
        let mut paired = false;
        let mut keep = Vec::with_capacity(self.pending.len());
        for (time_s, k, observed) in std::mem::take(&mut self.pending) {
            if time_s > b.0 {
                keep.push((time_s, k, observed));
                continue;
            }
            let q = if b.0 > a.0 && time_s >= a.0 {
                a.1.slerp(&b.1, (time_s - a.0) / (b.0 - a.0))
            } else if a.0 - time_s <= reach {
                a.1
            } else {
                continue;
            };
            let pair = (q * self.directions[k].1, observed);
            if off_vertical(&pair, &self.settings) {
                self.sightings.push(pair);
                paired = true;
            }
        }
        self.pending = keep;
        if paired {
            self.refit();
        }
    }

    fn refit(&mut self) {
        if let Some(angle) = heading_fit(&self.sightings, &self.settings) {
            self.turn = Some(angle);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::KinectJoint;
    use approx::assert_relative_eq;

    /// A right forearm pointing forward-left and down, sensor x along it.
    fn reference() -> ([Vector3<f64>; Joint::COUNT], UnitQuaternion<f64>) {
        let mut p = [Vector3::zeros(); Joint::COUNT];
        p[Joint::RightHand.index()] = Vector3::new(0.15, -0.15, -0.1);
        let bone = p[Joint::RightHand.index()].normalize();
        let at_reference = UnitQuaternion::rotation_between(&Vector3::x(), &bone).expect("turn");
        (p, at_reference)
    }

    /// Drop-outs longer than 0.25 s, the default settings.
    fn reanchor(
        segment: Segment,
        at_reference: &UnitQuaternion<f64>,
        positions: &[Vector3<f64>; Joint::COUNT],
    ) -> LiveReanchor {
        LiveReanchor::new(
            segment,
            (0.0, at_reference),
            positions,
            0.25,
            ReanchorSettings::default(),
        )
    }

    fn frame(time_s: f64, hand: Vector3<f64>) -> KinectFrame {
        let mut joints = [KinectJoint {
            position: Some(Vector3::zeros()),
            confidence: 1.0,
        }; Joint::COUNT];
        joints[Joint::RightHand.index()].position = Some(hand);
        KinectFrame { time_s, joints }
    }

    #[test]
    fn after_a_drop_out_the_heading_turns_onto_the_camera() {
        let (positions, at_reference) = reference();
        let mut r = reanchor(Segment::RightForearm, &at_reference, &positions);
        let dt = 1.0 / 256.0;
        // Before: the sensor and the camera agree; nothing is turned.
        let mut t = 0.0;
        while t < 1.0 {
            assert_eq!(r.sample(t, at_reference), at_reference);
            t += dt;
        }
        // A 1 s drop-out during which the subject turned 40° about the
        // vertical: the camera sees the turned arm, the sensor resumes with
        // its old orientation.
        let turned = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 40f64.to_radians());
        let hand = turned * positions[Joint::RightHand.index()];
        let mut t = 2.0;
        let mut next_frame = 2.0;
        let mut last = at_reference;
        while t < 5.0 {
            if t >= next_frame {
                r.camera(&frame(next_frame, hand));
                next_frame += 1.0 / 30.0;
            }
            last = r.sample(t, at_reference);
            t += dt;
        }
        assert_relative_eq!(r.turn_deg().expect("a turn"), 40.0, epsilon = 1e-6);
        assert_relative_eq!(last.angle_to(&(turned * at_reference)), 0.0, epsilon = 1e-6);
    }

    #[test]
    fn a_gap_before_the_reference_instant_is_not_a_drop_out() {
        let (positions, at_reference) = reference();
        let mut r = LiveReanchor::new(
            Segment::RightForearm,
            (5.0, &at_reference),
            &positions,
            0.25,
            ReanchorSettings::default(),
        );
        r.sample(1.0, at_reference);
        r.sample(3.0, at_reference);
        assert!(!r.wants_sightings());
        r.sample(6.0, at_reference);
        r.sample(7.0, at_reference);
        assert!(r.wants_sightings());
    }

    #[test]
    fn without_a_drop_out_frames_change_nothing() {
        let (positions, at_reference) = reference();
        let mut r = reanchor(Segment::RightForearm, &at_reference, &positions);
        let elsewhere = Vector3::new(-0.2, -0.1, 0.1);
        for n in 0..2560 {
            let t = n as f64 / 256.0;
            if n % 8 == 0 {
                r.camera(&frame(t, elsewhere));
            }
            assert_eq!(r.sample(t, at_reference), at_reference);
        }
        assert_eq!(r.turn_deg(), None);
    }

    #[test]
    fn a_partner_alone_turns_the_heading_through_the_hinge_axis() {
        // A shank hanging straight down (no camera heading to tell), its
        // knee axis along the sensor's z; after the drop-out the partner
        // carries that axis 30° further round the vertical.
        let mut positions = [Vector3::zeros(); Joint::COUNT];
        positions[Joint::RightFoot.index()] = Vector3::new(0.0, -0.4, 0.0);
        let at_reference =
            UnitQuaternion::rotation_between(&Vector3::x(), &-Vector3::y()).expect("turn");
        let mut r = reanchor(Segment::RightShank, &at_reference, &positions);
        let axis = Vector3::z();
        let turned = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 30f64.to_radians());
        r.sample(0.0, at_reference);
        assert!(!r.wants_sightings());
        for n in 0..256 {
            let t = 1.0 + f64::from(n) / 256.0;
            r.sample(t, at_reference);
            if n % 8 == 0 {
                let raw = r.latest_raw().expect("raw");
                r.partner(raw * axis, turned * at_reference * axis);
            }
            // The camera sees the vertical shank: no heading from it.
            if n % 8 == 4 {
                let mut f = frame(t, Vector3::zeros());
                f.joints[Joint::RightFoot.index()].position = Some(Vector3::new(0.0, -0.4, 0.0));
                r.camera(&f);
            }
        }
        assert_relative_eq!(r.turn_deg().expect("a turn"), 30.0, epsilon = 1e-6);
        assert!(r.is_settled());
    }

    #[test]
    fn a_camera_that_shows_too_little_leaves_the_heading_alone() {
        // Only a few frames after the drop-out: below the fit's weight.
        let (positions, at_reference) = reference();
        let mut r = reanchor(Segment::RightForearm, &at_reference, &positions);
        r.sample(0.0, at_reference);
        let turned = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.5);
        let hand = turned * positions[Joint::RightHand.index()];
        r.sample(1.0, at_reference);
        for n in 0..3 {
            let t = 1.0 + 0.01 * f64::from(n);
            r.camera(&frame(t, hand));
            r.sample(t + 0.004, at_reference);
        }
        assert_eq!(r.turn_deg(), None);
    }
}
