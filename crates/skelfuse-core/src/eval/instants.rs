//! Which instants a figure of whole skeletons shows (the paper's Figure 3):
//! for each joint angle, the camera frame where the Kinect departs most
//! from the gold standard (where fusion matters most), then instants
//! spread over the motion's phases so the figure also shows the ordinary
//! case. Only camera frames are chosen, so the Kinect skeleton drawn is
//! one the camera really produced, not an interpolation.

use super::angles::{resample_linear, AngleSeries};

/// Why an instant was chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum InstantReason {
    /// The Kinect's largest error on this angle column over the interval.
    KinectWorst {
        /// The angle column (e.g. `right_knee_flexion_deg`).
        column: String,
        /// Kinect − comparison at this instant, degrees.
        error_deg: f64,
    },
    /// The camera frame nearest the middle of phase `index` (from 0) of
    /// `count` equal phases of the interval.
    Phase {
        /// The phase, from 0.
        index: usize,
        /// How many phases the interval was split into.
        count: usize,
    },
}

/// One chosen instant: a camera frame's time on the session clock.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureInstant {
    /// Session clock, s: the time of one row of `kinect`.
    pub time_s: f64,
    /// The row of `kinect` at that time.
    pub kinect_row: usize,
    /// Why it is shown: more than one reason when two angles' worst
    /// errors fall on the same camera frame.
    pub reasons: Vec<InstantReason>,
}

/// Up to `max` instants in time order: first, per column of `columns`, the
/// camera frame inside `interval` where |kinect − comparison| is largest
/// (skipped where they never overlap; one instant for two columns whose
/// worst is the same frame), then phase instants, each at least
/// `min_separation_s` from every instant already chosen.
pub fn figure_instants(
    kinect: &AngleSeries,
    comparison: &AngleSeries,
    columns: &[&str],
    interval: (f64, f64),
    max: usize,
    min_separation_s: f64,
) -> Vec<FigureInstant> {
    let inside: Vec<usize> = (0..kinect.time_s.len())
        .filter(|&k| (interval.0..=interval.1).contains(&kinect.time_s[k]))
        .collect();
    let times: Vec<f64> = inside.iter().map(|&k| kinect.time_s[k]).collect();
    let mut chosen: Vec<FigureInstant> = Vec::new();
    let far_from = |chosen: &[FigureInstant], t: f64| {
        chosen
            .iter()
            .all(|c| (c.time_s - t).abs() >= min_separation_s)
    };
    for &column in columns {
        if chosen.len() >= max {
            break;
        }
        let (Some(camera), Some(truth)) = (kinect.column(column), comparison.column(column)) else {
            continue;
        };
        let truth_at = resample_linear(&comparison.time_s, truth, &times);
        let worst = inside
            .iter()
            .zip(&truth_at)
            .map(|(&k, &r)| (k, camera[k] - r))
            .filter(|(_, e)| e.is_finite())
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
        if let Some((k, error_deg)) = worst {
            let reason = InstantReason::KinectWorst {
                column: column.to_string(),
                error_deg,
            };
            match chosen.iter_mut().find(|c| c.kinect_row == k) {
                Some(same) => same.reasons.push(reason),
                None => chosen.push(FigureInstant {
                    time_s: kinect.time_s[k],
                    kinect_row: k,
                    reasons: vec![reason],
                }),
            }
        }
    }
    let count = max.saturating_sub(chosen.len());
    let span = interval.1 - interval.0;
    for index in 0..count {
        let middle = interval.0 + span * (index as f64 + 0.5) / count as f64;
        let Some(k) = nearest(&times, middle).map(|i| inside[i]) else {
            break;
        };
        if far_from(&chosen, kinect.time_s[k]) {
            chosen.push(FigureInstant {
                time_s: kinect.time_s[k],
                kinect_row: k,
                reasons: vec![InstantReason::Phase { index, count }],
            });
        }
    }
    chosen.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    chosen
}

