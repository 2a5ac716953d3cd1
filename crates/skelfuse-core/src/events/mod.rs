//! Key events from the inertial sensors (paper section 1: body position and
//! joint angles at individual instants — a landing, a foot strike, a ball
//! contact — need the IMUs' high rate and their impact spikes):
//! - landings: every free fall followed by an impact, on every sensor, timed
//!   at the impact's onset exactly as the synchronisation times the jumps;
//! - impacts: acceleration spikes above a threshold on the chosen sensors
//!   (foot strikes and ball contacts on the shanks), timed at their peak,
//!   refined between samples by a parabola.
//!
//! Times are on the session clock; every event names its sensor.

pub mod contacts;
pub mod gait;
pub mod kicks;

use crate::imu::ImuSample;
use crate::sync::{landing_candidates, LandingSettings, STANDARD_GRAVITY};

/// What kind of event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// A landing: a free fall followed by an impact, timed at the impact's onset.
    Landing,
    /// An acceleration spike above the threshold on an impact sensor, timed at its peak.
    Impact,
    /// Gait: the foot's initial contact ([`contacts`]).
    InitialContact,
    /// Gait: the foot leaving the floor ([`contacts`]).
    ToeOff,
    /// A kick's ball contact ([`kicks`]).
    BallContact,
}

impl EventKind {
    /// The kind as events.csv writes it: `landing`, `impact`, `initial_contact`, `toe_off` or `ball_contact`.
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Landing => "landing",
            EventKind::Impact => "impact",
            EventKind::InitialContact => "initial_contact",
            EventKind::ToeOff => "toe_off",
            EventKind::BallContact => "ball_contact",
        }
    }
}

/// One event on one sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Session clock, seconds.
    pub time_s: f64,
    /// What kind of event it is.
    pub kind: EventKind,
    /// Name of the sensor the event was found on.
    pub sensor: String,
    /// Largest acceleration norm of the event, m/s².
    pub peak_acc_m_s2: f64,
}

/// Settings of the detection.
#[derive(Debug, Clone, PartialEq)]
pub struct EventSettings {
    /// Acceleration norm above which a spike is an impact, m/s².
    pub impact_threshold_m_s2: f64,
    /// Two impacts on one sensor are at least this far apart, seconds.
    pub min_separation_s: f64,
    /// Sensors whose impacts are looked for (by name); landings are looked
    /// for on every sensor.
    pub impact_sensors: Vec<String>,
}

impl Default for EventSettings {
    fn default() -> Self {
        Self {
            // Walking heel strikes reach 2–5 g on the shank; 3 g keeps them
            // and leaves the swing's smaller peaks out.
            impact_threshold_m_s2: 3.0 * STANDARD_GRAVITY,
            min_separation_s: 0.25,
            impact_sensors: Vec::new(),
        }
    }
}

/// One sensor's recording: name, samples, and the samples' session times.
pub struct SensorSeries<'a> {
    /// Name of the sensor.
    pub name: &'a str,
    /// Its samples, time on the sensor's own clock.
    pub samples: &'a [ImuSample],
    /// Each sample's time on the session clock, s, parallel to `samples`.
    pub session_time_s: &'a [f64],
}

