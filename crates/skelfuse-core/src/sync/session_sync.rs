//! [`synchronise`]: every device's clock map onto the session clock from the
//! jumps, and what was noticed on the way.
//!
//! 1. The clock sensor's landings are found in the manifest's window (its
//!    own time is the session time): the reference jumps.
//! 2. Every other IMU: all landing candidates of its whole recording (its
//!    offset is unknown, tens of seconds), the shift that lays them on the
//!    reference pattern, then the clock fit on the matched landings.
//! 3. The Kinect: its flight apexes matched, the same way, to the reference
//!    jumps' mid-flights (ballistic flights are symmetric about the apex),
//!    since a torso's touch-down is not sharp at 30 Hz (see `kinect_jump`).
//!
//! Each fit drops, one at a time, a jump whose residual exceeds the device's
//! outlier bound (a landing that did not fit), and says so.
//!
//! What the Kinect map means: it maps a frame's timestamp to the session
//! time of the body pose the frame *shows*. A tracker that smooths or lags
//! (NiTE's smoothing is an exponential filter) shows the pose late, and no
//! data-driven sync can tell that lag from a clock offset: the map includes
//! it, which is what fusion wants (Kinect poses aligned with the IMUs'). A
//! known latency can be given ([`SyncSettings::kinect_latency_s`]) to get
//! the camera's clock itself instead.

use std::ops::Range;

use crate::imu::ImuSample;
use crate::skeleton::KinectFrame;

use super::clock::{fit_clock_with, ClockFit, ClockMap, DriftRule};
use super::imu_landing::{detect_landings_with, landing_candidates, Landing, LandingSettings};
use super::kinect_jump::{kinect_jump_candidates, KinectJump, KinectJumpSettings};
use super::pattern::{match_reference, Event, JumpEvent, PatternMatch};
use super::{check_jumps, check_search, SyncError, SyncWarning};

/// The largest clock drift a device may have, as a rate: crystal oscillators
/// are specified at ±20-50 ppm, and temperature adds tens more; 500 ppm is
/// beyond any working device.
const MAX_DRIFT: f64 = 500e-6;

/// Fewer flight frames than this are worth a warning: a full flight has
/// 10-12 at 30 Hz.
const FEW_FLIGHT_FRAMES: usize = 8;

/// The Kinect's name in results and errors.
const KINECT: &str = "kinect";

/// One IMU's samples, on its own clock.
#[derive(Debug, Clone, Copy)]
pub struct SensorData<'a> {
    /// The sensor's name, as in the manifest.
    pub name: &'a str,
    /// Its samples in time order, time on its own clock.
    pub samples: &'a [ImuSample],
}

/// What to synchronise.
#[derive(Debug, Clone)]
pub struct SyncRequest<'a> {
    /// The IMUs, the clock sensor among them.
    pub sensors: Vec<SensorData<'a>>,
    /// The sensor whose clock is the session clock.
    pub clock: &'a str,
    /// The camera frames, time on the camera's own clock; `None`: no camera to
    /// synchronise.
    pub kinect: Option<&'a [KinectFrame]>,
    /// How many jumps the subject made (in each window).
    pub jumps: usize,
    /// Session-clock intervals containing the jumps, in time order; empty:
    /// one series of jumps, searched for in the whole recording. Jumps in
    /// several places (start and end of a long recording) pin each clock's
    /// drift.
    pub windows: Vec<(f64, f64)>,
}

/// Tuning of the whole step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyncSettings {
    /// How landings are found in an IMU's accelerometer.
    pub landing: LandingSettings,
    /// How jumps are found in the camera's skeleton.
    pub kinect: KinectJumpSettings,
    /// Drift rule for the IMUs (onset timing noise ~0.1-0.2 samples).
    pub imu_drift: DriftRule,
    /// Drift rule for the Kinect (apex timing noise a few ms).
    pub kinect_drift: DriftRule,
    /// How far a device's event may lie from the reference pattern after
    /// the shift, s.
    pub match_tolerance_s: f64,
    /// A landing whose residual exceeds this is left out, s.
    pub imu_outlier_s: f64,
    /// A camera jump whose residual exceeds this is left out, s.
    pub kinect_outlier_s: f64,
    /// A device must show at least this many of the jumps (or all of them,
    /// when fewer were made): a jump one stream missed (a radio drop-out,
    /// the camera losing the body) or that nobody made is a normal
    /// condition, and three matched jumps still pin an offset without
    /// ambiguity (two intervals of a person's jump rhythm).
    pub min_matched: usize,
    /// A known tracker latency, s: subtracted so that the Kinect map is the
    /// camera clock's own (0: the map aligns the poses, see the module doc).
    pub kinect_latency_s: f64,
}

