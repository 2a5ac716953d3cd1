//! A study's summary: the per-session scores of many sessions gathered per
//! method and joint, as a paper's results table reports them (mean ± sd over
//! the sessions, median, best and worst session).

use super::angles::ColumnScore;

/// One session's scores, per method (e.g. `fused`, `Kinect`).
#[derive(Debug, Clone, PartialEq)]
pub struct SessionScores {
    /// Name of the session, as the study's tables show it.
    pub session: String,
    /// Per method, in report order: its name and its per-column scores.
    pub methods: Vec<(String, Vec<ColumnScore>)>,
}

/// Mean, sample standard deviation, median and range over the sessions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Mean of the values.
    pub mean: f64,
    /// Sample standard deviation (n − 1); NaN for one session.
    pub sd: f64,
    /// Median of the values.
    pub median: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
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

/// Limits of agreement over a study's sessions, each with many instants:
/// Bland & Altman's method for repeated measurements where the true value
/// varies (Bland & Altman 2007, Stat Methods Med Res 16:571, section 5).
/// The spread is the between-session variance of the sessions' mean
/// differences plus the within-session variance, from a one-way analysis of
/// variance of the differences by session, so a study's limits say where
/// 95 % of a new session's instants would fall, not only its mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PooledAgreement {
    /// Mean difference over every instant of every session, degrees.
    pub bias_deg: f64,
    /// Between-session variance (0 when the sessions' means differ less
    /// than their instants would make them), degrees².
    pub between_var: f64,
    /// Within-session variance, degrees².
    pub within_var: f64,
}

impl PooledAgreement {
    /// From each session's (instants, mean difference, standard deviation
    /// of its differences about that mean, divided by the instants: the
    /// score's `rmse_after_offset_deg`); sessions with fewer than two
    /// instants or a non-finite figure are left out. `None` for fewer than
    /// two sessions (no between-session variance to speak of).
    pub fn of(sessions: &[(usize, f64, f64)]) -> Option<Self> {
        let used: Vec<(f64, f64, f64)> = sessions
            .iter()
            .filter(|(m, mean, sd)| *m >= 2 && mean.is_finite() && sd.is_finite())
            .map(|&(m, mean, sd)| (m as f64, mean, sd))
            .collect();
        let n = used.len() as f64;
        if used.len() < 2 {
            return None;
        }
        let total: f64 = used.iter().map(|u| u.0).sum();
        let bias_deg = used.iter().map(|(m, mean, _)| m * mean).sum::<f64>() / total;
        let ss_between: f64 = used
            .iter()
            .map(|(m, mean, _)| m * (mean - bias_deg).powi(2))
            .sum();
        let ss_within: f64 = used.iter().map(|(m, _, sd)| m * sd * sd).sum();
        let ms_between = ss_between / (n - 1.0);
        let within_var = ss_within / (total - n);
        let sum_sq: f64 = used.iter().map(|u| u.0 * u.0).sum();
        let divisor = (total * total - sum_sq) / ((n - 1.0) * total);
        let between_var = ((ms_between - within_var) / divisor).max(0.0);
        Some(Self {
            bias_deg,
            between_var,
            within_var,
        })
    }

    /// The 95 % limits: bias ± 1.96 total standard deviations.
    pub fn limits_deg(&self) -> (f64, f64) {
        let sd = (self.between_var + self.within_var).sqrt();
        (self.bias_deg - 1.96 * sd, self.bias_deg + 1.96 * sd)
    }
}

