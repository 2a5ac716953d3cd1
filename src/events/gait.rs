//! Gait events and phases from the shank sensors' angular rate: per leg,
//! initial contact (IC) and toe-off (TO), the strides between ICs, and a
//! summary (cadence, stance, swing, knee range of motion).
//!
//! Method: Aminian et al. 2002 (J Biomech 35:689) and Salarian et al. 2004
//! (IEEE TBME 51:1434). The sagittal shank angular velocity has a large
//! positive peak at mid-swing; IC is the first local minimum after it and TO
//! the last local minimum before it. The rate is first low-passed by a
//! zero-phase (forward-backward) first-order filter, written here, that
//! works on each sample's own time so missing samples do not bias it.
//!
//! Sign: the sagittal axis of a shank sensor is its z axis (x down the bone,
//! z medial). Medial is toward the left on the right leg and toward the
//! right on the left leg, so a forward swing is negative z on the right
//! shank and positive z on the left one. [`GaitSettings::forward_sign`]
//! fixes it; `None` detects it from the data: the polarity whose extreme
//! (99th percentile of magnitude) is larger, since mid-swing peaks dominate
//! a walking recording.

use crate::imu::ImuSample;

/// What kind of gait event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GaitKind {
    InitialContact,
    ToeOff,
}

impl GaitKind {
    pub fn as_str(self) -> &'static str {
        match self {
            GaitKind::InitialContact => "initial_contact",
            GaitKind::ToeOff => "toe_off",
        }
    }
}

/// One gait event of one leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitEvent {
    /// Session clock, seconds.
    pub time_s: f64,
    pub kind: GaitKind,
    /// Session time of the swing the event belongs to: its mid-swing peak
    /// of the shank's rate (this module) or the ankle's highest point
    /// ([`super::contacts`]).
    pub swing_peak_s: f64,
}

/// Settings of the detection.
#[derive(Debug, Clone, PartialEq)]
pub struct GaitSettings {
    /// Cut-off of the forward-backward first-order low-pass, Hz.
    pub lowpass_hz: f64,
    /// A mid-swing peak is above this, °/s (Aminian: 50 °/s).
    pub min_mid_swing_dps: f64,
    /// Two mid-swing peaks of one leg are at least this far apart, s.
    pub min_stride_s: f64,
    /// IC and TO are looked for within this of the mid-swing peak, s.
    pub search_s: f64,
    /// +1 or -1 multiplies gyr z into the forward rate; `None`: from the data.
    pub forward_sign: Option<f64>,
}

impl Default for GaitSettings {
    fn default() -> Self {
        Self {
            // The gait's energy is below ~5 Hz; 8 Hz keeps the sharp IC
            // minimum while removing noise and impact ringing.
            lowpass_hz: 8.0,
            min_mid_swing_dps: 50.0,
            min_stride_s: 0.4,
            // Half a typical swing (~0.4 s) plus margin.
            search_s: 0.5,
            forward_sign: None,
        }
    }
}

/// IC and TO of one shank sensor, in time order. `session_time_s[i]` is the
/// session time of `samples[i]`; non-finite samples are skipped.
pub fn gait_events(
    session_time_s: &[f64],
    samples: &[ImuSample],
    settings: &GaitSettings,
) -> Vec<GaitEvent> {
    let (times, raw): (Vec<f64>, Vec<f64>) = session_time_s
        .iter()
        .zip(samples)
        .map(|(&t, s)| (t, s.gyr.z.to_degrees()))
        .filter(|(t, z)| t.is_finite() && z.is_finite())
        .unzip();
    if times.len() < 3 {
        return Vec::new();
    }
    let sign = settings
        .forward_sign
        .unwrap_or_else(|| detect_forward_sign(&raw));
    let forward: Vec<f64> = raw.iter().map(|z| sign * z).collect();
    let rate = zero_phase_lowpass(&times, &forward, settings.lowpass_hz);
    let mut events = Vec::new();
    for peak in mid_swing_peaks(&times, &rate, settings) {
        let (ic, to) = (
            first_minimum_after(&times, &rate, peak, settings.search_s),
            last_minimum_before(&times, &rate, peak, settings.search_s),
        );
        let event = |i: usize, kind| GaitEvent {
            time_s: times[i],
            kind,
            swing_peak_s: times[peak],
        };
        events.extend(to.map(|i| event(i, GaitKind::ToeOff)));
        events.extend(ic.map(|i| event(i, GaitKind::InitialContact)));
    }
    events.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    events
}