impl Default for SyncSettings {
    fn default() -> Self {
        Self {
            landing: LandingSettings::default(),
            kinect: KinectJumpSettings::default(),
            imu_drift: DriftRule::default(),
            kinect_drift: DriftRule {
                timing_noise_s: 2e-3,
                ..DriftRule::default()
            },
            match_tolerance_s: 0.1,
            imu_outlier_s: 0.006,
            kinect_outlier_s: 0.02,
            min_matched: 3,
            kinect_latency_s: 0.0,
        }
    }
}

/// One device event matched to a reference jump.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingMatch {
    /// Index of the reference jump.
    pub jump: usize,
    /// The event on the device's clock, s.
    pub own_s: f64,
    /// The reference instant it was matched to, session clock, s.
    pub session_s: f64,
    /// `session_s - map.to_session(own_s)`.
    pub residual_s: f64,
    /// Whether it entered the fit.
    pub used: bool,
}

/// One device's synchronisation. `E` is its event type ([`Landing`] for an
/// IMU, [`KinectJump`] for the Kinect).
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceSync<E> {
    /// The device's name: a sensor's manifest name, or `kinect`.
    pub name: String,
    /// Own time to session time: `fit.map`, or the motion's refinement of
    /// it ([`SyncResult::motion`]).
    pub map: ClockMap,
    /// The clock map fitted to the matched jumps, with its residuals.
    pub fit: ClockFit,
    /// Per reference jump, the device's event when it has one.
    pub events: Vec<Option<E>>,
    /// The device's events matched to reference jumps.
    pub matches: Vec<LandingMatch>,
    /// What looked wrong in this device's synchronisation.
    pub warnings: Vec<SyncWarning>,
}

/// Every device's clock map.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncResult {
    /// The name of the sensor whose clock is the session clock.
    pub clock: String,
    /// How many jumps the manifest announced (in each window).
    pub jumps_announced: usize,
    /// The reference jumps of each window: index ranges into
    /// `landings_session_s`, in time order.
    pub windows: Vec<std::ops::Range<usize>>,
    /// The reference jumps' landings, session clock, s.
    pub landings_session_s: Vec<f64>,
    /// Their flight midpoints, session clock, s.
    pub mid_flights_session_s: Vec<f64>,
    /// In the request's order, the clock sensor included (identity map).
    pub sensors: Vec<DeviceSync<Landing>>,
    /// The camera's synchronisation; `None` when there was no camera.
    pub kinect: Option<DeviceSync<KinectJump>>,
    /// The drifts the whole recording's motion showed, when they were
    /// looked for ([`super::motion`]); the maps above then hold them
    /// where they were applied.
    pub motion: Option<super::motion::MotionClocks>,
    /// Each shank's and forearm's clock moved onto its parent segment's
    /// through their hinge, after the rest ([`super::motion::hinge_alignments`]).
    pub hinge_alignments: Vec<super::motion::HingeAlignment>,
}

impl SyncResult {
    /// The synchronisation of the sensor named `name`, if there is one.
    pub fn sensor(&self, name: &str) -> Option<&DeviceSync<Landing>> {
        self.sensors.iter().find(|s| s.name == name)
    }

    /// Every warning, with the device it is about.
    pub fn warnings(&self) -> Vec<(&str, &SyncWarning)> {
        let imus = self
            .sensors
            .iter()
            .flat_map(|s| s.warnings.iter().map(|w| (s.name.as_str(), w)));
        let kinect = self
            .kinect
            .iter()
            .flat_map(|k| k.warnings.iter().map(|w| (k.name.as_str(), w)));
        imus.chain(kinect).collect()
    }
}

