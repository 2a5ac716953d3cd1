//! The clock map of one device onto the session clock,
//! `session = offset_s + rate * own`, and its least-squares fit from matched
//! event times.
//!
//! Drift rule: the rate is fitted only when the events span enough time for
//! the fitted rate to be more accurate than assuming rate 1 (crystal clocks
//! drift by tens of ppm). The rate's standard error is
//! `sigma / sqrt(sum (own - mean own)^2)` (ordinary least squares), with
//! `sigma` the residual scatter but never below the detector's timing noise:
//! five landings 2.7 s apart and 0.25 ms of timing noise give about 30 ppm,
//! so the session's jumps alone cannot see the drift and the rate stays 1.
//! Jumps at both ends of a long recording would make it observable.

use serde::{Deserialize, Serialize};

use super::line::LineFit;
use super::SyncError;

/// `session = offset_s + rate * own`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClockMap {
    /// Session time at device time 0, s.
    pub offset_s: f64,
    /// Session seconds per device second (1 + drift; 1e-6 is 1 ppm).
    pub rate: f64,
}

impl ClockMap {
    /// The clock sensor's own map: its time is the session time.
    pub const IDENTITY: ClockMap = ClockMap {
        offset_s: 0.0,
        rate: 1.0,
    };

    /// A device time on the session clock.
    pub fn to_session(&self, own_s: f64) -> f64 {
        self.offset_s + self.rate * own_s
    }

    /// A session time on the device's clock.
    pub fn to_own(&self, session_s: f64) -> f64 {
        (session_s - self.offset_s) / self.rate
    }

    /// The drift against the session clock, ppm.
    pub fn drift_ppm(&self) -> f64 {
        (self.rate - 1.0) * 1e6
    }
}

/// When to fit the rate (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriftRule {
    /// Timing noise of one event, s: the floor of the residual scatter, so
    /// that a lucky small scatter of a few points does not fake precision.
    pub timing_noise_s: f64,
    /// Fit the rate only if its standard error is at most this (a fraction:
    /// 10e-6 is 10 ppm).
    pub max_rate_std_error: f64,
    /// A fitted rate further than this from 1 is a mismatch, not a clock.
    pub max_drift: f64,
}

impl Default for DriftRule {
    fn default() -> Self {
        Self {
            timing_noise_s: 0.25e-3,
            max_rate_std_error: 10e-6,
            max_drift: 1e-3,
        }
    }
}

/// A fitted clock map and how well the events agree with it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClockFit {
    /// The fitted map.
    pub map: ClockMap,
    /// `session - map.to_session(own)` per event, s.
    pub residuals_s: Vec<f64>,
    /// RMS of `residuals_s`, s.
    pub rms_residual_s: f64,
    /// Whether the rate was fitted (else it is 1, see [`DriftRule`]).
    pub rate_fitted: bool,
    /// The rate's standard error a fit has with these events (infinite
    /// with fewer than 3 events or no time span).
    pub rate_std_error: f64,
}

/// [`fit_clock_with`] with the default [`DriftRule`].
pub fn fit_clock(own: &[f64], session: &[f64]) -> Result<ClockFit, SyncError> {
    fit_clock_with(own, session, &DriftRule::default())
}

/// Least-squares clock map from matched times: the offset alone (mean of
/// `session - own`) unless the drift rule allows the rate too.
pub fn fit_clock_with(
    own: &[f64],
    session: &[f64],
    rule: &DriftRule,
) -> Result<ClockFit, SyncError> {
    let lsq = RateFit::new(own, session)?;
    let rate_std_error = lsq.rate_std_error(rule.timing_noise_s);
    let fit_rate =
        rate_std_error <= rule.max_rate_std_error && (lsq.rate - 1.0).abs() <= rule.max_drift;
    let map = if fit_rate {
        ClockMap {
            offset_s: lsq.line.intercept(lsq.rate),
            rate: lsq.rate,
        }
    } else {
        ClockMap {
            offset_s: lsq.line.mean_y - lsq.line.mean_x,
            rate: 1.0,
        }
    };
    let residuals_s: Vec<f64> = own
        .iter()
        .zip(session)
        .map(|(&o, &s)| s - map.to_session(o))
        .collect();
    let rms_residual_s = rms(&residuals_s);
    Ok(ClockFit {
        map,
        residuals_s,
        rms_residual_s,
        rate_fitted: fit_rate,
        rate_std_error,
    })
}

impl ClockFit {
    /// The fitted rate when the drift rule had refused it: reported so the
    /// caller can tell "not observable" from "implausible".
    pub(crate) fn free_rate(own: &[f64], session: &[f64]) -> Option<f64> {
        RateFit::new(own, session).ok()?.line.slope()
    }
}

