//! A study's summary: the per-session scores of many sessions gathered per
//! method and joint, as a paper's results table reports them (mean ± sd over
//! the sessions, median, best and worst session).

use super::angles::ColumnScore;

/// One session's scores, per method (e.g. `fused`, `Kinect`).
#[derive(Debug, Clone, PartialEq)]
pub struct SessionScores {
    pub session: String,
    pub methods: Vec<(String, Vec<ColumnScore>)>,
}

/// Mean, sample standard deviation, median and range over the sessions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    pub mean: f64,
    /// Sample standard deviation (n − 1); NaN for one session.
    pub sd: f64,
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    /// The spread of the finite values; `None` when there are none.
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = if v.len() > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            f64::NAN
        };
        let mid = v.len() / 2;
        let median = if v.len() % 2 == 1 {
            v[mid]
        } else {
            0.5 * (v[mid - 1] + v[mid])
        };
        Some(Self {
            mean,
            sd,
            median,
            min: v[0],
            max: v[v.len() - 1],
        })
    }
}

/// One method's one joint over the study.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSummary {
    pub method: String,
    pub column: String,
    /// Sessions whose score for this joint is known (finite).
    pub sessions: usize,
    pub rmse_deg: Spread,
    pub pearson_c: Spread,
    pub mean_offset_deg: Spread,
    /// The session with the largest RMSE.
    pub worst_session: String,
}

/// Per method and joint, in the order they first appear; a joint no
/// session scored (all NaN) is left out.
pub fn summarise(sessions: &[SessionScores]) -> Vec<JointSummary> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for s in sessions {
        for (method, scores) in &s.methods {
            for c in scores {
                let key = (method.clone(), c.column.clone());
                if !keys.contains(&key) {
                    keys.push(key);
                }
            }
        }
    }
    keys.into_iter()
        .filter_map(|(method, column)| {
            let found: Vec<(&str, &ColumnScore)> = sessions
                .iter()
                .filter_map(|s| {
                    let (_, scores) = s.methods.iter().find(|(m, _)| *m == method)?;
                    let score = scores.iter().find(|c| c.column == column)?;
                    score
                        .rmse_deg
                        .is_finite()
                        .then_some((s.session.as_str(), score))
                })
                .collect();
            let pick = |f: fn(&ColumnScore) -> f64| -> Vec<f64> {
                found.iter().map(|(_, c)| f(c)).collect()
            };
            let rmse_deg = Spread::of(&pick(|c| c.rmse_deg))?;
            let worst_session = found
                .iter()
                .max_by(|a, b| a.1.rmse_deg.total_cmp(&b.1.rmse_deg))
                .map(|(s, _)| s.to_string())
                .unwrap_or_default();
            let nan = Spread {
                mean: f64::NAN,
                sd: f64::NAN,
                median: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
            };
            Some(JointSummary {
                sessions: found.len(),
                rmse_deg,
                pearson_c: Spread::of(&pick(|c| c.pearson_c)).unwrap_or(nan),
                mean_offset_deg: Spread::of(&pick(|c| c.mean_offset_deg)).unwrap_or(nan),
                worst_session,
                method,
                column,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(column: &str, rmse: f64, c: f64, offset: f64) -> ColumnScore {
        ColumnScore {
            column: column.into(),
            samples: 100,
            rmse_deg: rmse,
            pearson_c: c,
            mean_offset_deg: offset,
            rmse_after_offset_deg: (rmse * rmse - offset * offset).max(0.0).sqrt(),
            limits_of_agreement_deg: (f64::NAN, f64::NAN),
            lag_s: 0.0,
        }
    }

    #[test]
    fn spreads_by_hand() {
        let s = Spread::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
        assert_eq!(s.mean, 5.0);
        // Sum of squares 32 over n − 1 = 7.
        assert!((s.sd - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
        assert_eq!((s.median, s.min, s.max), (4.5, 2.0, 9.0));
        let one = Spread::of(&[3.0, f64::NAN]).unwrap();
        assert_eq!((one.mean, one.median), (3.0, 3.0));
        assert!(one.sd.is_nan());
        assert_eq!(Spread::of(&[f64::NAN]), None);
    }

    #[test]
    fn joints_are_gathered_across_sessions_and_gaps_left_out() {
        let sessions = vec![
            SessionScores {
                session: "a".into(),
                methods: vec![(
                    "fused".into(),
                    vec![
                        score("knee", 1.0, 0.99, 0.5),
                        score("elbow", 2.0, 0.9, -1.0),
                    ],
                )],
            },
            SessionScores {
                session: "b".into(),
                methods: vec![(
                    "fused".into(),
                    vec![
                        score("knee", 3.0, 0.97, 1.5),
                        score("elbow", f64::NAN, f64::NAN, f64::NAN),
                    ],
                )],
            },
        ];
        let summary = summarise(&sessions);
        assert_eq!(summary.len(), 2);
        let knee = &summary[0];
        assert_eq!(
            (knee.method.as_str(), knee.column.as_str(), knee.sessions),
            ("fused", "knee", 2)
        );
        assert_eq!(knee.rmse_deg.mean, 2.0);
        assert!((knee.rmse_deg.sd - 2f64.sqrt()).abs() < 1e-12);
        assert!((knee.pearson_c.mean - 0.98).abs() < 1e-12);
        assert_eq!(knee.mean_offset_deg.mean, 1.0);
        assert_eq!(knee.worst_session, "b");
        let elbow = &summary[1];
        assert_eq!(elbow.sessions, 1, "the NaN session is not counted");
        assert_eq!(elbow.rmse_deg.mean, 2.0);
    }
}
