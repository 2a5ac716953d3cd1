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

use std::borrow::Borrow;

use nalgebra::Vector3;

use crate::imu::ImuSample;

/// A recording's holes with the synthetic samples that fill them; the
/// recording itself is not copied ([`Bridged::fill`] puts the two together
/// as they are read).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Bridged {
    /// The holes filled, in time order.
    pub holes: Vec<Hole>,
    /// `synthetic[k]` fills `holes[k]`, in time order: the samples to feed
    /// the filter before the recording's sample `holes[k].after`.
    pub synthetic: Vec<Vec<ImuSample>>,
}

impl Bridged {
    /// The recording (`real`, its samples in order) with the synthetic
    /// samples in its holes, in time order.
    pub fn fill<I: Iterator<Item = ImuSample>>(&self, real: I) -> Filled<'_, I> {
        Filled {
            real,
            next_real: 0,
            holes: &self.holes,
            synthetic: &self.synthetic,
            pending: [].iter(),
            synthetic_left: self.synthetic.iter().map(Vec::len).sum(),
        }
    }

    /// `per_sample`, one value for each sample [`Bridged::fill`] gives,
    /// reduced to those of the recording's own samples, in place.
    pub fn keep_real<T>(&self, per_sample: &mut Vec<T>) {
        // Where each hole's synthetic samples sit in the filled order.
        let mut fills =
            self.holes
                .iter()
                .zip(&self.synthetic)
                .scan(0, |before, (hole, synthetic)| {
                    let start = hole.after + *before;
                    *before += synthetic.len();
                    Some(start..start + synthetic.len())
                });
        let mut fill = fills.next();
        let mut at = 0;
        per_sample.retain(|_| {
            while fill.as_ref().is_some_and(|f| at >= f.end) {
                fill = fills.next();
            }
            let synthetic = fill.as_ref().is_some_and(|f| f.contains(&at));
            at += 1;
            !synthetic
        });
    }
}

/// A recording's samples with synthetic ones in its holes, from
/// [`Bridged::fill`].
#[derive(Debug, Clone)]
pub struct Filled<'a, I> {
    real: I,
    /// The index, in the recording, of the next real sample.
    next_real: usize,
    /// The holes still ahead, with their synthetic samples.
    holes: &'a [Hole],
    synthetic: &'a [Vec<ImuSample>],
    /// The current hole's synthetic samples not yet given.
    pending: std::slice::Iter<'a, ImuSample>,
    /// All synthetic samples not yet given, `pending`'s included.
    synthetic_left: usize,
}

impl<I: Iterator<Item = ImuSample>> Iterator for Filled<'_, I> {
    type Item = ImuSample;

    fn next(&mut self) -> Option<ImuSample> {
        loop {
            if let Some(s) = self.pending.next() {
                self.synthetic_left -= 1;
                return Some(*s);
            }
            match (self.holes.split_first(), self.synthetic.split_first()) {
                (Some((hole, holes)), Some((synthetic, rest))) if hole.after == self.next_real => {
                    self.pending = synthetic.iter();
                    self.holes = holes;
                    self.synthetic = rest;
                }
                _ => break,
            }
        }
        let s = self.real.next()?;
        self.next_real += 1;
        Some(s)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let (low, high) = self.real.size_hint();
        let more = self.synthetic_left;
        (low + more, high.and_then(|h| h.checked_add(more)))
    }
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

/// Every hole of `samples` (a recording's samples in order) filled by a
/// [`HoleBridge`]; `None` when there is none (the recording is used as it
/// is).
pub fn bridge_holes<S: Borrow<ImuSample>>(
    samples: impl IntoIterator<Item = S>,
    step_s: f64,
    max_hole_s: f64,
) -> Option<Bridged> {
    let mut bridge = HoleBridge::new(step_s, max_hole_s);
    let mut out = Bridged::default();
    for (i, sample) in samples.into_iter().enumerate() {
        if let Some((hole, synthetic)) = bridge.before(sample.borrow()) {
            out.holes.push(Hole { after: i, ..hole });
            out.synthetic.push(synthetic);
        }
    }
    (!out.holes.is_empty()).then_some(out)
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
        let filled: Vec<ImuSample> = bridged.fill(samples.iter().copied()).collect();
        assert_eq!(filled.len(), 20);
        assert_eq!(
            bridged.fill(samples.iter().copied()).size_hint(),
            (20, Some(20))
        );
        assert!(filled.windows(2).all(|w| w[0].time_s < w[1].time_s));
        for s in &filled {
            assert_relative_eq!(s.gyr, rate(s.time_s), epsilon = 1e-9);
        }
        let synthetic = &filled[5];
        assert!(synthetic.acc.iter().all(|v| v.is_nan()));
        let mut kept = filled.clone();
        bridged.keep_real(&mut kept);
        assert_eq!(kept, samples);
    }

    /// Holes next to each other, at the second sample and before the last:
    /// the synthetic samples go where the recording lacks them, and only
    /// they are taken out again.
    #[test]
    fn holes_at_the_edges_are_filled_and_taken_out_in_order() {
        let times = [0.0, 0.05, 0.06, 0.1, 0.11, 0.2];
        let samples: Vec<ImuSample> = times.iter().map(|&t| sample(t, Vector3::x())).collect();
        let bridged = bridge_holes(&samples, 0.01, 0.25).unwrap();
        let after: Vec<usize> = bridged.holes.iter().map(|h| h.after).collect();
        assert_eq!(after, [1, 3, 5]);
        let filled: Vec<ImuSample> = bridged.fill(samples.iter().copied()).collect();
        let steps: Vec<f64> = filled.iter().map(|s| s.time_s).collect();
        assert_eq!(filled.len(), 21, "{steps:?}");
        assert!(steps.windows(2).all(|w| w[1] - w[0] < 0.0101), "{steps:?}");
        let mut kept = filled;
        bridged.keep_real(&mut kept);
        assert_eq!(kept, samples);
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