/// The index of the time in `sorted` nearest `t`.
pub fn nearest(sorted: &[f64], t: f64) -> Option<usize> {
    let i = sorted.partition_point(|&s| s < t);
    let before = i.checked_sub(1);
    let after = (i < sorted.len()).then_some(i);
    match (before, after) {
        (Some(b), Some(a)) => Some(if t - sorted[b] <= sorted[a] - t { b } else { a }),
        (b, a) => b.or(a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(time_s: Vec<f64>, column: &str, values: Vec<f64>) -> AngleSeries {
        AngleSeries {
            time_s,
            columns: vec![(column.to_string(), values)],
        }
    }

    #[test]
    fn the_worst_camera_frame_of_each_column_then_the_phases() {
        // Camera at 10 Hz over 0..10 s reading the truth (a ramp) plus a
        // 30° error at 2.3 s and a 10° one at 7.7 s (the 30 wins), and a
        // comparison at 100 Hz.
        let cam_t: Vec<f64> = (0..=100).map(|k| k as f64 * 0.1).collect();
        let camera: Vec<f64> = cam_t
            .iter()
            .map(|&t| {
                let bump = match (t * 10.0).round() as i64 {
                    23 => 30.0,
                    77 => -10.0,
                    _ => 0.0,
                };
                2.0 * t + bump
            })
            .collect();
        let ref_t: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.01).collect();
        let truth: Vec<f64> = ref_t.iter().map(|&t| 2.0 * t).collect();
        let c = "right_knee_flexion_deg";
        let instants = figure_instants(
            &series(cam_t, c, camera),
            &series(ref_t, c, truth),
            &[c],
            (1.0, 9.0),
            3,
            1.0,
        );
        let times: Vec<f64> = instants.iter().map(|i| i.time_s).collect();
        // The worst at 2.3 s; phases of 8 s / 2 = 4 s around 3 and 7 s: the
        // one at 3.0 s is within 1 s of 2.3 and dropped.
        assert_eq!(instants.len(), 2, "{instants:?}");
        assert!((times[0] - 2.3).abs() < 1e-9 && (times[1] - 7.0).abs() < 1e-9);
        match &instants[0].reasons[..] {
            [InstantReason::KinectWorst { column, error_deg }] => {
                assert_eq!(column, c);
                assert!((error_deg - 30.0).abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            instants[1].reasons,
            [InstantReason::Phase { index: 1, count: 2 }]
        );
        assert_eq!(instants[0].kinect_row, 23);
    }

    #[test]
    fn two_angles_worst_on_one_frame_share_it_and_near_ones_each_get_theirs() {
        let t: Vec<f64> = (0..50).map(|k| k as f64 * 0.1).collect();
        let spike =
            |at: usize| -> Vec<f64> { (0..50).map(|k| if k == at { 40.0 } else { 0.0 }).collect() };
        let zeros = vec![0.0; 50];
        let camera = |a: usize, b: usize| AngleSeries {
            time_s: t.clone(),
            columns: vec![("a".into(), spike(a)), ("b".into(), spike(b))],
        };
        let truth = AngleSeries {
            time_s: t.clone(),
            columns: vec![("a".into(), zeros.clone()), ("b".into(), zeros)],
        };
        let shared = figure_instants(&camera(20, 20), &truth, &["a", "b"], (0.0, 4.9), 2, 1.0);
        assert_eq!(shared.len(), 1, "{shared:?}");
        assert_eq!(shared[0].reasons.len(), 2);
        // 0.2 s apart, closer than the separation: still one each.
        let near = figure_instants(&camera(20, 22), &truth, &["a", "b"], (0.0, 4.9), 2, 1.0);
        assert_eq!(
            near.iter().map(|i| i.kinect_row).collect::<Vec<_>>(),
            [20, 22]
        );
    }

    #[test]
    fn no_overlap_gives_phases_only_and_no_frames_nothing() {
        let c = "left_elbow_flexion_deg";
        let camera = series(vec![0.0, 1.0, 2.0], c, vec![1.0, 2.0, 3.0]);
        let elsewhere = series(vec![50.0, 51.0], c, vec![0.0, 0.0]);
        let instants = figure_instants(&camera, &elsewhere, &[c], (0.0, 2.0), 2, 0.5);
        assert_eq!(instants.len(), 2);
        assert!(instants
            .iter()
            .all(|i| matches!(i.reasons[..], [InstantReason::Phase { .. }])));
        assert!(figure_instants(&camera, &camera, &[c], (10.0, 20.0), 4, 0.5).is_empty());
    }

    #[test]
    fn nearest_takes_the_closer_neighbour() {
        let t = [0.0, 1.0, 3.0];
        assert_eq!(nearest(&t, -5.0), Some(0));
        assert_eq!(nearest(&t, 1.9), Some(1));
        assert_eq!(nearest(&t, 2.1), Some(2));
        assert_eq!(nearest(&t, 9.0), Some(2));
        assert_eq!(nearest(&[], 1.0), None);
    }
}