/// The sign that makes the larger extreme of z positive: mid-swing is the
/// largest rotation of the shank in walking.
pub fn detect_forward_sign(z_dps: &[f64]) -> f64 {
    let mut values: Vec<f64> = z_dps.iter().copied().filter(|v| v.is_finite()).collect();
    if values.is_empty() {
        return 1.0;
    }
    values.sort_by(f64::total_cmp);
    let at = |q: f64| values[((values.len() - 1) as f64 * q).round() as usize];
    if at(0.99).abs() >= at(0.01).abs() {
        1.0
    } else {
        -1.0
    }
}

/// Forward then backward pass of a first-order low-pass, each step's gain
/// from its own time step (missing samples widen it): no phase lag.
pub fn zero_phase_lowpass(times: &[f64], values: &[f64], cutoff_hz: f64) -> Vec<f64> {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz.max(1e-6));
    let pass = |order: &mut dyn Iterator<Item = usize>, input: &[f64]| {
        let mut out = input.to_vec();
        let mut prev: Option<usize> = None;
        for i in order {
            if let Some(p) = prev {
                let dt = (times[i] - times[p]).abs();
                let alpha = dt / (tau + dt);
                out[i] = out[p] + alpha * (input[i] - out[p]);
            }
            prev = Some(i);
        }
        out
    };
    let forward = pass(&mut (0..values.len()), values);
    pass(&mut (0..values.len()).rev(), &forward)
}

/// Local maxima above the threshold, the largest first within each
/// `min_stride_s` (one mid-swing per stride), in time order.
fn mid_swing_peaks(times: &[f64], rate: &[f64], settings: &GaitSettings) -> Vec<usize> {
    let mut peaks: Vec<usize> = (1..rate.len() - 1)
        .filter(|&i| {
            rate[i] > settings.min_mid_swing_dps && rate[i] >= rate[i - 1] && rate[i] > rate[i + 1]
        })
        .collect();
    peaks.sort_by(|&a, &b| rate[b].total_cmp(&rate[a]));
    let mut kept: Vec<usize> = Vec::new();
    for i in peaks {
        if kept
            .iter()
            .all(|&k| (times[k] - times[i]).abs() >= settings.min_stride_s)
        {
            kept.push(i);
        }
    }
    kept.sort_unstable();
    kept
}

fn is_local_minimum(rate: &[f64], i: usize) -> bool {
    i > 0 && i + 1 < rate.len() && rate[i] <= rate[i - 1] && rate[i] < rate[i + 1]
}

/// IC: the first local minimum after the peak, within `search_s`.
fn first_minimum_after(times: &[f64], rate: &[f64], peak: usize, search_s: f64) -> Option<usize> {
    (peak + 1..rate.len())
        .take_while(|&i| times[i] - times[peak] <= search_s)
        .find(|&i| is_local_minimum(rate, i))
}

/// TO: the last local minimum before the peak, within `search_s`; that is
/// the first one met walking back from the peak.
fn last_minimum_before(times: &[f64], rate: &[f64], peak: usize, search_s: f64) -> Option<usize> {
    (0..peak)
        .rev()
        .take_while(|&i| times[peak] - times[i] <= search_s)
        .find(|&i| is_local_minimum(rate, i))
}

/// One stride of one leg: from an IC to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stride {
    pub start_s: f64,
    pub end_s: f64,
    /// From the IC to the TO within the stride.
    pub stance_s: f64,
    /// From that TO to the next IC.
    pub swing_s: f64,
    /// Range of the knee flexion within the stride, degrees (NaN without data).
    pub knee_rom_deg: f64,
}

