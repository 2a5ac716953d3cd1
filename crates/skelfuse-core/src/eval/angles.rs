//! Joint-angle scores against a gold standard, the paper's Table 1: per
//! column, the RMSE (degrees) and Pearson correlation C of an estimated
//! angle time series against a reference, plus the mean offset, the RMSE
//! once that offset is removed, and optionally the time lag that best aligns
//! the two. Math only: no files (`results::angles_csv` reads and writes them).
//!
//! The estimate is linearly resampled onto the reference's own times, so the
//! score weighs time the way the gold standard samples it, whatever rate the
//! estimate has (IMU rate for the fused angles, about 30 Hz for the Kinect).
//! Pairs where either side is a gap (NaN), or where the estimate does not
//! cover the reference time, are skipped rather than filled.
//!
//! Column names are free: the four flexion angles are the default, but the
//! same `score` serves any column both series have (derivatives, extra
//! angles).

use crate::seek::Seeker;
use serde::Serialize;

/// Angles over time: one shared time axis, named columns of equal length.
/// NaN marks a gap.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AngleSeries {
    /// Seconds, finite and strictly increasing (irregular steps allowed).
    pub time_s: Vec<f64>,
    /// Named columns, each as long as `time_s`.
    pub columns: Vec<(String, Vec<f64>)>,
}

/// Why an [`AngleSeries`] cannot be used as a time series.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SeriesError {
    /// A column's length differs from the number of times.
    #[error("column '{column}' has {values} values for {times} times")]
    LengthMismatch {
        /// Name of the column.
        column: String,
        /// Number of values the column has.
        values: usize,
        /// Number of times (`time_s` entries).
        times: usize,
    },
    /// Rows count from 0 (the first data row).
    #[error("row {row}: time {time} is not finite or does not come after the previous row's")]
    TimeNotIncreasing {
        /// The row (from 0) whose time does not increase.
        row: usize,
        /// Its time, s.
        time: f64,
    },
}

impl AngleSeries {
    /// The values of the named column.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// Column names in order.
    pub fn column_names(&self) -> impl Iterator<Item = &str> {
        self.columns.iter().map(|(n, _)| n.as_str())
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// Whether the series has no rows.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }

    /// The rows with times in [from, to] seconds.
    pub fn between(&self, from: f64, to: f64) -> AngleSeries {
        self.between_where(from, to, |_| true)
    }

    /// [`AngleSeries::between`] of the named columns alone (those the
    /// series has, in its own order).
    pub fn between_only(&self, from: f64, to: f64, columns: &[&str]) -> AngleSeries {
        self.between_where(from, to, |name| columns.contains(&name))
    }

    fn between_where(&self, from: f64, to: f64, wanted: impl Fn(&str) -> bool) -> AngleSeries {
        let keep: Vec<usize> = (0..self.time_s.len())
            .filter(|&i| (from..=to).contains(&self.time_s[i]))
            .collect();
        AngleSeries {
            time_s: keep.iter().map(|&i| self.time_s[i]).collect(),
            columns: self
                .columns
                .iter()
                .filter(|(name, _)| wanted(name))
                .map(|(name, values)| {
                    (
                        name.clone(),
                        keep.iter()
                            .filter_map(|&i| values.get(i).copied())
                            .collect(),
                    )
                })
                .collect(),
        }
    }

    /// Checks the invariants the interpolation relies on: times finite and strictly increasing, every column as long as `time_s`.
    pub fn check(&self) -> Result<(), SeriesError> {
        check_times(&self.time_s)?;
        for (name, values) in &self.columns {
            if values.len() != self.time_s.len() {
                return Err(SeriesError::LengthMismatch {
                    column: name.clone(),
                    values: values.len(),
                    times: self.time_s.len(),
                });
            }
        }
        Ok(())
    }
}

fn check_times(time_s: &[f64]) -> Result<(), SeriesError> {
    let mut previous = f64::NEG_INFINITY;
    for (row, &t) in time_s.iter().enumerate() {
        if !(t.is_finite() && t > previous) {
            return Err(SeriesError::TimeNotIncreasing { row, time: t });
        }
        previous = t;
    }
    Ok(())
}

/// Which of the two series of a comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The estimated angles (e.g. fused or Kinect).
    Estimate,
    /// The gold standard the estimate is scored against.
    Reference,
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Side::Estimate => "estimate",
            Side::Reference => "reference",
        })
    }
}

