//! The ordinary (unweighted) least-squares straight line that the clock fit,
//! the IMU take-off and the Kinect flight fit share, kept as centred sums:
//! times tens of seconds from 0 would otherwise cost digits in the normal
//! equations.

/// `y ~ mean_y + slope * (x - mean_x)`, from the centred sums of the points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LineFit {
    pub n: usize,
    pub mean_x: f64,
    pub mean_y: f64,
    /// `sum (x - mean_x)^2`: 0 when the x do not spread.
    pub sxx: f64,
    /// `sum (x - mean_x) (y - mean_y)`.
    pub sxy: f64,
}

impl LineFit {
    /// `None` without points.
    pub fn new(points: &[(f64, f64)]) -> Option<Self> {
        if points.is_empty() {
            return None;
        }
        let n = points.len();
        let mean_x = points.iter().map(|p| p.0).sum::<f64>() / n as f64;
        let mean_y = points.iter().map(|p| p.1).sum::<f64>() / n as f64;
        let (sxx, sxy) = points.iter().fold((0.0, 0.0), |(sxx, sxy), &(x, y)| {
            let (dx, dy) = (x - mean_x, y - mean_y);
            (sxx + dx * dx, sxy + dx * dy)
        });
        Some(Self {
            n,
            mean_x,
            mean_y,
            sxx,
            sxy,
        })
    }

    /// `None` when the x do not spread: every slope fits equally well.
    pub fn slope(&self) -> Option<f64> {
        (self.sxx > 0.0).then(|| self.sxy / self.sxx)
    }

    /// The line's value at `x = 0` for a given slope.
    pub fn intercept(&self, slope: f64) -> f64 {
        self.mean_y - slope * self.mean_x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn matches_the_closed_form_normal_equations() {
        // (0, 0), (1, 1), (2, 3): mean (1, 4/3), sxx = 2, sxy = 3, so
        // slope 3/2 and intercept 4/3 - 3/2 = -1/6.
        let fit = LineFit::new(&[(0.0, 0.0), (1.0, 1.0), (2.0, 3.0)]).unwrap();
        assert_eq!(fit.n, 3);
        assert_abs_diff_eq!(fit.sxx, 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(fit.sxy, 3.0, epsilon = 1e-12);
        let slope = fit.slope().unwrap();
        assert_abs_diff_eq!(slope, 1.5, epsilon = 1e-12);
        assert_abs_diff_eq!(fit.intercept(slope), -1.0 / 6.0, epsilon = 1e-12);
    }

    #[test]
    fn an_exact_line_far_from_zero_is_recovered() {
        let points: Vec<(f64, f64)> = (0..6)
            .map(|i| {
                let x = 1000.0 + 0.5 * f64::from(i);
                (x, -7.25 + 0.003 * x)
            })
            .collect();
        let fit = LineFit::new(&points).unwrap();
        let slope = fit.slope().unwrap();
        assert_abs_diff_eq!(slope, 0.003, epsilon = 1e-12);
        assert_abs_diff_eq!(fit.intercept(slope), -7.25, epsilon = 1e-9);
    }

    #[test]
    fn no_points_or_no_spread_has_no_slope() {
        assert_eq!(LineFit::new(&[]), None);
        assert_eq!(LineFit::new(&[(2.0, 5.0)]).unwrap().slope(), None);
        assert_eq!(
            LineFit::new(&[(2.0, 5.0), (2.0, 6.0)]).unwrap().slope(),
            None
        );
    }
}