/// Ordinary least squares of session on own ([`LineFit`]), with the
/// residual scatter that the rate's standard error needs.
struct RateFit {
    line: LineFit,
    /// 1 when the own times do not spread.
    rate: f64,
    sse: f64,
}

impl RateFit {
    fn new(own: &[f64], session: &[f64]) -> Result<Self, SyncError> {
        if own.len() != session.len() {
            return Err(SyncError::ClockFit(format!(
                "{} device times but {} session times",
                own.len(),
                session.len()
            )));
        }
        if own.iter().chain(session).any(|t| !t.is_finite()) {
            return Err(SyncError::ClockFit("a time is not finite".to_owned()));
        }
        let points: Vec<(f64, f64)> = own.iter().copied().zip(session.iter().copied()).collect();
        let line = LineFit::new(&points)
            .ok_or_else(|| SyncError::ClockFit("no events to fit".to_owned()))?;
        let rate = line.slope().unwrap_or(1.0);
        let sse = points
            .iter()
            .map(|&(o, s)| {
                let r = (s - line.mean_y) - rate * (o - line.mean_x);
                r * r
            })
            .sum();
        Ok(Self { line, rate, sse })
    }

    fn rate_std_error(&self, noise_floor_s: f64) -> f64 {
        if self.line.n < 3 || self.line.sxx <= 0.0 {
            return f64::INFINITY;
        }
        let sigma = (self.sse / (self.line.n - 2) as f64)
            .sqrt()
            .max(noise_floor_s);
        sigma / self.line.sxx.sqrt()
    }
}

fn rms(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn map_round_trips() {
        let m = ClockMap {
            offset_s: 12.5,
            rate: 1.0 + 40e-6,
        };
        assert_abs_diff_eq!(m.to_own(m.to_session(33.3)), 33.3, epsilon = 1e-12);
        assert_abs_diff_eq!(m.drift_ppm(), 40.0, epsilon = 1e-6);
        assert_eq!(ClockMap::IDENTITY.to_session(7.0), 7.0);
    }

    #[test]
    fn short_span_keeps_rate_one_and_says_why() {
        // Five landings over 11 s with 60 ppm drift: not observable.
        let own: Vec<f64> = (0..5).map(|i| 20.0 + 2.7 * i as f64).collect();
        let session: Vec<f64> = own.iter().map(|o| 35.0 + (1.0 + 60e-6) * o).collect();
        let fit = fit_clock(&own, &session).unwrap();
        assert!(!fit.rate_fitted);
        assert_eq!(fit.map.rate, 1.0);
        assert!(fit.rate_std_error > 20e-6, "{}", fit.rate_std_error);
        // The offset is the mean one: exact in the middle of the landings.
        assert_abs_diff_eq!(fit.map.to_session(own[2]), session[2], epsilon = 1e-9);
    }

    #[test]
    fn long_span_fits_the_rate() {
        let own: Vec<f64> = (0..6).map(|i| 10.0 + 600.0 * i as f64).collect();
        let session: Vec<f64> = own.iter().map(|o| -3.0 + (1.0 - 35e-6) * o).collect();
        let fit = fit_clock(&own, &session).unwrap();
        assert!(fit.rate_fitted);
        assert_abs_diff_eq!(fit.map.drift_ppm(), -35.0, epsilon = 1e-3);
        assert_abs_diff_eq!(fit.map.offset_s, -3.0, epsilon = 1e-6);
        assert!(fit.rms_residual_s < 1e-9);
    }

    #[test]
    fn implausible_rate_is_refused() {
        let own = [0.0, 1000.0, 2000.0];
        let session = [0.0, 1010.0, 2020.0]; // 1 % "drift"
        let fit = fit_clock(&own, &session).unwrap();
        assert!(!fit.rate_fitted);
        let free = ClockFit::free_rate(&own, &session).unwrap();
        assert_abs_diff_eq!(free, 1.01, epsilon = 1e-12);
    }

    #[test]
    fn single_event_gives_the_offset() {
        let fit = fit_clock(&[4.0], &[9.5]).unwrap();
        assert_eq!(
            fit.map,
            ClockMap {
                offset_s: 5.5,
                rate: 1.0
            }
        );
        assert!(fit.rate_std_error.is_infinite());
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(fit_clock(&[], &[]).is_err());
        assert!(fit_clock(&[1.0, 2.0], &[1.0]).is_err());
        assert!(fit_clock(&[1.0, f64::NAN], &[1.0, 2.0]).is_err());
        assert!(fit_clock(&[1.0, 2.0], &[f64::INFINITY, 2.0]).is_err());
        // Same own time twice: no span, rate stays 1, no division by zero.
        let fit = fit_clock(&[3.0, 3.0, 3.0], &[4.0, 4.1, 3.9]).unwrap();
        assert_eq!(fit.map.rate, 1.0);
        assert!(fit.map.offset_s.is_finite());
    }
}