/// Every landing on every sensor and every impact on the impact sensors, in
/// time order. Impacts within `min_separation_s` of a landing on the same
/// sensor are that landing, and are not listed twice.
pub fn detect_events(sensors: &[SensorSeries<'_>], settings: &EventSettings) -> Vec<Event> {
    let mut events = Vec::new();
    for sensor in sensors {
        let landings = sensor_landings(sensor);
        if settings.impact_sensors.iter().any(|s| s == sensor.name) {
            let impacts = impacts(sensor, settings).into_iter().filter(|i| {
                landings
                    .iter()
                    .all(|l| (l.time_s - i.time_s).abs() > settings.min_separation_s)
            });
            events.extend(impacts);
        }
        events.extend(landings);
    }
    events.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    events
}

fn sensor_landings(sensor: &SensorSeries<'_>) -> Vec<Event> {
    let Ok(landings) = landing_candidates(sensor.samples, None, &LandingSettings::default()) else {
        return Vec::new();
    };
    let own: Vec<f64> = sensor.samples.iter().map(|s| s.time_s).collect();
    landings
        .iter()
        .filter_map(|l| {
            Some(Event {
                time_s: own_to_session(&own, sensor.session_time_s, l.time_s)?,
                kind: EventKind::Landing,
                sensor: sensor.name.to_string(),
                peak_acc_m_s2: l.peak_acc,
            })
        })
        .collect()
}

/// Local maxima of the acceleration norm above the threshold, the largest
/// first within each `min_separation_s`.
fn impacts(sensor: &SensorSeries<'_>, settings: &EventSettings) -> Vec<Event> {
    let norms: Vec<f64> = sensor.samples.iter().map(|s| s.acc.norm()).collect();
    let mut peaks: Vec<usize> = (1..norms.len().saturating_sub(1))
        .filter(|&i| {
            norms[i] >= settings.impact_threshold_m_s2
                && norms[i] >= norms[i - 1]
                && norms[i] > norms[i + 1]
        })
        .collect();
    peaks.sort_by(|&a, &b| norms[b].total_cmp(&norms[a]));
    let mut kept: Vec<usize> = Vec::new();
    for i in peaks {
        let t = sensor.session_time_s[i];
        if kept
            .iter()
            .all(|&k| (sensor.session_time_s[k] - t).abs() >= settings.min_separation_s)
        {
            kept.push(i);
        }
    }
    kept.into_iter()
        .map(|i| Event {
            time_s: refine_peak(sensor.session_time_s, &norms, i),
            kind: EventKind::Impact,
            sensor: sensor.name.to_string(),
            peak_acc_m_s2: norms[i],
        })
        .collect()
}

/// The vertex of the parabola through the peak sample and its neighbours
/// (on their own, possibly uneven, times).
fn refine_peak(times: &[f64], values: &[f64], i: usize) -> f64 {
    let (t0, t1, t2) = (times[i - 1], times[i], times[i + 1]);
    let (y0, y1, y2) = (values[i - 1], values[i], values[i + 1]);
    let d01 = (y1 - y0) / (t1 - t0);
    let d12 = (y2 - y1) / (t2 - t1);
    let curvature = (d12 - d01) / (t2 - t0);
    if curvature.is_nan() || curvature >= 0.0 {
        return t1;
    }
    let vertex = 0.5 * (t0 + t1) - d01 / (2.0 * curvature);
    vertex.clamp(t0, t2)
}

/// A time on the sensor's clock mapped through its samples, which carry
/// both clocks (so no clock map is needed here).
fn own_to_session(own: &[f64], session: &[f64], own_s: f64) -> Option<f64> {
    let i = own.partition_point(|&t| t <= own_s);
    if i == 0 || i >= own.len() {
        return None;
    }
    let w = (own_s - own[i - 1]) / (own[i] - own[i - 1]);
    Some(session[i - 1] + w * (session[i] - session[i - 1]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Vector3;

    /// Standing still with spikes of a known shape at known instants.
    fn recording(spikes: &[f64], offset_s: f64) -> (Vec<ImuSample>, Vec<f64>) {
        let g = STANDARD_GRAVITY;
        let samples: Vec<ImuSample> = (0..2560)
            .map(|k| {
                let t = k as f64 / 256.0;
                let spike: f64 = spikes
                    .iter()
                    .map(|c| 4.0 * g * (-((t - c) / 0.006).powi(2)).exp())
                    .sum();
                ImuSample::new(t, Vector3::new(0.0, 0.0, g + spike), Vector3::zeros())
            })
            .collect();
        let session = samples.iter().map(|s| s.time_s + offset_s).collect();
        (samples, session)
    }

    #[test]
    fn impacts_are_found_between_samples_on_the_session_clock() {
        let spikes = [1.2345, 4.5678, 7.0001];
        let (samples, session) = recording(&spikes, 10.0);
        let sensors = [SensorSeries {
            name: "RS",
            samples: &samples,
            session_time_s: &session,
        }];
        let settings = EventSettings {
            impact_sensors: vec!["RS".into()],
            ..EventSettings::default()
        };
        let events = detect_events(&sensors, &settings);
        assert_eq!(events.len(), 3, "{events:?}");
        for (e, c) in events.iter().zip(spikes) {
            assert_eq!(e.kind, EventKind::Impact);
            // A Gaussian's vertex from three samples: well within a sample.
            assert!(
                (e.time_s - (c + 10.0)).abs() < 0.25 / 256.0,
                "{} vs {}",
                e.time_s,
                c + 10.0
            );
            assert!(e.peak_acc_m_s2 > 4.0 * STANDARD_GRAVITY);
        }
        let others = detect_events(&sensors, &EventSettings::default());
        assert!(others.is_empty(), "impacts only on the chosen sensors");
    }

    #[test]
    fn parabola_vertex_of_exact_samples() {
        let times = [0.0, 0.01, 0.025];
        let values: Vec<f64> = times
            .iter()
            .map(|t: &f64| 5.0 - (t - 0.012) * (t - 0.012))
            .collect();
        assert_relative_eq!(refine_peak(&times, &values, 1), 0.012, epsilon = 1e-12);
    }
}
