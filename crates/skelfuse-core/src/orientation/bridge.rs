//! Holes in a recording shorter than a filter's drop-out, bridged as well as
//! the physics allows before the filter runs.
//!
//! A filter integrates each step with the rate of the sample that ends it,
//! so across a hole of h seconds it turns by `ω_after · h`: during fast
//! motion (a kick's shank at 15 rad/s, a forearm swing) the rate changes
//! over the hole and the turn is wrong by tens of degrees, an error whose
//! heading part a 6-axis filter keeps for the rest of the recording. The
//! angular rate of a body segment is smooth at these time scales (its
//! power lies below 10-15 Hz in gait and sport, Winter, *Biomechanics and
//! Motor Control of Human Movement*, 4th ed., ch. 2), so the rate through
//! the hole is interpolated with a cubic Hermite curve on the rates at both
//! edges, with the slope before the hole and the chord's across it (what a
//! live stream knows when the sample after the hole arrives), and the filter steps through synthetic samples at
//! the nominal rate (gyro only: their accelerometer is a gap). The caller
//! keeps only the real samples' orientations.
//!
//! What the interpolation cannot know (a peak of the rate inside the hole)
//! is unbounded, but its scale is the rate's change across the hole: each
//! [`Hole`] carries `h · |ω_after − ω_before| / 2`, the turn by which a
//! constant and a linear rate disagree, so that a caller can re-anchor the
//! orientation after a hole that may have been bridged badly.

use nalgebra::Vector3;

use crate::imu::ImuSample;

/// A recording with its holes filled, and where the real samples are.
#[derive(Debug, Clone, PartialEq)]
pub struct Bridged {
    /// The recording's samples with synthetic ones in its holes, in time order.
    pub samples: Vec<ImuSample>,
    /// `samples[real[i]]` is the recording's sample `i`.
    pub real: Vec<usize>,
    /// The holes filled, in time order.
    pub holes: Vec<Hole>,
}

/// One hole filled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hole {
    /// The samples around it, on the recording's clock, s.
    pub start_s: f64,
    /// Time of the recording's sample after the hole, on the recording's clock, s.
    pub end_s: f64,
    /// The index of the recording's sample after the hole.
    pub after: usize,
    /// The scale of the bridged turn's error (module notes), radians.
    pub uncertainty_rad: f64,
}

/// Holes of more than this many nominal steps (at least two samples lost
/// in a row) are bridged; a single lost sample is within what a filter's
/// step absorbs.
pub const HOLE_STEPS: f64 = 2.5;

/// The bridge as the samples arrive: it holds the last two, and when a
/// sample ends a hole, gives the synthetic samples to feed the filter
/// first. Causal, so that the live engine bridges exactly as offline fusion
/// does: the slope at the hole's far edge is the chord's (the sample after
/// it has not arrived yet).
#[derive(Debug, Clone)]
pub struct HoleBridge {
    step_s: f64,
    min_hole_s: f64,
    max_hole_s: f64,
    before_last: Option<ImuSample>,
    last: Option<ImuSample>,
}

impl HoleBridge {
    /// Bridges holes longer than [`HOLE_STEPS`] nominal steps of `step_s`
    /// and at most `max_hole_s` (the filter's own drop-out limit: beyond
    /// it the orientation is re-started and recovered from the camera).
    pub fn new(step_s: f64, max_hole_s: f64) -> Self {
        Self {
            step_s,
            min_hole_s: HOLE_STEPS * step_s,
            max_hole_s,
            before_last: None,
            last: None,
        }
    }

    /// The hole `sample` ends, with its synthetic samples in time order;
    /// `None` when it ends none. Every sample goes through here in order.
    pub fn before(&mut self, sample: &ImuSample) -> Option<(Hole, Vec<ImuSample>)> {
        let filled = self.last.and_then(|last| self.fill(&last, sample));
        self.before_last = self.last;
        self.last = Some(*sample);
        filled
    }