/// The strides between consecutive ICs that hold exactly one TO and last
/// less than `max_stride_s` (longer is a pause, not a stride). The knee
/// flexion series `(times, degrees)` gives each stride's range of motion.
pub fn strides(
    events: &[GaitEvent],
    knee_flexion: (&[f64], &[f64]),
    max_stride_s: f64,
) -> Vec<Stride> {
    let ics: Vec<f64> = times_of(events, GaitKind::InitialContact);
    let tos: Vec<f64> = times_of(events, GaitKind::ToeOff);
    ics.windows(2)
        .filter_map(|w| {
            let (start_s, end_s) = (w[0], w[1]);
            let inside: Vec<f64> = tos
                .iter()
                .copied()
                .filter(|&t| t > start_s && t < end_s)
                .collect();
            if inside.len() != 1 || end_s - start_s > max_stride_s {
                return None;
            }
            Some(Stride {
                start_s,
                end_s,
                stance_s: inside[0] - start_s,
                swing_s: end_s - inside[0],
                knee_rom_deg: range_within(knee_flexion, start_s, end_s),
            })
        })
        .collect()
}

fn times_of(events: &[GaitEvent], kind: GaitKind) -> Vec<f64> {
    let mut t: Vec<f64> = events
        .iter()
        .filter(|e| e.kind == kind)
        .map(|e| e.time_s)
        .collect();
    t.sort_by(f64::total_cmp);
    t
}

fn range_within((times, values): (&[f64], &[f64]), start_s: f64, end_s: f64) -> f64 {
    let inside = times
        .iter()
        .zip(values)
        .filter(|(t, v)| **t >= start_s && **t <= end_s && v.is_finite())
        .map(|(_, v)| *v);
    let (lo, hi) = inside.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo <= hi {
        hi - lo
    } else {
        f64::NAN
    }
}

/// The gait of one or both legs in a few numbers; standard deviations are
/// over the strides (NaN with fewer than two).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitSummary {
    pub strides: usize,
    /// Steps (two per stride) per minute.
    pub cadence_steps_per_min: f64,
    pub mean_stride_s: f64,
    pub sd_stride_s: f64,
    pub mean_stance_s: f64,
    pub sd_stance_s: f64,
    pub mean_swing_s: f64,
    pub sd_swing_s: f64,
    /// Stance as a share of the stride, percent.
    pub stance_percent: f64,
    /// Swing as a share of the stride, percent.
    pub swing_percent: f64,
    pub mean_knee_rom_deg: f64,
    pub sd_knee_rom_deg: f64,
}