/// Why a comparison could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScoreError {
    /// One of the series lacks a column to be scored.
    #[error("the {side} has no column '{column}'")]
    MissingColumn {
        /// Which series lacks it: the estimate or the reference.
        side: Side,
        /// The column asked for.
        column: String,
    },
    /// One of the series breaks the [`AngleSeries`] invariants.
    #[error("the {side} is not a valid time series: {source}")]
    InvalidSeries {
        /// Which series.
        side: Side,
        /// What is wrong with it.
        #[source]
        source: SeriesError,
    },
    /// A [`ScoreOptions`] value is out of range (negative or non-finite largest lag, lag step not > 0, empty interval).
    #[error("{0}")]
    InvalidOption(String),
}

/// How to compare.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ScoreOptions {
    /// Search the lag in [−max, +max] seconds; `None`: no search, lag 0.
    pub max_lag_s: Option<f64>,
    /// Grid step of the lag search, seconds; `None`: the reference's median
    /// time step. The best grid lag is then refined by a parabola.
    pub lag_step_s: Option<f64>,
    /// Only reference times in [from, to] (seconds, inclusive) are scored.
    pub interval: Option<(f64, f64)>,
}

/// The scores of one column. Every metric is taken at `lag_s`; a metric
/// that is undefined (no pairs, or C of a constant) is NaN, which JSON
/// writes as `null`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColumnScore {
    /// Name of the scored column.
    pub column: String,
    /// Pairs that entered the scores.
    pub samples: usize,
    /// Root-mean-square error of estimate − reference, degrees.
    pub rmse_deg: f64,
    /// Pearson correlation coefficient.
    pub pearson_c: f64,
    /// Mean of estimate − reference, degrees.
    pub mean_offset_deg: f64,
    /// RMSE once `mean_offset_deg` is subtracted from the estimate, degrees
    /// (the standard deviation of the difference).
    pub rmse_after_offset_deg: f64,
    /// Bland & Altman's 95 % limits of agreement (Lancet 1986): the mean
    /// offset ± 1.96 sample standard deviations of the difference, degrees.
    /// Between them lie 95 % of the instants' errors when the errors are
    /// about normal; NaN with fewer than two pairs.
    pub limits_of_agreement_deg: (f64, f64),
    /// The estimate's delay, seconds: reference(t) was compared with
    /// estimate(t + lag_s), so a positive lag means the estimate is late.
    /// Zero unless a lag search was asked for.
    pub lag_s: f64,
}

/// Linear interpolation of `(times, values)` at each of `at`. NaN outside
/// [first, last] time and between two samples of which one is NaN; a time
/// equal to a sample's gives that sample's value even next to a gap.
/// `times` must be strictly increasing (irregular steps allowed).
pub fn resample_linear(times: &[f64], values: &[f64], at: &[f64]) -> Vec<f64> {
    let mut series = Interpolated::new(times, values);
    at.iter().map(|&x| series.at(x)).collect()
}

/// A series read by linear interpolation at times that mostly increase
/// (the reference's, a lag's): the bracketing sample is found by moving
/// on from the last one, not by a search over the whole session each
/// time; the same sample a search finds, so the same value.
struct Interpolated<'a> {
    times: &'a [f64],
    values: &'a [f64],
    /// Where the first sample at or after the last time read was.
    seeker: Seeker,
}

impl<'a> Interpolated<'a> {
    fn new(times: &'a [f64], values: &'a [f64]) -> Self {
        let n = times.len().min(values.len());
        Self {
            times: &times[..n],
            values: &values[..n],
            seeker: Seeker::default(),
        }
    }

    fn at(&mut self, x: f64) -> f64 {
        let i = self.seeker.partition_point(self.times, |t| t < x);
        interpolate_at(self.times, self.values, i, x)
    }
}

/// The interpolation at `x` given `i`, the first sample at or after it.
fn interpolate_at(times: &[f64], values: &[f64], i: usize, x: f64) -> f64 {
    let n = times.len().min(values.len());
    if i == n {
        return f64::NAN;
    }
    if times[i] == x {
        return values[i];
    }
    if i == 0 {
        return f64::NAN;
    }
    let (t0, t1) = (times[i - 1], times[i]);
    let (v0, v1) = (values[i - 1], values[i]);
    v0 + (v1 - v0) * ((x - t0) / (t1 - t0))
}

