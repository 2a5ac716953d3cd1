//! The one frame rate the export formats need: C3D and BVH have a rate and
//! no time column, so a series is written on a uniform grid, its own when
//! it already is one (the fused output is `first + k / rate`, exact to
//! rounding), or the median step's from its first instant, resampled.

use skelfuse_core::imu::median_step;

/// Relative to a step: within this of `t0 + k·step` is on the grid. Leaves
/// only floating-point noise, so a genuinely uneven series is resampled.
const UNIFORM_TOLERANCE: f64 = 1e-6;

/// Why a series has no grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridError {
    /// Fewer than two instants: no step.
    TooFew(usize),
    /// The instant at this index is not finite or not after the previous.
    BadTime(usize),
}

/// The grid a series is written on.
#[derive(Debug, Clone, PartialEq)]
pub struct UniformGrid {
    /// Time between grid instants, s (the series' own step, or its median step when resampled).
    pub step: f64,
    /// The instants to resample to; `None` when the series' own are
    /// uniform.
    pub resample_to: Option<Vec<f64>>,
}

/// See the module notes.
pub fn uniform_grid(time_s: &[f64]) -> Result<UniformGrid, GridError> {
    if time_s.len() < 2 {
        return Err(GridError::TooFew(time_s.len()));
    }
    if let Some(k) =
        (0..time_s.len()).find(|&k| !time_s[k].is_finite() || (k > 0 && time_s[k] <= time_s[k - 1]))
    {
        return Err(GridError::BadTime(k));
    }
    let step = median_step(time_s).ok_or(GridError::TooFew(time_s.len()))?;
    let t0 = time_s[0];
    let uniform = time_s
        .iter()
        .enumerate()
        .all(|(k, t)| (t - (t0 + k as f64 * step)).abs() <= UNIFORM_TOLERANCE * step);
    let resample_to = (!uniform).then(|| {
        let last = time_s[time_s.len() - 1];
        // The tolerance keeps a last instant a rounding short of a grid
        // point on the grid.
        let count = ((last - t0) / step + UNIFORM_TOLERANCE).floor() as usize + 1;
        (0..count).map(|k| t0 + k as f64 * step).collect()
    });
    Ok(UniformGrid { step, resample_to })
}

/// Where `x` falls among `time_s`: the two neighbours and the fraction of
/// the way from the first; `None` outside. An instant within rounding of a
/// sample takes that sample alone, so that a gap does not grow by a frame
/// on each side when the new grid lands a hair off the old one.
pub fn bracket(time_s: &[f64], x: f64, step: f64) -> Option<(usize, usize, f64)> {
    let i = time_s.partition_point(|&t| t < x);
    let near = |k: usize| (time_s[k] - x).abs() <= UNIFORM_TOLERANCE * step;
    if i < time_s.len() && near(i) {
        return Some((i, i, 0.0));
    }
    if i > 0 && near(i - 1) {
        return Some((i - 1, i - 1, 0.0));
    }
    if i == 0 || i == time_s.len() {
        return None;
    }
    Some((i - 1, i, (x - time_s[i - 1]) / (time_s[i] - time_s[i - 1])))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_uniform_series_keeps_its_instants_and_an_uneven_one_gets_the_median_step() {
        let uniform: Vec<f64> = (0..10).map(|k| 2.0 + k as f64 / 256.0).collect();
        let g = uniform_grid(&uniform).unwrap();
        assert!((g.step - 1.0 / 256.0).abs() < 1e-15);
        assert_eq!(g.resample_to, None);
        let uneven = [0.0, 0.1, 0.2, 0.35, 0.4, 0.5];
        let g = uniform_grid(&uneven).unwrap();
        assert!((g.step - 0.1).abs() < 1e-12);
        let to = g.resample_to.unwrap();
        assert_eq!(to.len(), 6, "{to:?}");
        assert!((to[5] - 0.5).abs() < 1e-12);
        assert_eq!(uniform_grid(&[1.0]), Err(GridError::TooFew(1)));
        assert_eq!(uniform_grid(&[0.0, 0.1, 0.1]), Err(GridError::BadTime(2)));
        assert_eq!(uniform_grid(&[0.0, f64::NAN]), Err(GridError::BadTime(1)));
    }

    #[test]
    fn brackets_snap_to_a_sample_within_rounding() {
        let t = [0.0, 1.0, 2.0];
        assert_eq!(bracket(&t, 1.0 + 1e-9, 1.0), Some((1, 1, 0.0)));
        let (a, b, w) = bracket(&t, 1.25, 1.0).unwrap();
        assert_eq!((a, b), (1, 2));
        assert!((w - 0.25).abs() < 1e-12);
        assert_eq!(bracket(&t, 2.5, 1.0), None);
        assert_eq!(bracket(&t, -0.5, 1.0), None);
    }
}