/// Mean and sample standard deviation of the finite values.
fn mean_sd(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let sd = if v.len() < 2 {
        f64::NAN
    } else {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    (mean, sd)
}

/// The summary of the strides given (of one leg or of both): NaN fields
/// when there is nothing to average.
pub fn gait_summary(strides: &[Stride]) -> GaitSummary {
    let of = |f: &dyn Fn(&Stride) -> f64| mean_sd(strides.iter().map(f));
    let (stride_s, sd_stride_s) = of(&|s| s.end_s - s.start_s);
    let (stance, sd_stance_s) = of(&|s| s.stance_s);
    let (swing, sd_swing_s) = of(&|s| s.swing_s);
    let (rom, sd_rom) = of(&|s| s.knee_rom_deg);
    GaitSummary {
        strides: strides.len(),
        cadence_steps_per_min: 120.0 / stride_s,
        mean_stride_s: stride_s,
        sd_stride_s,
        mean_stance_s: stance,
        sd_stance_s,
        mean_swing_s: swing,
        sd_swing_s,
        stance_percent: 100.0 * stance / stride_s,
        swing_percent: 100.0 * swing / stride_s,
        mean_knee_rom_deg: rom,
        sd_knee_rom_deg: sd_rom,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// Known strides: a dip at TO, a swing peak, a dip at IC; strides of
    /// 1.1 s, stance 0.66 s. Returns samples (with gaps and one NaN), their
    /// times, and the true IC and TO times.
    fn walking(sign: f64) -> (Vec<ImuSample>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let ics: Vec<f64> = (0..8).map(|k| 1.0 + 1.1 * k as f64).collect();
        let tos: Vec<f64> = ics.iter().map(|t| t + 0.66).collect();
        let bump = |t: f64, c: f64, w: f64, a: f64| a * (-((t - c) / w).powi(2)).exp();
        let rate_dps = |t: f64| -> f64 {
            ics.iter()
                .map(|&ic| {
                    let to = ic - 0.44;
                    bump(t, to, 0.04, -120.0)
                        + bump(t, 0.5 * (to + ic), 0.09, 350.0)
                        + bump(t, ic, 0.03, -180.0)
                })
                .sum()
        };
        let mut samples = Vec::new();
        for k in 0..(11.0 * 256.0) as usize {
            // Radio drop-outs: every 37th sample is missing.
            if k % 37 == 5 {
                continue;
            }
            let t = k as f64 / 256.0;
            let z = if k == 1000 {
                f64::NAN
            } else {
                sign * rate_dps(t).to_radians()
            };
            samples.push(ImuSample::new(
                t,
                Vector3::zeros(),
                Vector3::new(0.0, 0.0, z),
            ));
        }
        let times = samples.iter().map(|s| s.time_s + 3.0).collect();
        let shift = |v: &[f64]| v.iter().map(|t| t + 3.0).collect();
        (samples, times, shift(&ics), shift(&tos))
    }

    fn nearest_error(events: &[GaitEvent], kind: GaitKind, truth: f64) -> f64 {
        events
            .iter()
            .filter(|e| e.kind == kind)
            .map(|e| (e.time_s - truth).abs())
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn known_events_are_found_with_either_sign() {
        for sign in [1.0, -1.0] {
            let (samples, times, ics, tos) = walking(sign);
            let events = gait_events(&times, &samples, &GaitSettings::default());
            for &ic in &ics {
                let e = nearest_error(&events, GaitKind::InitialContact, ic);
                assert!(e < 0.012, "sign {sign}: IC {ic} off by {e}");
            }
            for &to in &tos[..tos.len() - 1] {
                // The last TO's swing is cut by the end of the recording.
                let e = nearest_error(&events, GaitKind::ToeOff, to);
                assert!(e < 0.012, "sign {sign}: TO {to} off by {e}");
            }
            let knee_t: Vec<f64> = times.clone();
            let knee: Vec<f64> = knee_t.iter().map(|t| 30.0 * (t * 5.0).sin()).collect();
            let s = strides(&events, (&knee_t, &knee), 2.0);
            assert_eq!(s.len(), 7, "{s:?}");
            let summary = gait_summary(&s);
            assert!((summary.cadence_steps_per_min - 120.0 / 1.1).abs() < 0.5);
            assert!((summary.mean_stance_s - 0.66).abs() < 0.02, "{summary:?}");
            assert!(
                (summary.mean_knee_rom_deg - 60.0).abs() < 1.0,
                "{summary:?}"
            );
        }
    }

    #[test]
    fn empty_and_still_recordings_give_nothing() {
        assert!(gait_events(&[], &[], &GaitSettings::default()).is_empty());
        let still: Vec<ImuSample> = (0..500)
            .map(|k| ImuSample::new(k as f64 / 256.0, Vector3::zeros(), Vector3::zeros()))
            .collect();
        let t: Vec<f64> = still.iter().map(|s| s.time_s).collect();
        assert!(gait_events(&t, &still, &GaitSettings::default()).is_empty());
        let summary = gait_summary(&[]);
        assert!(summary.cadence_steps_per_min.is_nan());
    }

    #[test]
    fn lowpass_has_no_lag() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 / 256.0).collect();
        let v: Vec<f64> = t
            .iter()
            .map(|t| (-((t - 2.0) / 0.2).powi(2)).exp())
            .collect();
        let f = zero_phase_lowpass(&t, &v, 8.0);
        let peak = (0..f.len()).max_by(|&a, &b| f[a].total_cmp(&f[b])).unwrap();
        assert!((t[peak] - 2.0).abs() < 1.5 / 256.0, "{}", t[peak]);
    }
}
