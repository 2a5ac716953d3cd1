//! Ball contact of a kick from the kicking leg's shank sensor: the instant
//! the shank's angular rate peaks in a kicking swing.
//!
//! Why that instant: in an instep kick the shank is whipped forward by knee
//! extension and the foot's speed peaks at ball contact (Lees & Nolan 1998,
//! J Sports Sci 16:211); the shank's angular velocity peaks within a few
//! milliseconds of impact and drops through it (Nunome et al. 2006, J
//! Sports Sci 24:11). A real impact would also show as a spike on the
//! shank's accelerometer, but that needs a ball: motion-capture kicks
//! (CMU 11, "kick soccer ball") have none in the simulated sessions, so the
//! rate peak is the cue that holds for both.
//!
//! A kicking swing is a stretch where the shank's angular rate exceeds
//! `min_rate_rad_s`; stretches closer than `merge_s` are one swing (a dip
//! below the threshold within the whip). The threshold separates a kick
//! from walking and running swings only roughly (see its notes), so the
//! detection is for trials the user declares a kick (`fuse --kick`), not
//! run on every session.

use nalgebra::Vector3;

/// Settings of the ball-contact detection.
#[derive(Debug, Clone, PartialEq)]
pub struct KickSettings {
    /// A kicking swing's shank rate exceeds this, rad/s.
    pub min_rate_rad_s: f64,
    /// Stretches above the threshold closer than this are one swing, s.
    pub merge_s: f64,
}

impl Default for KickSettings {
    fn default() -> Self {
        Self {
            // The shank peaks at about 6 rad/s in a walking swing (Aminian
            // et al. 2002, J Biomech 35:689: 300-400 °/s) and 9 rad/s for
            // the support leg of the CMU kick; a kicking shank at 15-30
            // rad/s (19 rad/s in CMU 11_01). 12 rad/s lies between.
            min_rate_rad_s: 12.0,
            // The whip of a kick lasts about 0.1-0.2 s.
            merge_s: 0.2,
        }
    }
}

/// The ball contacts (s) among `times`, with `gyr` (rad/s, any frame:
/// only its norm counts) on the same samples. Non-finite samples are below
/// the threshold.
pub fn ball_contacts(times: &[f64], gyr: &[Vector3<f64>], settings: &KickSettings) -> Vec<f64> {
    let n = times.len().min(gyr.len());
    let rate = |k: usize| {
        let r = gyr[k].norm();
        if r.is_finite() {
            r
        } else {
            0.0
        }
    };
    // Stretches (first, last) above the threshold, merged when close.
    let mut swings: Vec<(usize, usize)> = Vec::new();
    let mut k = 0;
    while k < n {
        if rate(k) < settings.min_rate_rad_s {
            k += 1;
            continue;
        }
        let first = k;
        while k < n && rate(k) >= settings.min_rate_rad_s {
            k += 1;
        }
        match swings.last_mut() {
            Some(last) if times[first] - times[last.1] < settings.merge_s => last.1 = k - 1,
            _ => swings.push((first, k - 1)),
        }
    }
    swings
        .into_iter()
        .filter_map(|(a, b)| {
            let peak = (a..=b).max_by(|&i, &j| rate(i).total_cmp(&rate(j)))?;
            Some(times[peak])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 256 Hz; the rate is a Gaussian bump of `peak` rad/s at each centre.
    fn bumps(peaks: &[(f64, f64)]) -> (Vec<f64>, Vec<Vector3<f64>>) {
        let times: Vec<f64> = (0..(6.0 * 256.0) as usize)
            .map(|k| k as f64 / 256.0)
            .collect();
        let gyr = times
            .iter()
            .map(|&t| {
                let z: f64 = peaks
                    .iter()
                    .map(|(c, p)| p * (-((t - c) / 0.05).powi(2)).exp())
                    .sum();
                Vector3::new(0.5, 0.0, -z)
            })
            .collect();
        (times, gyr)
    }

    #[test]
    fn kicks_at_their_rate_peak_and_walking_swings_ignored() {
        let (times, gyr) = bumps(&[(1.0, 6.0), (2.5, 20.0), (4.0, 7.0), (5.0, 25.0)]);
        let found = ball_contacts(&times, &gyr, &KickSettings::default());
        assert_eq!(found.len(), 2, "{found:?}");
        assert!((found[0] - 2.5).abs() < 1.0 / 256.0, "{found:?}");
        assert!((found[1] - 5.0).abs() < 1.0 / 256.0, "{found:?}");
    }

    #[test]
    fn a_dip_within_the_whip_is_one_kick_and_gaps_are_quiet() {
        // Two peaks 0.15 s apart dip below the threshold between them.
        let (times, mut gyr) = bumps(&[(2.0, 16.0), (2.15, 22.0)]);
        let found = ball_contacts(&times, &gyr, &KickSettings::default());
        assert_eq!(found.len(), 1, "{found:?}");
        assert!((found[0] - 2.15).abs() < 0.01, "{found:?}");
        for g in gyr.iter_mut().take(100) {
            *g = Vector3::new(f64::NAN, 0.0, 0.0);
        }
        assert_eq!(
            ball_contacts(&times, &gyr, &KickSettings::default()).len(),
            1
        );
        assert!(ball_contacts(&[], &[], &KickSettings::default()).is_empty());
    }
}