/// Scores `estimate` against `reference` for each named column, in the
/// order given.
///
/// With `max_lag_s`, the lag is the one that maximises C: the correlation
/// ignores a constant offset and a gain, so a calibration offset (which
/// `mean_offset_deg` reports separately) cannot pull the lag the way it
/// would pull an RMSE criterion.
pub fn score<S: AsRef<str> + Sync>(
    estimate: &AngleSeries,
    reference: &AngleSeries,
    columns: &[S],
    options: &ScoreOptions,
) -> Result<Vec<ColumnScore>, ScoreError> {
    use rayon::prelude::*;
    let invalid = |side| move |source| ScoreError::InvalidSeries { side, source };
    estimate.check().map_err(invalid(Side::Estimate))?;
    reference.check().map_err(invalid(Side::Reference))?;
    check_options(options)?;
    // Each column (with its lag search) is a pass over the whole session:
    // the columns side by side, their errors kept in column order.
    let scores: Vec<Result<ColumnScore, ScoreError>> = columns
        .par_iter()
        .map(|name| {
            let name = name.as_ref();
            let missing = |side| ScoreError::MissingColumn {
                side,
                column: name.to_string(),
            };
            let est = estimate
                .column(name)
                .ok_or_else(|| missing(Side::Estimate))?;
            let reference_values = reference
                .column(name)
                .ok_or_else(|| missing(Side::Reference))?;
            Ok(score_column(
                name,
                (&estimate.time_s, est),
                (&reference.time_s, reference_values),
                options,
            ))
        })
        .collect();
    scores.into_iter().collect()
}

fn check_options(options: &ScoreOptions) -> Result<(), ScoreError> {
    if let Some(m) = options.max_lag_s {
        if !(m.is_finite() && m >= 0.0) {
            return Err(ScoreError::InvalidOption(format!(
                "the largest lag must be a finite number ≥ 0 s, got {m}"
            )));
        }
    }
    if let Some(s) = options.lag_step_s {
        if !(s.is_finite() && s > 0.0) {
            return Err(ScoreError::InvalidOption(format!(
                "the lag step must be > 0 s, got {s}"
            )));
        }
    }
    if let Some((from, to)) = options.interval {
        if from.is_nan() || to.is_nan() || from > to {
            return Err(ScoreError::InvalidOption(format!(
                "the interval [{from}, {to}] s is empty"
            )));
        }
    }
    Ok(())
}

/// Scores one column given as `(times, values)` pairs; times strictly
/// increasing (checked by [`score`], assumed here). Options are assumed
/// valid.
pub fn score_column(
    name: &str,
    estimate: (&[f64], &[f64]),
    reference: (&[f64], &[f64]),
    options: &ScoreOptions,
) -> ColumnScore {
    let lag_s = match options.max_lag_s {
        Some(max) if max > 0.0 => {
            let step = options
                .lag_step_s
                .or_else(|| median_step(reference.0))
                .unwrap_or(max);
            best_lag(estimate, reference, options.interval, max, step)
        }
        _ => 0.0,
    };
    let pairs = paired(estimate, reference, options.interval, lag_s);
    metrics(name, &pairs, lag_s)
}

/// `(estimate, reference)` value pairs at the reference times in
/// `interval` (all without), the estimate interpolated there; gaps skipped:
/// the pairs every score of [`score_column`] without a lag is taken over.
pub fn agreement_pairs(
    estimate: (&[f64], &[f64]),
    reference: (&[f64], &[f64]),
    interval: Option<(f64, f64)>,
) -> Vec<(f64, f64)> {
    paired(estimate, reference, interval, 0.0)
}

/// `(estimate, reference)` value pairs at the reference times in the
/// interval, the estimate read at `t + lag_s`; gaps skipped.
fn paired(
    (est_t, est_v): (&[f64], &[f64]),
    (ref_t, ref_v): (&[f64], &[f64]),
    interval: Option<(f64, f64)>,
    lag_s: f64,
) -> Vec<(f64, f64)> {
    let (from, to) = interval.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let mut estimate = Interpolated::new(est_t, est_v);
    ref_t
        .iter()
        .zip(ref_v)
        .filter(|(&t, r)| t >= from && t <= to && !r.is_nan())
        .map(|(&t, &r)| (estimate.at(t + lag_s), r))
        .filter(|(e, _)| !e.is_nan())
        .collect()
}

/// The normal quantile of Bland & Altman's 95 % limits.
const LOA_Z: f64 = 1.96;