/// Synchronises every sensor and the Kinect on the clock sensor's jumps.
pub fn synchronise(
    req: &SyncRequest<'_>,
    settings: &SyncSettings,
) -> Result<SyncResult, SyncError> {
    let clock = validate(req)?;
    let searches: Vec<Option<(f64, f64)>> = match req.windows.is_empty() {
        true => vec![None],
        false => req.windows.iter().copied().map(Some).collect(),
    };
    let mut reference = Vec::new();
    let mut windows = Vec::new();
    for search in searches {
        let found = reference_landings(&clock, req.jumps, search, settings)
            .map_err(|e| e.for_device(&sensor_label(clock.name)))?;
        windows.push(reference.len()..reference.len() + found.len());
        reference.extend(found);
    }
    let landings: Vec<f64> = reference.iter().map(|l| l.time_s).collect();
    let mids: Vec<f64> = reference.iter().map(Landing::mid_flight_s).collect();
    use rayon::prelude::*;
    // Each device's landings are searched in its own whole recording: the
    // devices side by side. Errors are kept in sensor order, so the one
    // reported is the first sensor's, as one after the other would.
    let (sensors, kinect) = rayon::join(
        || {
            req.sensors
                .par_iter()
                .map(|s| {
                    if s.name == clock.name {
                        Ok(clock_sensor_sync(s.name, &reference))
                    } else {
                        sync_sensor(s, &landings, &windows, req.jumps, settings)
                    }
                })
                .collect::<Vec<_>>()
        },
        || {
            req.kinect
                .map(|frames| sync_kinect(frames, &mids, &windows, req.jumps, settings))
        },
    );
    let sensors = sensors.into_iter().collect::<Result<Vec<_>, _>>()?;
    let kinect = kinect.transpose()?;
    Ok(SyncResult {
        clock: clock.name.to_owned(),
        jumps_announced: req.jumps,
        windows,
        landings_session_s: landings,
        mid_flights_session_s: mids,
        sensors,
        kinect,
        motion: None,
        hinge_alignments: Vec::new(),
    })
}

fn validate<'a>(req: &SyncRequest<'a>) -> Result<SensorData<'a>, SyncError> {
    check_jumps(req.jumps)?;
    for &window in &req.windows {
        check_search(Some(window))?;
    }
    for (i, s) in req.sensors.iter().enumerate() {
        if req.sensors[..i].iter().any(|o| o.name == s.name) {
            return Err(SyncError::BadRequest(format!(
                "sensor {} given twice",
                s.name
            )));
        }
    }
    req.sensors
        .iter()
        .copied()
        .find(|s| s.name == req.clock)
        .ok_or_else(|| {
            let names: Vec<&str> = req.sensors.iter().map(|s| s.name).collect();
            SyncError::BadRequest(format!(
                "clock sensor {} is not among the sensors [{}]",
                req.clock,
                names.join(", ")
            ))
        })
}

/// The clock sensor's jumps in the window: the announced number, or as many
/// as it shows when it missed some (at least [`SyncSettings::min_matched`]).
fn reference_landings(
    clock: &SensorData<'_>,
    jumps: usize,
    search: Option<(f64, f64)>,
    settings: &SyncSettings,
) -> Result<Vec<Landing>, SyncError> {
    match detect_landings_with(clock.samples, jumps, search, &settings.landing) {
        Err(SyncError::NotEnoughLandings { found, .. })
            if found >= settings.min_matched.min(jumps) && found > 0 =>
        {
            detect_landings_with(clock.samples, found, search, &settings.landing)
        }
        other => other,
    }
}

fn sensor_label(name: &str) -> String {
    format!("sensor {name}")
}

fn clock_sensor_sync(name: &str, reference: &[Landing]) -> DeviceSync<Landing> {
    let matches = reference
        .iter()
        .enumerate()
        .map(|(jump, l)| LandingMatch {
            jump,
            own_s: l.time_s,
            session_s: l.time_s,
            residual_s: 0.0,
            used: true,
        })
        .collect();
    let events: Vec<Option<Landing>> = reference.iter().copied().map(Some).collect();
    let warnings = gap_warnings(&events);
    DeviceSync {
        name: name.to_owned(),
        map: ClockMap::IDENTITY,
        fit: ClockFit {
            map: ClockMap::IDENTITY,
            residuals_s: vec![0.0; reference.len()],
            rms_residual_s: 0.0,
            rate_fitted: false,
            rate_std_error: 0.0,
        },
        events,
        matches,
        warnings,
    }
}

/// What differs between the devices once their candidates are found.
struct DeviceRules<'a> {
    name: &'a str,
    /// How errors name the device.
    label: &'a str,
    drift: &'a DriftRule,
    outlier_s: f64,
}

fn sync_sensor(
    sensor: &SensorData<'_>,
    reference: &[f64],
    windows: &[Range<usize>],
    jumps: usize,
    settings: &SyncSettings,
) -> Result<DeviceSync<Landing>, SyncError> {
    let label = sensor_label(sensor.name);
    let candidates = landing_candidates(sensor.samples, None, &settings.landing)
        .map_err(|e| e.for_device(&label))?;
    let rules = DeviceRules {
        name: sensor.name,
        label: &label,
        drift: &settings.imu_drift,
        outlier_s: settings.imu_outlier_s,
    };
    // Touch-down is one instant for every IMU: no lag to the reference.
    sync_device(
        &rules,
        &candidates,
        (reference, windows),
        jumps,
        settings,
        |landing| landing,
        gap_warnings,
    )
}