    fn fill(&self, a: &ImuSample, b: &ImuSample) -> Option<(Hole, Vec<ImuSample>)> {
        let h = b.time_s - a.time_s;
        let finite = |s: &ImuSample| s.gyr.iter().all(|v| v.is_finite());
        let bridgeable = self.step_s > 0.0 && finite(a) && finite(b);
        if !(bridgeable && h > self.min_hole_s && h <= self.max_hole_s) {
            return None;
        }
        let chord = (b.gyr - a.gyr) / h;
        let slope_a = self
            .before_last
            .filter(|p| finite(p) && p.time_s < a.time_s)
            .map_or(chord, |p| (a.gyr - p.gyr) / (a.time_s - p.time_s));
        let n = (h / self.step_s).round() as usize;
        let samples = (1..n)
            .map(|k| {
                let t = a.time_s + h * k as f64 / n as f64;
                let gyr = hermite(a, b, (slope_a, chord), t);
                ImuSample::new(t, Vector3::repeat(f64::NAN), gyr)
            })
            .collect();
        let hole = Hole {
            start_s: a.time_s,
            end_s: b.time_s,
            after: 0,
            uncertainty_rad: 0.5 * h * (b.gyr - a.gyr).norm(),
        };
        Some((hole, samples))
    }
}

/// Every hole of `samples` filled by a [`HoleBridge`]; `None` when there is
/// none (the recording is used as it is).
pub fn bridge_holes(samples: &[ImuSample], step_s: f64, max_hole_s: f64) -> Option<Bridged> {
    let mut bridge = HoleBridge::new(step_s, max_hole_s);
    let mut out: Option<Bridged> = None;
    for (i, sample) in samples.iter().enumerate() {
        if let Some((hole, synthetic)) = bridge.before(sample) {
            let bridged = out.get_or_insert_with(|| Bridged {
                samples: samples[..i].to_vec(),
                real: (0..i).collect(),
                holes: Vec::new(),
            });
            bridged.holes.push(Hole { after: i, ..hole });
            bridged.samples.extend(synthetic);
        }
        if let Some(bridged) = out.as_mut() {
            bridged.real.push(bridged.samples.len());
            bridged.samples.push(*sample);
        }
    }
    out
}

/// The cubic Hermite curve through the edges' rates with their slopes.
fn hermite(
    a: &ImuSample,
    b: &ImuSample,
    (slope_a, slope_b): (Vector3<f64>, Vector3<f64>),
    t: f64,
) -> Vector3<f64> {
    let h = b.time_s - a.time_s;
    let s = (t - a.time_s) / h;
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    a.gyr * h00 + slope_a * (h10 * h) + b.gyr * h01 + slope_b * (h11 * h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn sample(t: f64, gyr: Vector3<f64>) -> ImuSample {
        ImuSample::new(t, Vector3::new(0.0, 0.0, 9.81), gyr)
    }

    /// A rate linear in time is reproduced exactly inside the hole: the edge
    /// slopes (a one-sided difference, the chord) are then exact.
    #[test]
    fn a_linear_rate_is_bridged_exactly_and_real_samples_are_kept() {
        let rate = |t: f64| Vector3::new(2.0 + 3.0 * t, -t, 0.5);
        let times: Vec<f64> = (0..20)
            .map(|k| k as f64 * 0.01)
            .filter(|t| !(0.05..0.15).contains(t))
            .collect();
        let samples: Vec<ImuSample> = times.iter().map(|&t| sample(t, rate(t))).collect();
        let bridged = bridge_holes(&samples, 0.01, 0.25).unwrap();
        assert_eq!(bridged.holes.len(), 1);
        let hole = bridged.holes[0];
        assert_relative_eq!(hole.start_s, 0.04, epsilon = 1e-12);
        assert_relative_eq!(hole.end_s, 0.15, epsilon = 1e-12);
        // The rate changes by (3, -1, 0)·0.11 across it.
        assert_relative_eq!(
            hole.uncertainty_rad,
            0.5 * 0.11 * 0.11 * 10f64.sqrt(),
            epsilon = 1e-12
        );
        assert_eq!(bridged.samples.len(), 20);
        for (i, &j) in bridged.real.iter().enumerate() {
            assert_eq!(bridged.samples[j], samples[i]);
        }
        for s in &bridged.samples {
            assert_relative_eq!(s.gyr, rate(s.time_s), epsilon = 1e-9);
        }
        let synthetic = &bridged.samples[bridged.real[4] + 1];
        assert!(synthetic.acc.iter().all(|v| v.is_nan()));
    }

    #[test]
    fn no_hole_or_a_drop_out_is_left_alone() {
        let samples: Vec<ImuSample> = [0.0, 0.01, 0.02, 0.5, 0.51]
            .iter()
            .map(|&t| sample(t, Vector3::x()))
            .collect();
        // 0.48 s is a drop-out: the filter's to re-start, not a hole.
        assert_eq!(bridge_holes(&samples, 0.01, 0.25), None);
        assert_eq!(bridge_holes(&samples[..3], 0.01, 0.25), None);
    }
}
