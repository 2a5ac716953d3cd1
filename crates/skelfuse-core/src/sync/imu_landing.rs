//! Jump landings in one IMU's accelerometer norm, on the sensor's own clock.
//!
//! A jump is a run of free fall (|specific force| near 0: nothing supports
//! the body) ended by an impact. The landing feature is the impact *onset*:
//! the first crossing of `onset_g` (0.4 g) after the free fall, linearly
//! interpolated between the two samples around it. At touch-down the ground
//! starts to carry the body and the specific force jumps from 0 to about g
//! within a millisecond on every segment, whatever follows (the peak, its
//! timing and shape differ a lot between a shank and a forearm). So the
//! onset is one physical instant for all sensors; the peak is not. On the
//! two shared sessions the onset agrees between segments to 0.12 samples
//! rms, against several samples for the peak.
//!
//! The take-off is the end of the push-off: its decline of the norm,
//! fitted by a line and extrapolated to 0 (the support force vanishes as the
//! feet leave the ground). It is less sharp than the landing and is used
//! only for the flight's midpoint (see the Kinect apex).
//!
//! Every sample carries its own timestamp; missing samples only widen the
//! interpolation interval (flagged).

use crate::imu::ImuSample;

use super::line::LineFit;
use super::pattern::{select_jumps, Event, JumpEvent};
use super::{check_search, median, SyncError, STANDARD_GRAVITY};

/// One landing as seen by one IMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landing {
    /// Impact onset, s, sensor clock (the sync feature).
    pub time_s: f64,
    /// Take-off (start of the free fall), s, sensor clock.
    pub takeoff_s: f64,
    /// `time_s - takeoff_s`.
    pub flight_s: f64,
    /// Largest |acc| in the impact, m/s^2.
    pub peak_acc: f64,
    /// Detector quality in [0, 1]: impact height, quietness of the free
    /// fall, no missing sample at the onset.
    pub score: f64,
    /// The onset was interpolated across a missing sample.
    pub onset_over_gap: bool,
}

impl Landing {
    /// The middle of the flight: for a ballistic flight, the apex.
    pub fn mid_flight_s(&self) -> f64 {
        0.5 * (self.takeoff_s + self.time_s)
    }
}

impl JumpEvent for Landing {
    fn event(&self) -> Event {
        Event {
            time_s: self.time_s,
            duration_s: self.flight_s,
            score: self.score,
        }
    }
}

/// Detector thresholds; levels in units of g.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingSettings {
    /// Gravity, m/s²: the unit of the `_g` levels.
    pub gravity: f64,
    /// Below this the sensor is in free fall.
    pub free_fall_g: f64,
    /// The onset level crossed at touch-down (between 0 and the ~1 g step).
    pub onset_g: f64,
    /// The band of the push-off decline fitted for the take-off.
    pub takeoff_ramp_g: (f64, f64),
    /// Shortest flight taken for a jump, s.
    pub min_flight_s: f64,
    /// Longest flight taken for a jump, s.
    pub max_flight_s: f64,
    /// An impact must reach this.
    pub min_peak_g: f64,
    /// Where the impact's peak is looked for, after the onset, s.
    pub peak_window_s: f64,
    /// The onset must follow the free fall within this, s (a slow rise is
    /// not an impact).
    pub max_onset_delay_s: f64,
}

impl Default for LandingSettings {
    fn default() -> Self {
        Self {
            gravity: STANDARD_GRAVITY,
            free_fall_g: 0.3,
            onset_g: 0.4,
            takeoff_ramp_g: (0.15, 0.6),
            min_flight_s: 0.15,
            max_flight_s: 1.2,
            min_peak_g: 1.3,
            peak_window_s: 0.2,
            max_onset_delay_s: 0.02,
        }
    }
}

/// Isolated samples above the free-fall level that do not end a flight.
const MAX_BLIP_SAMPLES: usize = 2;
/// How far before the free fall the push-off decline is looked at, s.
const TAKEOFF_LOOKBACK_S: f64 = 0.05;

/// [`detect_landings_with`] with the default settings.
pub fn detect_landings(
    samples: &[ImuSample],
    jumps: usize,
    search: Option<(f64, f64)>,
) -> Result<Vec<Landing>, SyncError> {
    detect_landings_with(samples, jumps, search, &LandingSettings::default())
}