fn sync_kinect(
    frames: &[KinectFrame],
    mids: &[f64],
    windows: &[Range<usize>],
    jumps: usize,
    settings: &SyncSettings,
) -> Result<DeviceSync<KinectJump>, SyncError> {
    let candidates =
        kinect_jump_candidates(frames, None, &settings.kinect).map_err(|e| e.for_device(KINECT))?;
    let rules = DeviceRules {
        name: KINECT,
        label: KINECT,
        drift: &settings.kinect_drift,
        outlier_s: settings.kinect_outlier_s,
    };
    // The frame showing the apex is stamped `latency` after it happened.
    sync_device(
        &rules,
        &candidates,
        (mids, windows),
        jumps,
        settings,
        |mid| mid + settings.kinect_latency_s,
        few_frames_warnings,
    )
}

/// One device's candidates matched to the `reference` jumps and its clock
/// fitted on them: each matched event's own time (its [`JumpEvent`] time)
/// against `session_s` of its reference instant.
fn sync_device<E: JumpEvent>(
    rules: &DeviceRules<'_>,
    candidates: &[E],
    (reference, windows): (&[f64], &[Range<usize>]),
    jumps: usize,
    settings: &SyncSettings,
    session_s: impl Fn(f64) -> f64,
    event_warnings: impl Fn(&[Option<E>]) -> Vec<SyncWarning>,
) -> Result<DeviceSync<E>, SyncError> {
    let events: Vec<Event> = candidates.iter().map(E::event).collect();
    let matched = matched_events(reference, windows, &events, jumps, rules.label, settings)?;
    let per_jump: Vec<Option<E>> = matched
        .pairs
        .iter()
        .map(|p| p.map(|j| candidates[j]))
        .collect();
    let targets: Vec<Option<(f64, f64)>> = per_jump
        .iter()
        .zip(reference)
        .map(|(e, &r)| e.map(|e| (e.event().time_s, session_s(r))))
        .collect();
    let mut device = fit_device(rules, &targets)?;
    device.warnings.extend(event_warnings(&per_jump));
    device.warnings.extend(ambiguity(&matched));
    Ok(DeviceSync {
        events: per_jump,
        ..device
    })
}

/// The pattern match, or the error saying how many jumps the device showed.
/// Each window's jumps are matched on their own: over a long recording the
/// clocks drift apart by more than the match's tolerance, so one shift
/// cannot hold for all. A later window's shift must stay within the drift
/// a clock can have ([`MAX_DRIFT`]) of the first's.
fn matched_events(
    reference: &[f64],
    windows: &[Range<usize>],
    events: &[Event],
    jumps: usize,
    label: &str,
    settings: &SyncSettings,
) -> Result<PatternMatch, SyncError> {
    // With jumps in several windows, first the shift that lays the whole
    // pattern on the device's events, with a tolerance as wide as the drift
    // a clock can have over the recording: a window's rhythm alone may match
    // another window's jumps as well.
    let span = reference.last().copied().unwrap_or(0.0) - reference.first().copied().unwrap_or(0.0);
    let coarse = match windows.len() > 1 {
        true => match_reference(
            reference,
            events,
            settings.match_tolerance_s + MAX_DRIFT * span,
        )
        .map(|m| m.shift_s),
        false => None,
    };
    let mut matched: Option<PatternMatch> = None;
    for window in windows {
        let group = &reference[window.clone()];
        // Only the events the coarse shift puts near this window's jumps.
        let nearby: Vec<(usize, Event)> = match coarse {
            None => events.iter().copied().enumerate().collect(),
            Some(shift) => {
                let reach = MAX_DRIFT * span + settings.match_tolerance_s;
                events
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|(_, e)| group.iter().any(|r| (e.time_s + shift - r).abs() <= reach))
                    .collect()
            }
        };
        let candidates: Vec<Event> = nearby.iter().map(|(_, e)| *e).collect();
        let Some(mut part) = match_reference(group, &candidates, settings.match_tolerance_s) else {
            continue;
        };
        for pair in part.pairs.iter_mut() {
            *pair = pair.map(|j| nearby[j].0);
        }
        matched = Some(match matched {
            None => {
                let mut pairs = vec![None; window.start];
                pairs.extend(part.pairs);
                PatternMatch { pairs, ..part }
            }
            Some(mut so_far) => {
                let elapsed = reference[window.start] - reference[0];
                let plausible = (part.shift_s - so_far.shift_s).abs()
                    <= MAX_DRIFT * elapsed + settings.match_tolerance_s;
                so_far.pairs.resize(window.start, None);
                match plausible {
                    true => so_far.pairs.extend(part.pairs),
                    false => so_far.pairs.extend(vec![None; window.len()]),
                }
                so_far.ambiguous_shift_s = so_far.ambiguous_shift_s.or(part.ambiguous_shift_s);
                so_far
            }
        });
    }
    if let Some(m) = matched.as_mut() {
        m.pairs.resize(reference.len(), None);
    }
    let found = matched.as_ref().map_or(0, PatternMatch::matched);
    let needed = settings.min_matched.min(reference.len()).max(1);
    match matched {
        Some(m) if found >= needed => Ok(m),
        _ => Err(SyncError::NotEnoughLandings {
            device: label.to_owned(),
            found,
            expected: jumps,
            scope: "in its recording".to_owned(),
        }),
    }
}