/// One method's one joint over the study.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSummary {
    /// Name of the method (e.g. `fused`, `Kinect`).
    pub method: String,
    /// The scored angle column (e.g. `right_knee_flexion_deg`).
    pub column: String,
    /// Sessions whose score for this joint is known (finite).
    pub sessions: usize,
    /// Spread of the sessions' RMSE, degrees (deg/s for a `<method> velocity` method).
    pub rmse_deg: Spread,
    /// Spread of the sessions' Pearson correlation C.
    pub pearson_c: Spread,
    /// Spread of the sessions' mean offset (estimate − reference), degrees (deg/s for a velocity method).
    pub mean_offset_deg: Spread,
    /// The session with the largest RMSE.
    pub worst_session: String,
    /// Bland–Altman over the sessions' instants; `None` with one session.
    pub agreement: Option<PooledAgreement>,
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
                agreement: PooledAgreement::of(
                    &found
                        .iter()
                        .map(|(_, c)| (c.samples, c.mean_offset_deg, c.rmse_after_offset_deg))
                        .collect::<Vec<_>>(),
                ),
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

    /// The analysis of variance by hand over the differences themselves.
    fn by_hand(groups: &[Vec<f64>]) -> (f64, f64, f64) {
        let all: Vec<f64> = groups.iter().flatten().copied().collect();
        let big_n = all.len() as f64;
        let n = groups.len() as f64;
        let mean = all.iter().sum::<f64>() / big_n;
        let means: Vec<f64> = groups
            .iter()
            .map(|g| g.iter().sum::<f64>() / g.len() as f64)
            .collect();
        let ssb: f64 = groups
            .iter()
            .zip(&means)
            .map(|(g, m)| g.len() as f64 * (m - mean).powi(2))
            .sum();
        let ssw: f64 = groups
            .iter()
            .zip(&means)
            .map(|(g, m)| g.iter().map(|d| (d - m).powi(2)).sum::<f64>())
            .sum();
        let msw = ssw / (big_n - n);
        let sum_sq: f64 = groups.iter().map(|g| (g.len() * g.len()) as f64).sum();
        let divisor = (big_n * big_n - sum_sq) / ((n - 1.0) * big_n);
        (mean, ((ssb / (n - 1.0) - msw) / divisor).max(0.0), msw)
    }

    fn summary_of(g: &[f64]) -> (usize, f64, f64) {
        let m = g.iter().sum::<f64>() / g.len() as f64;
        let sd = (g.iter().map(|d| (d - m).powi(2)).sum::<f64>() / g.len() as f64).sqrt();
        (g.len(), m, sd)
    }

    #[test]
    fn pooled_limits_are_bland_and_altman_s_for_repeated_measures() {
        // Three sessions of unequal length whose means differ.
        let groups = [
            vec![1.0, 2.0, 3.0, 2.5],
            vec![-1.0, 0.0, 0.5],
            vec![4.0, 3.0, 5.0, 4.5, 3.5],
        ];
        let (mean, between, within) = by_hand(&groups);
        let pooled =
            PooledAgreement::of(&groups.iter().map(|g| summary_of(g)).collect::<Vec<_>>()).unwrap();
        assert!((pooled.bias_deg - mean).abs() < 1e-12);
        assert!((pooled.between_var - between).abs() < 1e-12);
        assert!((pooled.within_var - within).abs() < 1e-12);
        // Means 2.125, -1/6, 4: far apart next to their instants' spread.
        assert!(pooled.between_var > 3.0 * pooled.within_var);
        let (low, high) = pooled.limits_deg();
        let sd = (between + within).sqrt();
        assert!((low - (mean - 1.96 * sd)).abs() < 1e-12);
        assert!((high - (mean + 1.96 * sd)).abs() < 1e-12);
        // Identical sessions: no between-session variance, and the limits
        // are those of the instants.
        let same = [vec![1.0, 3.0], vec![1.0, 3.0]];
        let p =
            PooledAgreement::of(&same.iter().map(|g| summary_of(g)).collect::<Vec<_>>()).unwrap();
        assert_eq!(p.between_var, 0.0);
        // Four instants about 2 ± 1, two groups: 4 / (4 − 2) = 2.
        assert!((p.within_var - 2.0).abs() < 1e-12);
        assert_eq!(PooledAgreement::of(&[(10, 1.0, 0.5)]), None);
        assert_eq!(PooledAgreement::of(&[(10, 1.0, 0.5), (1, 2.0, 0.0)]), None);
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
