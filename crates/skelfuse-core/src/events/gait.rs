//! Gait events and phases of one leg: initial contact (IC) and toe-off
//! (TO) events (found by [`super::contacts`]), the strides between ICs, and
//! a summary (cadence, stance, swing, knee range of motion).

/// What kind of gait event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GaitKind {
    /// Initial contact (IC): the foot strikes the ground, the start of stance.
    InitialContact,
    /// Toe-off (TO): the foot leaves the ground, the start of swing.
    ToeOff,
}

impl GaitKind {
    /// The kind in snake case: `initial_contact` or `toe_off` (as events.csv names the same kinds).
    pub fn as_str(self) -> &'static str {
        match self {
            GaitKind::InitialContact => "initial_contact",
            GaitKind::ToeOff => "toe_off",
        }
    }
}

/// One gait event of one leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitEvent {
    /// Session clock, seconds.
    pub time_s: f64,
    /// Whether an initial contact or a toe-off.
    pub kind: GaitKind,
}

/// One stride of one leg: from an IC to the next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stride {
    /// Time of the stride's initial contact, s, session clock.
    pub start_s: f64,
    /// Time of the next initial contact, which ends the stride, s, session clock.
    pub end_s: f64,
    /// From the IC to the TO within the stride.
    pub stance_s: f64,
    /// From that TO to the next IC.
    pub swing_s: f64,
    /// Range of the knee flexion within the stride, degrees (NaN without data).
    pub knee_rom_deg: f64,
}

/// The strides between consecutive ICs that hold exactly one TO and last
/// less than `max_stride_s` (longer is a pause, not a stride). The knee
/// flexion series `(times, degrees)` gives each stride's range of motion.
pub fn strides(
    events: &[GaitEvent],
    knee_flexion: (&[f64], &[f64]),
    max_stride_s: f64,
) -> Vec<Stride> {
    let ics: Vec<f64> = times_of(events, GaitKind::InitialContact);
    let tos: Vec<f64> = times_of(events, GaitKind::ToeOff);
    ics.windows(2)
        .filter_map(|w| {
            let (start_s, end_s) = (w[0], w[1]);
            let inside: Vec<f64> = tos
                .iter()
                .copied()
                .filter(|&t| t > start_s && t < end_s)
                .collect();
            if inside.len() != 1 || end_s - start_s > max_stride_s {
                return None;
            }
            Some(Stride {
                start_s,
                end_s,
                stance_s: inside[0] - start_s,
                swing_s: end_s - inside[0],
                knee_rom_deg: range_within(knee_flexion, start_s, end_s),
            })
        })
        .collect()
}

fn times_of(events: &[GaitEvent], kind: GaitKind) -> Vec<f64> {
    let mut t: Vec<f64> = events
        .iter()
        .filter(|e| e.kind == kind)
        .map(|e| e.time_s)
        .collect();
    t.sort_by(f64::total_cmp);
    t
}

fn range_within((times, values): (&[f64], &[f64]), start_s: f64, end_s: f64) -> f64 {
    let inside = times
        .iter()
        .zip(values)
        .filter(|(t, v)| **t >= start_s && **t <= end_s && v.is_finite())
        .map(|(_, v)| *v);
    let (lo, hi) = inside.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo <= hi {
        hi - lo
    } else {
        f64::NAN
    }
}

/// The gait of one or both legs in a few numbers; standard deviations are
/// over the strides (NaN with fewer than two).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitSummary {
    /// Number of strides summarised.
    pub strides: usize,
    /// Steps (two per stride) per minute.
    pub cadence_steps_per_min: f64,
    /// Mean stride duration, s (NaN without strides).
    pub mean_stride_s: f64,
    /// Standard deviation of the stride duration, s.
    pub sd_stride_s: f64,
    /// Mean stance duration, s.
    pub mean_stance_s: f64,
    /// Standard deviation of the stance duration, s.
    pub sd_stance_s: f64,
    /// Mean swing duration, s.
    pub mean_swing_s: f64,
    /// Standard deviation of the swing duration, s.
    pub sd_swing_s: f64,
    /// Stance as a share of the stride, percent.
    pub stance_percent: f64,
    /// Swing as a share of the stride, percent.
    pub swing_percent: f64,
    /// Mean knee flexion range of motion per stride, degrees (over the strides with knee data).
    pub mean_knee_rom_deg: f64,
    /// Standard deviation of the knee flexion range of motion per stride, degrees.
    pub sd_knee_rom_deg: f64,
}

/// Mean and sample standard deviation of the finite values.
fn mean_sd(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let sd = if v.len() < 2 {
        f64::NAN
    } else {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    (mean, sd)
}

/// The summary of the strides given (of one leg or of both): NaN fields
/// when there is nothing to average.
pub fn gait_summary(strides: &[Stride]) -> GaitSummary {
    let of = |f: &dyn Fn(&Stride) -> f64| mean_sd(strides.iter().map(f));
    let (stride_s, sd_stride_s) = of(&|s| s.end_s - s.start_s);
    let (stance, sd_stance_s) = of(&|s| s.stance_s);
    let (swing, sd_swing_s) = of(&|s| s.swing_s);
    let (rom, sd_rom) = of(&|s| s.knee_rom_deg);
    GaitSummary {
        strides: strides.len(),
        cadence_steps_per_min: 120.0 / stride_s,
        mean_stride_s: stride_s,
        sd_stride_s,
        mean_stance_s: stance,
        sd_stance_s,
        mean_swing_s: swing,
        sd_swing_s,
        stance_percent: 100.0 * stance / stride_s,
        swing_percent: 100.0 * swing / stride_s,
        mean_knee_rom_deg: rom,
        sd_knee_rom_deg: sd_rom,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strides_and_their_summary_follow_known_events() {
        // Eight ICs 1.1 s apart, each stance 0.66 s; a knee swinging ±30°.
        let mut events = Vec::new();
        for k in 0..8 {
            let ic = 4.0 + 1.1 * k as f64;
            events.push(GaitEvent {
                time_s: ic,
                kind: GaitKind::InitialContact,
            });
            events.push(GaitEvent {
                time_s: ic + 0.66,
                kind: GaitKind::ToeOff,
            });
        }
        let knee_t: Vec<f64> = (0..(14.0 * 256.0) as usize)
            .map(|k| k as f64 / 256.0)
            .collect();
        let knee: Vec<f64> = knee_t.iter().map(|t| 30.0 * (t * 5.0).sin()).collect();
        let s = strides(&events, (&knee_t, &knee), 2.0);
        assert_eq!(s.len(), 7, "{s:?}");
        let summary = gait_summary(&s);
        assert!((summary.cadence_steps_per_min - 120.0 / 1.1).abs() < 0.5);
        assert!((summary.mean_stance_s - 0.66).abs() < 1e-9, "{summary:?}");
        assert!(
            (summary.mean_knee_rom_deg - 60.0).abs() < 1.0,
            "{summary:?}"
        );
        // A pause longer than a stride is not a stride.
        assert!(strides(&events, (&knee_t, &knee), 1.0).is_empty());
    }

    #[test]
    fn no_strides_give_an_unknown_summary() {
        let summary = gait_summary(&[]);
        assert!(summary.cadence_steps_per_min.is_nan());
    }
}
