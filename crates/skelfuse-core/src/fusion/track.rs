//! Time series sampled where their device sampled them, read at any instant
//! of the session clock: sensor orientations (spherical linear
//! interpolation) and camera joint positions (linear interpolation), each
//! with a longest gap it bridges. Fusion asks for every device at the output
//! instants, which no device shares.

use nalgebra::{UnitQuaternion, Vector3};

use crate::seek::Seeker;

/// Orientations over time, session clock, strictly increasing times.
#[derive(Debug, Clone, Default)]
pub struct RotationTrack {
    /// Sample times, s, session clock, strictly increasing.
    pub time_s: Vec<f64>,
    /// The orientation at each time (e.g. sensor → camera), parallel to `time_s`.
    pub rotation: Vec<UnitQuaternion<f64>>,
}

impl RotationTrack {
    /// The orientation at `t`: slerp between the samples around it, `None`
    /// outside the track or across a gap longer than `max_gap_s`.
    pub fn at(&self, t: f64, max_gap_s: f64) -> Option<UnitQuaternion<f64>> {
        self.at_from(&mut Seeker::default(), t, max_gap_s)
    }

    /// As [`RotationTrack::at`], the sample found onward from where
    /// `seeker` last found one (the same sample, so the same orientation):
    /// for a pass over increasing instants.
    pub fn at_from(
        &self,
        seeker: &mut Seeker,
        t: f64,
        max_gap_s: f64,
    ) -> Option<UnitQuaternion<f64>> {
        let after = seeker.partition_point(&self.time_s, |x| x <= t);
        let (i, w) = bracket(&self.time_s, after, t, max_gap_s)?;
        if w == 0.0 {
            return Some(self.rotation[i]);
        }
        // slerp takes the short way: q and −q are one rotation.
        Some(self.rotation[i].slerp(&self.rotation[i + 1], w))
    }
}

/// Positions over time, session clock, `None` where the camera had none.
#[derive(Debug, Clone, Default)]
pub struct PositionTrack {
    /// Sample times, s, session clock, strictly increasing.
    pub time_s: Vec<f64>,
    /// The position at each time, metres, camera frame, parallel to `time_s`.
    pub position: Vec<Vector3<f64>>,
}

impl PositionTrack {
    /// From samples that may lack a position: those are dropped, so a
    /// drop-out becomes a gap between the neighbouring good samples.
    pub fn from_samples(samples: impl IntoIterator<Item = (f64, Option<Vector3<f64>>)>) -> Self {
        let (time_s, position) = samples
            .into_iter()
            .filter_map(|(t, p)| p.map(|p| (t, p)))
            .unzip();
        Self { time_s, position }
    }

    /// The position at `t`: linear between the samples around it, `None`
    /// outside the track or across a gap longer than `max_gap_s`.
    pub fn at(&self, t: f64, max_gap_s: f64) -> Option<Vector3<f64>> {
        let after = self.time_s.partition_point(|&x| x <= t);
        let (i, w) = bracket(&self.time_s, after, t, max_gap_s)?;
        if w == 0.0 {
            return Some(self.position[i]);
        }
        Some(self.position[i].lerp(&self.position[i + 1], w))
    }
}

/// The sample at or before `t` and the weight of the next one, when `t` lies
/// within the series and the two samples are at most `max_gap_s` apart;
/// `after` is the first sample after `t`.
fn bracket(times: &[f64], after: usize, t: f64, max_gap_s: f64) -> Option<(usize, f64)> {
    if after == 0 {
        return None;
    }
    let i = after - 1;
    if times[i] == t {
        return Some((i, 0.0));
    }
    let next = *times.get(i + 1)?;
    let span = next - times[i];
    (span <= max_gap_s).then(|| (i, (t - times[i]) / span))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn rotation_halfway_is_half_the_turn() {
        let track = RotationTrack {
            time_s: vec![0.0, 1.0],
            rotation: vec![
                UnitQuaternion::identity(),
                UnitQuaternion::from_euler_angles(0.0, 0.0, 0.8),
            ],
        };
        assert_relative_eq!(track.at(0.25, 2.0).unwrap().angle(), 0.2, epsilon = 1e-12);
        assert_eq!(track.at(1.0, 2.0), Some(track.rotation[1]));
        assert_eq!(track.at(-0.1, 2.0), None);
        assert_eq!(track.at(1.1, 2.0), None);
        assert_eq!(track.at(0.5, 0.9), None, "gap longer than allowed");
    }

    #[test]
    fn positions_bridge_short_drop_outs_only() {
        let samples = [
            (0.0, Some(Vector3::new(0.0, 0.0, 0.0))),
            (0.1, None),
            (0.2, Some(Vector3::new(2.0, 0.0, 0.0))),
            (0.3, None),
            (0.4, None),
            (0.5, None),
            (1.5, Some(Vector3::new(3.0, 0.0, 0.0))),
        ];
        let track = PositionTrack::from_samples(samples);
        assert_relative_eq!(
            track.at(0.05, 0.5).unwrap(),
            Vector3::new(0.5, 0.0, 0.0),
            epsilon = 1e-12
        );
        assert_eq!(track.at(0.8, 0.5), None);
        assert_relative_eq!(
            track.at(0.8, 2.0).unwrap().x,
            2.0 + 0.6 / 1.3,
            epsilon = 1e-12
        );
    }
}