/// The clock fit on `(own, session)` per jump, dropping the worst jump while
/// it is off by more than the device's outlier bound and more than two
/// remain.
fn fit_device<E>(
    rules: &DeviceRules<'_>,
    targets: &[Option<(f64, f64)>],
) -> Result<DeviceSync<E>, SyncError> {
    let (rule, outlier_s) = (rules.drift, rules.outlier_s);
    let mut used: Vec<bool> = targets.iter().map(Option::is_some).collect();
    let mut warnings: Vec<SyncWarning> = targets
        .iter()
        .enumerate()
        .filter(|(_, t)| t.is_none())
        .map(|(jump, _)| SyncWarning::LandingMissing { jump })
        .collect();
    loop {
        let fit = fit_used(targets, &used, rule)?;
        let worst = worst_used(targets, &used, &fit.map);
        match worst {
            Some((jump, residual_s))
                if residual_s.abs() > outlier_s && used.iter().filter(|u| **u).count() > 2 =>
            {
                used[jump] = false;
                warnings.push(SyncWarning::LandingRejected { jump, residual_s });
            }
            _ => {
                warnings.extend(drift_warning(targets, &used, &fit, rule));
                return Ok(DeviceSync {
                    name: rules.name.to_owned(),
                    map: fit.map,
                    matches: matches(targets, &used, &fit.map),
                    fit,
                    events: Vec::new(),
                    warnings,
                });
            }
        }
    }
}

fn used_pairs(targets: &[Option<(f64, f64)>], used: &[bool]) -> (Vec<f64>, Vec<f64>) {
    targets
        .iter()
        .zip(used)
        .filter_map(|(t, &u)| t.filter(|_| u))
        .unzip()
}

fn fit_used(
    targets: &[Option<(f64, f64)>],
    used: &[bool],
    rule: &DriftRule,
) -> Result<ClockFit, SyncError> {
    let (own, session) = used_pairs(targets, used);
    fit_clock_with(&own, &session, rule)
}

fn worst_used(
    targets: &[Option<(f64, f64)>],
    used: &[bool],
    map: &ClockMap,
) -> Option<(usize, f64)> {
    targets
        .iter()
        .enumerate()
        .filter(|(i, _)| used[*i])
        .filter_map(|(i, t)| t.map(|(own, session)| (i, session - map.to_session(own))))
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
}

fn matches(targets: &[Option<(f64, f64)>], used: &[bool], map: &ClockMap) -> Vec<LandingMatch> {
    targets
        .iter()
        .enumerate()
        .filter_map(|(jump, t)| {
            t.map(|(own_s, session_s)| LandingMatch {
                jump,
                own_s,
                session_s,
                residual_s: session_s - map.to_session(own_s),
                used: used[jump],
            })
        })
        .collect()
}

/// Why the rate is 1, when it is.
fn drift_warning(
    targets: &[Option<(f64, f64)>],
    used: &[bool],
    fit: &ClockFit,
    rule: &DriftRule,
) -> Option<SyncWarning> {
    if fit.rate_fitted {
        return None;
    }
    let (own, session) = used_pairs(targets, used);
    match ClockFit::free_rate(&own, &session) {
        Some(rate) if (rate - 1.0).abs() > rule.max_drift => {
            Some(SyncWarning::ImplausibleRate { rate })
        }
        _ => Some(SyncWarning::RateNotObservable {
            rate_std_error_ppm: fit.rate_std_error * 1e6,
        }),
    }
}