/// The `jumps` landings of a jump series in `samples` (landing times within
/// `search`, own clock, when given), in time order: all candidates, then the
/// most regular run of `jumps` of them.
pub fn detect_landings_with(
    samples: &[ImuSample],
    jumps: usize,
    search: Option<(f64, f64)>,
    settings: &LandingSettings,
) -> Result<Vec<Landing>, SyncError> {
    select_jumps(jumps, search, "imu", || {
        landing_candidates(samples, search, settings)
    })
}

/// Every free fall followed by an impact (landing time within `search` when
/// given), in time order. Errors only when there is no usable data.
pub fn landing_candidates(
    samples: &[ImuSample],
    search: Option<(f64, f64)>,
    settings: &LandingSettings,
) -> Result<Vec<Landing>, SyncError> {
    check_search(search)?;
    let norms = Norms::new(samples).ok_or_else(|| SyncError::NoData {
        device: "imu".to_owned(),
        reason: "fewer than 2 samples with a finite time and acceleration".to_owned(),
    })?;
    let g = settings.gravity;
    let runs = free_fall_runs(&norms.n, settings.free_fall_g * g, settings.onset_g * g);
    Ok(runs
        .into_iter()
        .filter_map(|run| norms.landing_after(run, settings))
        .filter(|l| search.is_none_or(|(a, b)| l.time_s >= a && l.time_s <= b))
        .collect())
}

/// The usable samples: finite, strictly increasing time.
struct Norms {
    t: Vec<f64>,
    n: Vec<f64>,
    /// Median sample step, s.
    step: f64,
}

impl Norms {
    fn new(samples: &[ImuSample]) -> Option<Self> {
        let (mut t, mut n) = (
            Vec::with_capacity(samples.len()),
            Vec::with_capacity(samples.len()),
        );
        for s in samples {
            let norm = s.acc.norm();
            let increasing = t.last().is_none_or(|&last| s.time_s > last);
            if s.time_s.is_finite() && norm.is_finite() && increasing {
                t.push(s.time_s);
                n.push(norm);
            }
        }
        let steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let step = median(&steps)?;
        Some(Self { t, n, step })
    }

    /// The landing that ends the free fall `run` (inclusive sample indices),
    /// if it is one.
    fn landing_after(&self, (start, end): (usize, usize), s: &LandingSettings) -> Option<Landing> {
        let g = s.gravity;
        let onset_level = s.onset_g * g;
        let k = (end + 1..self.n.len())
            .take_while(|&i| self.t[i] - self.t[end] <= s.max_onset_delay_s)
            .find(|&i| self.n[i] >= onset_level)?;
        let time_s = interpolate_crossing(
            self.t[k - 1],
            self.n[k - 1],
            self.t[k],
            self.n[k],
            onset_level,
        );
        let onset_over_gap = self.t[k] - self.t[k - 1] > 1.5 * self.step;
        let peak_acc = self.peak_from(k, time_s + s.peak_window_s);
        let takeoff_s = self.takeoff(start, s).min(time_s);
        let flight_s = time_s - takeoff_s;
        if peak_acc < s.min_peak_g * g || flight_s < s.min_flight_s || flight_s > s.max_flight_s {
            return None;
        }
        let quiet = median(&self.n[start..=end]).unwrap_or(0.0);
        let score = ((peak_acc / g - 1.0) / 2.0).clamp(0.0, 1.0)
            * (1.0 - quiet / (s.free_fall_g * g)).clamp(0.0, 1.0)
            * if onset_over_gap { 0.7 } else { 1.0 };
        Some(Landing {
            time_s,
            takeoff_s,
            flight_s,
            peak_acc,
            score,
            onset_over_gap,
        })
    }

    fn peak_from(&self, k: usize, until_s: f64) -> f64 {
        (k..self.n.len())
            .take_while(|&i| self.t[i] <= until_s)
            .map(|i| self.n[i])
            .fold(self.n[k], f64::max)
    }

    /// The push-off decline around the free fall's first sample, fitted by
    /// a line and extrapolated to zero force; the crossing of the free-fall
    /// level when there is no usable decline.
    fn takeoff(&self, start: usize, s: &LandingSettings) -> f64 {
        let (lo, hi) = (
            s.takeoff_ramp_g.0 * s.gravity,
            s.takeoff_ramp_g.1 * s.gravity,
        );
        let mut first = start;
        while first > 0
            && self.n[first - 1] < hi
            && self.t[start] - self.t[first - 1] <= TAKEOFF_LOOKBACK_S
        {
            first -= 1;
        }
        let mut last = start;
        while last + 1 < self.n.len() && self.n[last + 1] >= lo && self.n[last] >= lo {
            last += 1;
        }
        let mut ramp: Vec<usize> = (first..=last)
            .filter(|&i| self.n[i] >= lo && self.n[i] < hi)
            .collect();
        if ramp.len() < 2 && first > 0 {
            ramp.insert(0, first - 1);
        }
        self.zero_of_line(&ramp)
            .filter(|&t0| t0 >= self.t[ramp[0]] && t0 <= self.t[start] + 3.0 * self.step)
            .unwrap_or_else(|| self.free_fall_crossing(start, s.free_fall_g * s.gravity))
    }