fn metrics(name: &str, pairs: &[(f64, f64)], lag_s: f64) -> ColumnScore {
    let n = pairs.len() as f64;
    let mean_offset = pairs.iter().map(|(e, r)| e - r).sum::<f64>() / n;
    let squares = pairs.iter().map(|(e, r)| (e - r).powi(2)).sum::<f64>();
    let residual = pairs
        .iter()
        .map(|(e, r)| (e - r - mean_offset).powi(2))
        .sum::<f64>();
    let sample_sd = if pairs.len() < 2 {
        f64::NAN
    } else {
        (residual / (n - 1.0)).sqrt()
    };
    ColumnScore {
        column: name.to_string(),
        samples: pairs.len(),
        rmse_deg: (squares / n).sqrt(),
        pearson_c: pearson(pairs),
        mean_offset_deg: mean_offset,
        rmse_after_offset_deg: (residual / n).sqrt(),
        limits_of_agreement_deg: (
            mean_offset - LOA_Z * sample_sd,
            mean_offset + LOA_Z * sample_sd,
        ),
        lag_s,
    }
}

/// Pearson's C, two-pass for accuracy; NaN with fewer than two pairs or
/// when either side is constant.
fn pearson(pairs: &[(f64, f64)]) -> f64 {
    if pairs.len() < 2 {
        return f64::NAN;
    }
    let n = pairs.len() as f64;
    let mx = pairs.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pairs.iter().map(|p| p.1).sum::<f64>() / n;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in pairs {
        let (dx, dy) = (x - mx, y - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    if sxx == 0.0 || syy == 0.0 {
        return f64::NAN;
    }
    (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0)
}

fn median_step(times: &[f64]) -> Option<f64> {
    let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return None;
    }
    steps.sort_by(f64::total_cmp);
    Some(steps[steps.len() / 2])
}

/// The lag in [−max, +max] that maximises C: a grid at `step`, then a
/// parabola through the best grid point and its neighbours, kept only if C
/// there is better (on a tie the grid lag stays: exact for equal series).
/// A best lag on the edge of the range is kept as is (the true one may lie
/// beyond it).
fn best_lag(
    estimate: (&[f64], &[f64]),
    reference: (&[f64], &[f64]),
    interval: Option<(f64, f64)>,
    max: f64,
    step: f64,
) -> f64 {
    let correlation = |lag| pearson(&paired(estimate, reference, interval, lag));
    // The small slack lets a max that is a multiple of the step include it.
    let k_max = (max / step + 1e-9).floor() as i64;
    let grid: Vec<(f64, f64)> = (-k_max..=k_max)
        .map(|k| {
            let lag = k as f64 * step;
            (lag, correlation(lag))
        })
        .collect();
    let Some(best) = (0..grid.len())
        .filter(|&i| !grid[i].1.is_nan())
        .max_by(|&a, &b| grid[a].1.total_cmp(&grid[b].1))
    else {
        return 0.0;
    };
    let (lag, c) = grid[best];
    if best == 0 || best + 1 == grid.len() {
        return lag;
    }
    let Some(offset) = parabola_vertex(grid[best - 1].1, c, grid[best + 1].1) else {
        return lag;
    };
    let refined = lag + offset * step;
    if correlation(refined) > c {
        refined
    } else {
        lag
    }
}

/// Vertex of the parabola through (−1, a), (0, b), (1, c), in units of the
/// step; `None` unless it is a maximum within half a step.
fn parabola_vertex(a: f64, b: f64, c: f64) -> Option<f64> {
    let curvature = a - 2.0 * b + c;
    if curvature.is_nan() || curvature >= 0.0 {
        return None;
    }
    let x = 0.5 * (a - c) / curvature;
    (x.abs() <= 0.5).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn between_keeps_the_rows_inside() {
        let series = AngleSeries {
            time_s: vec![0.0, 1.0, 2.0, 3.0],
            columns: vec![("a".into(), vec![10.0, 11.0, 12.0, 13.0])],
        };
        let cut = series.between(0.5, 2.0);
        assert_eq!(cut.time_s, vec![1.0, 2.0]);
        assert_eq!(cut.column("a"), Some(&[11.0, 12.0][..]));
    }
    use approx::assert_relative_eq;
    use std::f64::consts::TAU;

    const KNEE: &str = "right_knee_flexion_deg";

    fn series(time_s: Vec<f64>, values: Vec<f64>) -> AngleSeries {
        AngleSeries {
            time_s,
            columns: vec![(KNEE.to_string(), values)],
        }
    }

    fn sampled(rate_hz: f64, seconds: f64, f: impl Fn(f64) -> f64) -> AngleSeries {
        let n = (rate_hz * seconds).round() as usize;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 / rate_hz).collect();
        let v = t.iter().map(|&t| f(t)).collect();
        series(t, v)
    }

    fn one(est: &AngleSeries, reference: &AngleSeries, options: ScoreOptions) -> ColumnScore {
        score(est, reference, &[KNEE], &options).unwrap().remove(0)
    }

    fn wave(t: f64) -> f64 {
        40.0 + 30.0 * (TAU * 0.5 * t).sin() + 10.0 * (TAU * 1.3 * t).sin()
    }

    #[test]
    fn resampling_interpolates_and_refuses_to_extrapolate() {
        let t = [0.0, 1.0, 3.0];
        let v = [0.0, 10.0, 30.0];
        let r = resample_linear(&t, &v, &[-0.1, 0.0, 0.5, 2.0, 3.0, 3.1, f64::NAN]);
        assert!(r[0].is_nan());
        assert_eq!(&r[1..5], &[0.0, 5.0, 20.0, 30.0]);
        assert!(r[5].is_nan() && r[6].is_nan());
    }

    #[test]
    fn resampling_next_to_a_gap_is_a_gap_except_on_the_sample() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let v = [0.0, f64::NAN, 2.0, 3.0];
        let r = resample_linear(&t, &v, &[0.5, 1.0, 1.5, 2.0, 2.5]);
        assert!(r[0].is_nan() && r[1].is_nan() && r[2].is_nan());
        assert_eq!(&r[3..], &[2.0, 2.5]);
    }

    #[test]
    fn identical_series_score_perfectly() {
        let s = sampled(250.0, 4.0, wave);
        let c = one(&s, &s, ScoreOptions::default());
        assert_eq!(c.samples, 1001);
        assert_eq!(c.rmse_deg, 0.0);
        assert_relative_eq!(c.pearson_c, 1.0, epsilon = 1e-12);
        assert_eq!(c.lag_s, 0.0);
    }

    #[test]
    fn a_constant_offset_is_all_offset() {
        let reference = sampled(250.0, 4.0, wave);
        let est = sampled(250.0, 4.0, |t| wave(t) + 2.0);
        let c = one(&est, &reference, ScoreOptions::default());
        assert_relative_eq!(c.rmse_deg, 2.0, epsilon = 1e-12);
        assert_relative_eq!(c.mean_offset_deg, 2.0, epsilon = 1e-12);
        assert!(c.rmse_after_offset_deg < 1e-12, "{c:?}");
        assert_relative_eq!(c.pearson_c, 1.0, epsilon = 1e-12);
    }

    #[test]
    fn correlation_ignores_gain_and_offset_but_not_sign() {
        let reference = sampled(100.0, 3.0, wave);
        let est = sampled(100.0, 3.0, |t| 0.5 * wave(t) - 7.0);
        assert_relative_eq!(
            one(&est, &reference, ScoreOptions::default()).pearson_c,
            1.0,
            epsilon = 1e-12
        );
        let flipped = sampled(100.0, 3.0, |t| -wave(t));
        assert_relative_eq!(
            one(&flipped, &reference, ScoreOptions::default()).pearson_c,
            -1.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn rmse_of_a_square_wave_error_is_its_amplitude() {
        // Error alternating ±3 on a constant reference: RMSE 3, offset 0,
        // C undefined (constant reference).
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let reference = series(t.clone(), vec![10.0; 10]);
        let est = series(
            t,
            (0..10)
                .map(|i| if i % 2 == 0 { 13.0 } else { 7.0 })
                .collect(),
        );
        let c = one(&est, &reference, ScoreOptions::default());
        assert_relative_eq!(c.rmse_deg, 3.0, epsilon = 1e-12);
        assert_relative_eq!(c.mean_offset_deg, 0.0, epsilon = 1e-12);
        assert_relative_eq!(c.rmse_after_offset_deg, 3.0, epsilon = 1e-12);
        assert!(c.pearson_c.is_nan());
    }

    #[test]
    fn limits_of_agreement_are_the_offset_and_the_sample_spread() {
        // Errors 1, 3, 1, 3: offset 2, sample variance (4 * 1²) / 3, so the
        // limits are 2 ± 1.96 * sqrt(4/3) = 2 ± 2.2632.
        let t: Vec<f64> = (0..4).map(f64::from).collect();
        let reference = series(t.clone(), vec![10.0; 4]);
        let est = series(t, vec![11.0, 13.0, 11.0, 13.0]);
        let c = one(&est, &reference, ScoreOptions::default());
        let half = 1.96 * (4.0f64 / 3.0).sqrt();
        assert_relative_eq!(c.limits_of_agreement_deg.0, 2.0 - half, epsilon = 1e-12);
        assert_relative_eq!(c.limits_of_agreement_deg.1, 2.0 + half, epsilon = 1e-12);
        // One pair has no spread to tell.
        let single = one(
            &series(vec![0.0], vec![1.0]),
            &series(vec![0.0], vec![0.0]),
            ScoreOptions::default(),
        );
        assert!(single.limits_of_agreement_deg.0.is_nan());
    }

    #[test]
    fn gaps_on_either_side_are_skipped() {
        let t: Vec<f64> = (0..6).map(f64::from).collect();
        let reference = series(t.clone(), vec![0.0, 1.0, f64::NAN, 3.0, 4.0, 5.0]);
        // The estimate's gap at t = 4 also spoils nothing else: t = 4 is a
        // sample time, so its neighbours t = 3 and 5 are read exactly.
        let est = series(t, vec![1.0, 2.0, 3.0, 4.0, f64::NAN, 6.0]);
        let c = one(&est, &reference, ScoreOptions::default());
        assert_eq!(c.samples, 4);
        assert_relative_eq!(c.rmse_deg, 1.0, epsilon = 1e-12);
    }

    #[test]
    fn only_the_common_span_and_the_interval_count() {
        let reference = sampled(10.0, 10.0, |t| t);
        let est = series(vec![2.0, 6.0], vec![2.0, 6.0]);
        let c = one(&est, &reference, ScoreOptions::default());
        assert_eq!(c.samples, 41);
        let options = ScoreOptions {
            interval: Some((5.0, 8.0)),
            ..Default::default()
        };
        assert_eq!(one(&est, &reference, options).samples, 11);
    }

    #[test]
    fn irregular_times_resample_exactly_on_a_straight_line() {
        let est_t: Vec<f64> = (0..200).map(|i| 0.013 * f64::from(i).powf(1.3)).collect();
        let est = series(est_t.clone(), est_t.iter().map(|t| 3.0 * t + 1.0).collect());
        let reference = sampled(250.0, 10.0, |t| 3.0 * t + 1.0);
        let c = one(&est, &reference, ScoreOptions::default());
        assert!(c.samples > 2000);
        assert!(c.rmse_deg < 1e-9, "{c:?}");
    }

    #[test]
    fn the_lag_of_a_delayed_estimate_is_found() {
        let reference = sampled(250.0, 8.0, wave);
        for delay in [0.037, -0.0213, 0.0] {
            let est = sampled(100.0, 8.0, |t| wave(t - delay) + 5.0);
            let options = ScoreOptions {
                max_lag_s: Some(0.1),
                ..Default::default()
            };
            let c = one(&est, &reference, options);
            assert!((c.lag_s - delay).abs() < 5e-4, "{delay}: {c:?}");
            assert!(c.pearson_c > 0.99999, "{c:?}");
            assert!(c.rmse_after_offset_deg < 0.05, "{c:?}");
            assert_relative_eq!(c.mean_offset_deg, 5.0, epsilon = 0.01);
        }
    }

    #[test]
    fn a_lag_beyond_the_range_stops_at_its_edge() {
        let reference = sampled(250.0, 8.0, wave);
        let est = sampled(250.0, 8.0, |t| wave(t - 0.2));
        let options = ScoreOptions {
            max_lag_s: Some(0.05),
            lag_step_s: Some(0.01),
            ..Default::default()
        };
        assert_relative_eq!(one(&est, &reference, options).lag_s, 0.05, epsilon = 1e-12);
    }

    #[test]
    fn any_column_name_can_be_scored_and_missing_ones_are_named() {
        let mut est = sampled(10.0, 1.0, |t| t);
        est.columns[0].0 = "knee_rate_deg_s".into();
        let c = score(&est, &est, &["knee_rate_deg_s"], &ScoreOptions::default()).unwrap();
        assert_eq!(c[0].column, "knee_rate_deg_s");
        let e = score(&est, &est, &["nope"], &ScoreOptions::default()).unwrap_err();
        assert_eq!(e.to_string(), "the estimate has no column 'nope'");
    }

    #[test]
    fn no_overlap_gives_no_samples_and_nan_scores() {
        let reference = series(vec![0.0, 1.0], vec![1.0, 2.0]);
        let est = series(vec![5.0, 6.0], vec![1.0, 2.0]);
        let c = one(&est, &reference, ScoreOptions::default());
        assert_eq!(c.samples, 0);
        assert!(c.rmse_deg.is_nan() && c.pearson_c.is_nan());
    }

    #[test]
    fn invalid_series_and_options_are_rejected() {
        let good = series(vec![0.0, 1.0], vec![1.0, 2.0]);
        let bad = series(vec![0.0, 0.0], vec![1.0, 2.0]);
        let e = score(&good, &bad, &[KNEE], &ScoreOptions::default()).unwrap_err();
        assert!(matches!(
            e,
            ScoreError::InvalidSeries {
                side: Side::Reference,
                source: SeriesError::TimeNotIncreasing { row: 1, .. }
            }
        ));
        let short = series(vec![0.0, 1.0], vec![1.0]);
        assert!(short.check().is_err());
        let options = ScoreOptions {
            max_lag_s: Some(-1.0),
            ..Default::default()
        };
        assert!(score(&good, &good, &[KNEE], &options).is_err());
        let options = ScoreOptions {
            interval: Some((2.0, 1.0)),
            ..Default::default()
        };
        assert!(score(&good, &good, &[KNEE], &options).is_err());
    }

    #[test]
    fn parabola_vertex_of_a_symmetric_peak_is_centred() {
        assert_eq!(parabola_vertex(1.0, 2.0, 1.0), Some(0.0));
        assert_relative_eq!(
            parabola_vertex(0.0, 1.0, 0.5).unwrap(),
            0.1666,
            epsilon = 1e-3
        );
        assert_eq!(parabola_vertex(1.0, 0.0, 1.0), None);
    }

    /// Interpolation found by a search over the whole series each time:
    /// what reading it from a moving cursor must give.
    fn searched(times: &[f64], values: &[f64], x: f64) -> f64 {
        let i = times.partition_point(|&t| t < x);
        interpolate_at(times, values, i, x)
    }

    proptest::proptest! {
        #[test]
        fn the_cursor_reads_what_a_search_reads(
            steps in proptest::collection::vec(0.001f64..0.5, 1..300),
            gaps in proptest::collection::vec(proptest::bool::weighted(0.1), 300),
            queries in proptest::collection::vec(-1.0f64..160.0, 1..400),
            sorted in proptest::bool::ANY,
        ) {
            let times: Vec<f64> = steps.iter().scan(0.0, |t, s| { *t += s; Some(*t) }).collect();
            let values: Vec<f64> = times
                .iter()
                .zip(&gaps)
                .map(|(t, gap)| if *gap { f64::NAN } else { (t * 3.0).sin() })
                .collect();
            // Increasing queries (a reference's times), or any order, with
            // sample times themselves and NaN among them.
            let mut at = queries.clone();
            at.extend(times.iter().step_by(7));
            at.push(f64::NAN);
            if sorted {
                at.sort_by(f64::total_cmp);
            }
            let read = resample_linear(&times, &values, &at);
            for (x, got) in at.iter().zip(read) {
                let want = searched(&times, &values, *x);
                proptest::prop_assert!(
                    got.to_bits() == want.to_bits(),
                    "at {}: {} vs {}", x, got, want
                );
            }
        }

        #[test]
        fn scores_never_panic_and_stay_in_range(
            values in proptest::collection::vec(-1e3f64..1e3, 2..40),
            shift in -5.0f64..5.0,
        ) {
            let t: Vec<f64> = (0..values.len()).map(|i| i as f64 * 0.1).collect();
            let reference = series(t.clone(), values.clone());
            let est = series(t.iter().map(|t| t + shift * 0.01).collect(), values);
            let options = ScoreOptions { max_lag_s: Some(0.3), ..Default::default() };
            let c = one(&est, &reference, options);
            proptest::prop_assert!(c.pearson_c.is_nan() || c.pearson_c.abs() <= 1.0);
            proptest::prop_assert!(c.rmse_deg.is_nan() || c.rmse_deg >= c.rmse_after_offset_deg - 1e-9);
        }
    }
}