fn gap_warnings(landings: &[Option<Landing>]) -> Vec<SyncWarning> {
    landings
        .iter()
        .enumerate()
        .filter(|(_, l)| l.is_some_and(|l| l.onset_over_gap))
        .map(|(jump, _)| SyncWarning::OnsetOverGap { jump })
        .collect()
}

fn few_frames_warnings(jumps: &[Option<KinectJump>]) -> Vec<SyncWarning> {
    jumps
        .iter()
        .enumerate()
        .filter_map(|(jump, k)| {
            k.filter(|k| k.frames_used < FEW_FLIGHT_FRAMES)
                .map(|k| SyncWarning::FewFlightFrames {
                    jump,
                    frames: k.frames_used,
                })
        })
        .collect()
}

fn ambiguity(m: &PatternMatch) -> Option<SyncWarning> {
    m.ambiguous_shift_s
        .map(|other_shift_s| SyncWarning::AmbiguousMatch { other_shift_s })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sync::synth::{Clock, ImuModel, JumpPlan, KinectModel};

    #[test]
    fn a_rate_beyond_the_callers_drift_limit_is_called_implausible() {
        // 500 ppm, exactly timed: within the default limit (1000 ppm), so
        // the default rule fits it; a caller's 100 ppm limit refuses it,
        // and the warning must say it was implausible by that limit.
        let targets: Vec<Option<(f64, f64)>> = (0..5)
            .map(|k| {
                let own = 10.0 + 30.0 * k as f64;
                Some((own, 2.0 + own * 1.0005))
            })
            .collect();
        let used = vec![true; targets.len()];
        let strict = DriftRule {
            max_drift: 1e-4,
            ..DriftRule::default()
        };
        let fit = fit_used(&targets, &used, &strict).unwrap();
        assert!(!fit.rate_fitted);
        assert!(matches!(
            drift_warning(&targets, &used, &fit, &strict),
            Some(SyncWarning::ImplausibleRate { .. })
        ));
        let fit = fit_used(&targets, &used, &DriftRule::default()).unwrap();
        assert!(fit.rate_fitted, "{fit:?}");
        assert_eq!(
            drift_warning(&targets, &used, &fit, &DriftRule::default()),
            None
        );
    }

    const STEP: f64 = 1.0 / 256.0;
    const FRAME: f64 = 1.0 / 30.0;

    /// Session clock = clock of "T"; the truth maps own -> session.
    struct Scene {
        plan: JumpPlan,
        t_clock: Clock,
        clocks: Vec<(&'static str, Clock)>,
        kinect_clock: Clock,
        samples: Vec<Vec<ImuSample>>,
        frames: Vec<KinectFrame>,
    }

    impl Scene {
        fn new(seed: u64) -> Self {
            let plan = JumpPlan::regular(5, 20.0);
            let t_clock = Clock {
                offset_s: 36.2444,
                rate: 1.0 - 27e-6,
            };
            let clocks = vec![
                ("T", t_clock),
                (
                    "RA",
                    Clock {
                        offset_s: 23.53,
                        rate: 1.0 + 55e-6,
                    },
                ),
                (
                    "LS",
                    Clock {
                        offset_s: 11.007,
                        rate: 1.0 + 38e-6,
                    },
                ),
                (
                    "RT",
                    Clock {
                        offset_s: 12.4,
                        rate: 1.0 - 43e-6,
                    },
                ),
            ];
            let kinect_clock = Clock {
                offset_s: 31.62,
                rate: 1.0 + 7e-6,
            };
            let samples = clocks
                .iter()
                .enumerate()
                .map(|(i, (_, c))| {
                    ImuModel::smooth_onset()
                        .noisy(0.05)
                        .dropping(0.004)
                        .with_peak_g(3.0 + i as f64)
                        .with_spikes(vec![40.0, 42.1, 44.3])
                        .on_clock(*c)
                        .samples(&plan, 0.2, 55.0, seed + i as u64)
                })
                .collect();
            let frames = KinectModel::realistic()
                .on_clock(kinect_clock)
                .frames(&plan, 11.0, 54.0, seed);
            Self {
                plan,
                t_clock,
                clocks,
                kinect_clock,
                samples,
                frames,
            }
        }

        fn request(&self) -> SyncRequest<'_> {
            let window = (self.t_clock.own(17.5), self.t_clock.own(33.0));
            SyncRequest {
                sensors: self
                    .clocks
                    .iter()
                    .zip(&self.samples)
                    .map(|((name, _), s)| SensorData { name, samples: s })
                    .collect(),
                clock: "T",
                kinect: Some(&self.frames),
                jumps: 5,
                windows: vec![window],
            }
        }

        /// Estimated minus true session time of a device's own time.
        fn error_s(&self, map: &ClockMap, clock: &Clock, own: f64) -> f64 {
            map.to_session(own) - self.t_clock.own(clock.true_time(own))
        }
    }

    /// Jumps at the start and twenty minutes later: each window matched on
    /// its own, and the two pin every clock's drift (here ±55 ppm, 66 ms
    /// apart over the recording) to a fraction of a sample everywhere.
    #[test]
    fn jumps_in_two_windows_pin_the_drift() {
        let (start, later) = (JumpPlan::regular(5, 20.0), JumpPlan::regular(5, 1220.0));
        let plan = JumpPlan {
            takeoffs: [start.takeoffs.clone(), later.takeoffs.clone()].concat(),
            landings: [start.landings.clone(), later.landings.clone()].concat(),
        };
        let t_clock = Clock {
            offset_s: 36.2444,
            rate: 1.0 - 27e-6,
        };
        let ra_clock = Clock {
            offset_s: 23.53,
            rate: 1.0 + 55e-6,
        };
        let kinect_clock = Clock {
            offset_s: 31.62,
            rate: 1.0 + 7e-6,
        };
        let model = |c: Clock| ImuModel::smooth_onset().noisy(0.05).on_clock(c);
        let t = model(t_clock).samples(&plan, 0.2, 1240.0, 1);
        let ra = model(ra_clock).samples(&plan, 0.2, 1240.0, 2);
        let frames = KinectModel::realistic()
            .on_clock(kinect_clock)
            .frames(&plan, 11.0, 1240.0, 3);
        let window = |a: f64, b: f64| (t_clock.own(a), t_clock.own(b));
        let req = SyncRequest {
            sensors: vec![
                SensorData {
                    name: "T",
                    samples: &t,
                },
                SensorData {
                    name: "RA",
                    samples: &ra,
                },
            ],
            clock: "T",
            kinect: Some(&frames),
            jumps: 5,
            windows: vec![window(17.5, 33.0), window(1217.5, 1233.0)],
        };
        let result = synchronise(&req, &SyncSettings::default()).unwrap();
        assert_eq!(result.windows, vec![0..5, 5..10]);
        let sync = result.sensor("RA").unwrap();
        assert!(sync.fit.rate_fitted, "{:?}", sync.warnings);
        let true_rate = t_clock.rate / ra_clock.rate;
        let ppm = (sync.map.rate - true_rate) * 1e6;
        assert!(ppm.abs() < 1.0, "rate off by {ppm} ppm");
        let error_s = |map: &ClockMap, clock: &Clock, own: f64| {
            map.to_session(own) - t_clock.own(clock.true_time(own))
        };
        for &l in &plan.landings {
            let e = error_s(&sync.map, &ra_clock, ra_clock.own(l));
            assert!(e.abs() < 0.2 * STEP, "RA at {l}: {e}");
        }
        let kinect = result.kinect.as_ref().unwrap();
        for &m in &plan.mid_flights() {
            let e = error_s(&kinect.map, &kinect_clock, kinect_clock.own(m));
            assert!(e.abs() < 0.1 * FRAME, "kinect at {m}: {e}");
        }
    }

    #[test]
    fn recovers_every_clock_to_a_fraction_of_a_sample_and_frame() {
        let scene = Scene::new(7);
        let result = synchronise(&scene.request(), &SyncSettings::default()).unwrap();
        assert_eq!(result.clock, "T");
        for ((name, clock), sync) in scene.clocks.iter().zip(&result.sensors) {
            assert_eq!(&sync.name, name);
            // Rate 1 over 11 s of jumps: up to 82 ppm relative drift leaves
            // +-0.45 ms at the first and last jump; the mean is the offset's.
            let errors: Vec<f64> = scene
                .plan
                .landings
                .iter()
                .map(|&l| scene.error_s(&sync.map, clock, clock.own(l)))
                .collect();
            let mean = errors.iter().sum::<f64>() / errors.len() as f64;
            assert!(mean.abs() < 0.05 * STEP, "{name}: mean {mean}");
            assert!(
                errors.iter().all(|e| e.abs() < 0.2 * STEP),
                "{name}: {errors:?}"
            );
            assert!(
                sync.warnings
                    .iter()
                    .any(|w| matches!(w, SyncWarning::RateNotObservable { .. }))
                    || *name == "T"
            );
        }
        let kinect = result.kinect.as_ref().unwrap();
        for &m in &scene.plan.mid_flights() {
            let err = scene.error_s(&kinect.map, &scene.kinect_clock, scene.kinect_clock.own(m));
            assert!(err.abs() < 0.1 * FRAME, "kinect: {err}");
        }
    }

    #[test]
    fn a_misfit_landing_is_rejected_and_reported() {
        let mut scene = Scene::new(3);
        // Shift RA's samples around its 4th landing by 20 ms: a glitch.
        let ra = &scene.clocks[1].1;
        let glitch = ra.own(scene.plan.landings[3]);
        for s in scene.samples[1].iter_mut() {
            if (s.time_s - glitch).abs() < 0.6 {
                s.time_s += 0.02;
            }
        }
        let result = synchronise(&scene.request(), &SyncSettings::default()).unwrap();
        let ra_sync = result.sensor("RA").unwrap();
        assert!(
            ra_sync
                .warnings
                .iter()
                .any(|w| matches!(w, SyncWarning::LandingRejected { jump: 3, .. })),
            "{:?}",
            ra_sync.warnings
        );
        assert!(!ra_sync.matches[3].used);
        let err = scene.error_s(&ra_sync.map, ra, ra.own(scene.plan.landings[0]));
        assert!(err.abs() < 0.1 * STEP, "{err}");
    }

    #[test]
    fn errors_name_the_device_and_what_is_missing() {
        let scene = Scene::new(1);
        let mut req = scene.request();
        let short: Vec<ImuSample> = scene.samples[1]
            .iter()
            .copied()
            .filter(|s| s.time_s < scene.clocks[1].1.own(scene.plan.takeoffs[3]))
            .collect();
        req.sensors[1].samples = &short;
        let strict = SyncSettings {
            min_matched: 5,
            ..SyncSettings::default()
        };
        let err = synchronise(&req, &strict).unwrap_err();
        assert_eq!(
            err.to_string(),
            "sensor RA: found 3 landings, expected 5 in its recording"
        );
        // By default three jumps of five are enough, the others said missing.
        let ok = synchronise(&req, &SyncSettings::default()).unwrap();
        let ra = ok.sensor("RA").unwrap();
        assert_eq!(
            ra.warnings
                .iter()
                .filter(|w| matches!(w, SyncWarning::LandingMissing { .. }))
                .count(),
            2
        );

        let mut req = scene.request();
        req.clock = "XX";
        assert!(matches!(
            synchronise(&req, &SyncSettings::default()),
            Err(SyncError::BadRequest(_))
        ));
        let mut req = scene.request();
        req.windows = vec![(0.0, 1.0)];
        let err = synchronise(&req, &SyncSettings::default()).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("sensor T: found 0 landings, expected 5 in the window"),
            "{err}"
        );
        let mut req = scene.request();
        req.sensors[2].samples = &[];
        assert_eq!(
            synchronise(&req, &SyncSettings::default())
                .unwrap_err()
                .to_string(),
            "sensor LS: fewer than 2 samples with a finite time and acceleration"
        );
        let mut req = scene.request();
        req.kinect = Some(&[]);
        assert!(synchronise(&req, &SyncSettings::default())
            .unwrap_err()
            .to_string()
            .starts_with("kinect: "));
        let mut req = scene.request();
        req.sensors.push(req.sensors[0]);
        assert!(matches!(
            synchronise(&req, &SyncSettings::default()),
            Err(SyncError::BadRequest(_))
        ));
        let mut req = scene.request();
        req.jumps = 0;
        assert!(synchronise(&req, &SyncSettings::default()).is_err());
    }

    #[test]
    fn without_kinect_and_with_a_known_latency() {
        let scene = Scene::new(5);
        let mut req = scene.request();
        req.kinect = None;
        assert!(synchronise(&req, &SyncSettings::default())
            .unwrap()
            .kinect
            .is_none());
        let req = scene.request();
        let plain = synchronise(&req, &SyncSettings::default()).unwrap();
        let lagged = synchronise(
            &req,
            &SyncSettings {
                kinect_latency_s: 0.014,
                ..SyncSettings::default()
            },
        )
        .unwrap();
        let (a, b) = (plain.kinect.unwrap().map, lagged.kinect.unwrap().map);
        assert!((b.offset_s - a.offset_s - 0.014).abs() < 1e-9);
    }
}
