//! Uniformly sampled signals: the zero-phase Gaussian low-pass that the
//! simulator (mocap trajectories) and the motion sync (angular speeds with
//! camera gaps) share.

/// Zero-phase Gaussian smoothing of a uniformly sampled signal (`step`
/// seconds between samples, `sigma_s` the kernel's standard deviation). The
/// kernel is truncated at 4 sigma and renormalised near the ends and around
/// missing values (NaN), which stay out of the sums; a sample with no finite
/// value within the kernel stays NaN.
pub fn gaussian_smooth(values: &[f64], step: f64, sigma_s: f64) -> Vec<f64> {
    let n = values.len();
    if n == 0 || sigma_s <= 0.0 {
        return values.to_vec();
    }
    let sigma = sigma_s / step;
    let half = (4.0 * sigma).ceil() as isize;
    let weights: Vec<f64> = (-half..=half)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    (0..n as isize)
        .map(|i| {
            let (mut sum, mut wsum) = (0.0, 0.0);
            for (j, w) in weights.iter().enumerate() {
                let k = i + j as isize - half;
                if k >= 0 && (k as usize) < n && !values[k as usize].is_nan() {
                    sum += w * values[k as usize];
                    wsum += w;
                }
            }
            match wsum > 0.0 {
                true => sum / wsum,
                false => f64::NAN,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn a_line_stays_a_line_inside_and_a_gap_is_bridged_by_its_neighbours() {
        let line: Vec<f64> = (0..200).map(|i| 0.5 * i as f64).collect();
        let smooth = gaussian_smooth(&line, 0.01, 0.05);
        // A symmetric kernel keeps a line exactly, away from the ends.
        for i in 30..170 {
            assert_abs_diff_eq!(smooth[i], line[i], epsilon = 1e-9);
        }
        let mut holed = line.clone();
        holed[100] = f64::NAN;
        let bridged = gaussian_smooth(&holed, 0.01, 0.05);
        assert_abs_diff_eq!(bridged[100], line[100], epsilon = 1e-9);
        let empty = gaussian_smooth(&[f64::NAN; 5], 0.01, 0.001);
        assert!(empty.iter().all(|v| v.is_nan()));
    }
}