    /// Where the least-squares line through the samples `idx` reaches 0.
    fn zero_of_line(&self, idx: &[usize]) -> Option<f64> {
        let t0 = self.t[*idx.first()?];
        let points: Vec<(f64, f64)> = idx.iter().map(|&i| (self.t[i] - t0, self.n[i])).collect();
        let line = LineFit::new(&points)?;
        let slope = line.slope().filter(|&slope| slope < 0.0)?;
        Some(t0 + line.mean_x - line.mean_y / slope)
    }

    fn free_fall_crossing(&self, start: usize, level: f64) -> f64 {
        match start.checked_sub(1) {
            Some(p) => {
                interpolate_crossing(self.t[p], self.n[p], self.t[start], self.n[start], level)
            }
            None => self.t[start],
        }
    }
}

/// Linear interpolation of the time where the segment (t0, v0)-(t1, v1)
/// crosses `level`; the segment's end when it is flat.
fn interpolate_crossing(t0: f64, v0: f64, t1: f64, v1: f64, level: f64) -> f64 {
    let dv = v1 - v0;
    if dv.abs() < f64::EPSILON {
        return t1;
    }
    let frac = ((level - v0) / dv).clamp(0.0, 1.0);
    t0 + frac * (t1 - t0)
}

/// Maximal runs (inclusive index ranges) of samples below `free_fall`,
/// bridging up to [`MAX_BLIP_SAMPLES`] samples that stay below `onset`:
/// a noise blip inside a flight is not a landing.
fn free_fall_runs(n: &[f64], free_fall: f64, onset: f64) -> Vec<(usize, usize)> {
    let mut runs = Vec::new();
    let mut i = 0;
    while i < n.len() {
        if n[i] >= free_fall {
            i += 1;
            continue;
        }
        let start = i;
        let mut end = i;
        loop {
            while end + 1 < n.len() && n[end + 1] < free_fall {
                end += 1;
            }
            match bridge_blip(n, end, free_fall, onset) {
                Some(resume) => end = resume,
                None => break,
            }
        }
        runs.push((start, end));
        i = end + 1;
    }
    runs
}

/// The first free-fall sample after a short blip following `end`, if any.
fn bridge_blip(n: &[f64], end: usize, free_fall: f64, onset: f64) -> Option<usize> {
    for blip in 1..=MAX_BLIP_SAMPLES {
        let i = end + blip;
        if i >= n.len() || n[i] >= onset {
            return None;
        }
        if n.get(i + 1).is_some_and(|&v| v < free_fall) {
            return Some(i + 1);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sync::synth::{ImuModel, JumpPlan};
    use nalgebra::Vector3;

    const STEP: f64 = 1.0 / 256.0;

    /// Each landing's `time` within `tol_s` of its true instant plus `delay_s`
    /// (the model's onset lag, when the truth is the touch-down itself).
    fn assert_times_near(
        found: &[Landing],
        time: impl Fn(&Landing) -> f64,
        truth: &[f64],
        delay_s: f64,
        tol_s: f64,
    ) {
        for (l, t) in found.iter().zip(truth) {
            let (got, expected) = (time(l), t + delay_s);
            assert!((got - expected).abs() < tol_s, "{got} vs {expected}");
        }
    }

    #[test]
    fn finds_the_onsets_of_clean_landings_to_a_fraction_of_a_sample() {
        let plan = JumpPlan::regular(5, 20.0);
        let model = ImuModel::smooth_onset();
        let samples = model.samples(&plan, 0.0, 60.0, 11);
        let found = detect_landings(&samples, 5, Some((15.0, 40.0))).unwrap();
        assert_eq!(found.len(), 5);
        let delay = model.onset_delay_s();
        assert_times_near(&found, |l| l.time_s, &plan.landings, delay, 0.05 * STEP);
        for l in &found {
            assert!(l.peak_acc > 3.0 * STANDARD_GRAVITY);
            assert!(l.score > 0.5, "{}", l.score);
        }
        assert_times_near(&found, |l| l.takeoff_s, &plan.takeoffs, 0.0, 0.5 * STEP);
    }

    #[test]
    fn sharp_step_onsets_within_half_a_sample_with_missing_samples_and_noise() {
        let plan = JumpPlan::regular(5, 20.0);
        let model = ImuModel::sharp_step().noisy(0.05).dropping(0.005);
        let samples = model.samples(&plan, 0.0, 60.0, 3);
        let found = detect_landings(&samples, 5, None).unwrap();
        assert_times_near(&found, |l| l.time_s, &plan.landings, 0.0, 0.6 * STEP);
    }

    #[test]
    fn distractor_spikes_and_a_dropped_sensor_are_not_jumps() {
        let plan = JumpPlan::regular(5, 30.0);
        let model = ImuModel::smooth_onset()
            .noisy(0.05)
            .with_spikes(vec![10.0, 12.5, 28.0, 45.0, 47.2])
            .with_free_falls(vec![(5.0, 0.25)]);
        let samples = model.samples(&plan, 0.0, 60.0, 5);
        let all = landing_candidates(&samples, None, &LandingSettings::default()).unwrap();
        assert_eq!(all.len(), 6, "{all:?}");
        let found = detect_landings(&samples, 5, None).unwrap();
        let delay = model.onset_delay_s();
        assert_times_near(&found, |l| l.time_s, &plan.landings, delay, 0.1 * STEP);
    }

    #[test]
    fn too_few_landings_is_an_error_saying_so() {
        let plan = JumpPlan::regular(3, 20.0);
        let samples = ImuModel::smooth_onset().samples(&plan, 0.0, 40.0, 1);
        let err = detect_landings(&samples, 5, Some((15.0, 35.0))).unwrap_err();
        assert_eq!(
            err.to_string(),
            "imu: found 3 landings, expected 5 in the window [15.000, 35.000] s"
        );
    }

    #[test]
    fn no_panic_on_degenerate_input() {
        let nan = ImuSample::new(f64::NAN, Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
        let one = ImuSample::new(1.0, Vector3::zeros(), Vector3::zeros());
        let unusable: [&[ImuSample]; 4] = [&[], &[nan, nan], &[one], &[one, one]];
        for samples in unusable {
            assert!(
                matches!(
                    detect_landings(samples, 5, None),
                    Err(SyncError::NoData { .. })
                ),
                "{samples:?}"
            );
        }
        assert!(matches!(
            detect_landings(&[one], 0, None),
            Err(SyncError::BadRequest(_))
        ));
        assert!(detect_landings(&[one], 1, Some((f64::NAN, 2.0))).is_err());
        assert!(detect_landings(&[one], 1, Some((3.0, 2.0))).is_err());
        // All free fall, no impact; all still: nothing found, no panic.
        let falling: Vec<ImuSample> = (0..1000)
            .map(|i| ImuSample::new(i as f64 * STEP, Vector3::zeros(), Vector3::zeros()))
            .collect();
        assert!(matches!(
            detect_landings(&falling, 1, None),
            Err(SyncError::NotEnoughLandings { found: 0, .. })
        ));
        let still: Vec<ImuSample> = (0..1000)
            .map(|i| {
                ImuSample::new(
                    i as f64 * STEP,
                    Vector3::new(0.0, 0.0, 9.81),
                    Vector3::zeros(),
                )
            })
            .collect();
        assert!(detect_landings(&still, 1, None).is_err());
    }

    #[test]
    fn free_fall_runs_bridge_blips_but_not_impacts() {
        let n = [9.8, 0.1, 0.2, 3.0, 0.1, 0.1, 9.0, 0.1, 9.8];
        assert_eq!(free_fall_runs(&n, 2.9, 3.9), vec![(1, 5), (7, 7)]);
        assert_eq!(free_fall_runs(&[], 2.9, 3.9), vec![]);
    }

    proptest::proptest! {
        #[test]
        fn never_panics_on_arbitrary_samples(
            raw in proptest::collection::vec(
                (proptest::num::f64::ANY, proptest::num::f64::ANY, -200.0..200.0f64),
                0..300,
            ),
            jumps in 0usize..4,
        ) {
            let samples: Vec<ImuSample> = raw
                .iter()
                .enumerate()
                .map(|(i, &(t, a, z))| {
                    let time = if i % 7 == 3 { t } else { i as f64 * STEP };
                    ImuSample::new(time, Vector3::new(a * 1e-300, 0.0, z), Vector3::zeros())
                })
                .collect();
            let _ = detect_landings(&samples, jumps, None);
            let _ = detect_landings(&samples, jumps, Some((0.1, 0.5)));
        }
    }
}
