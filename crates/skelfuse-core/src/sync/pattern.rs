//! Which candidate events are the jumps: the announced number of them as the
//! most regular run (similar spacing, similar flights, good scores), and,
//! for a device whose clock is still unknown, the shift that lays its events
//! onto the clock sensor's jumps (matching the interval pattern; the clock
//! offset is unknown, the drift over a recording is milliseconds).

use super::{check_jumps, scope_text, SyncError};

/// One candidate event on a device's own clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// The event's instant, device's own clock, s.
    pub time_s: f64,
    /// The flight duration: real jumps of one person are alike.
    pub duration_s: f64,
    /// Detector quality in [0, 1].
    pub score: f64,
}

/// A detector's jump candidate, as the pattern search sees it; the event's
/// `time_s` is also the instant the device's clock is fitted on.
pub(crate) trait JumpEvent: Copy {
    fn event(&self) -> Event;
}

/// Above this many subsets the selection falls back to runs of consecutive
/// events, so that no input can make it hang.
const MAX_SUBSETS: u64 = 200_000;
/// Candidates kept for the subset search, beyond the `k` wanted.
const SPARE_CANDIDATES: usize = 11;

/// The `k` events (indices into `events`, in time order) that look most like
/// a series of jumps; `None` when there are fewer than `k` (or `k` is 0).
pub fn select_regular(events: &[Event], k: usize) -> Option<Vec<usize>> {
    if k == 0 || events.len() < k {
        return None;
    }
    let pool = candidate_pool(events, k);
    if subset_count(pool.len(), k) <= MAX_SUBSETS {
        best_subset(events, &pool, k)
    } else {
        best_consecutive_run(events, &pool, k)
    }
}

/// The `jumps` candidates (found within `search` by `candidates`) that look
/// most like a series of jumps, in time order; the error names `device`.
/// Zero jumps is refused before any data is looked at.
pub(crate) fn select_jumps<E: JumpEvent>(
    jumps: usize,
    search: Option<(f64, f64)>,
    device: &str,
    candidates: impl FnOnce() -> Result<Vec<E>, SyncError>,
) -> Result<Vec<E>, SyncError> {
    check_jumps(jumps)?;
    let candidates = candidates()?;
    let events: Vec<Event> = candidates.iter().map(E::event).collect();
    let chosen = select_regular(&events, jumps).ok_or_else(|| SyncError::NotEnoughLandings {
        device: device.to_owned(),
        found: candidates.len(),
        expected: jumps,
        scope: scope_text(search),
    })?;
    Ok(chosen.into_iter().map(|i| candidates[i]).collect())
}

/// The best-scored candidates, in time order.
fn candidate_pool(events: &[Event], k: usize) -> Vec<usize> {
    let mut by_score: Vec<usize> = (0..events.len()).collect();
    by_score.sort_by(|&a, &b| events[b].score.total_cmp(&events[a].score));
    by_score.truncate(k + SPARE_CANDIDATES);
    by_score.sort_by(|&a, &b| events[a].time_s.total_cmp(&events[b].time_s));
    by_score
}

fn subset_count(n: usize, k: usize) -> u64 {
    let k = k.min(n - k) as u64;
    let mut c: u64 = 1;
    for i in 0..k {
        c = c.saturating_mul(n as u64 - i) / (i + 1);
        if c > MAX_SUBSETS {
            return c;
        }
    }
    c
}

/// Exhaustive search over the subsets of `pool` (time-ordered) of size `k`.
fn best_subset(events: &[Event], pool: &[usize], k: usize) -> Option<Vec<usize>> {
    let mut best: Option<(f64, Vec<usize>)> = None;
    let mut current = Vec::with_capacity(k);
    visit_subsets(pool, k, 0, &mut current, &mut |subset| {
        let cost = run_cost(events, subset);
        if best.as_ref().is_none_or(|(c, _)| cost < *c) {
            best = Some((cost, subset.to_vec()));
        }
    });
    best.map(|(_, s)| s)
}

fn visit_subsets(
    pool: &[usize],
    k: usize,
    start: usize,
    current: &mut Vec<usize>,
    visit: &mut dyn FnMut(&[usize]),
) {
    if current.len() == k {
        visit(current);
        return;
    }
    let needed = k - current.len();
    for i in start..=pool.len().saturating_sub(needed) {
        current.push(pool[i]);
        visit_subsets(pool, k, i + 1, current, visit);
        current.pop();
    }
}

fn best_consecutive_run(events: &[Event], pool: &[usize], k: usize) -> Option<Vec<usize>> {
    pool.windows(k)
        .min_by(|a, b| run_cost(events, a).total_cmp(&run_cost(events, b)))
        .map(<[usize]>::to_vec)
}

/// Lower is more jump-like: coefficient of variation of the spacings, half
/// that of the flight durations, and the missing score. Weights are a
/// heuristic; on real data the jumps win by a wide margin since free falls
/// outside them are rare.
fn run_cost(events: &[Event], run: &[usize]) -> f64 {
    let times: Vec<f64> = run.iter().map(|&i| events[i].time_s).collect();
    let spacings: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let durations: Vec<f64> = run.iter().map(|&i| events[i].duration_s).collect();
    let mean_score = run.iter().map(|&i| events[i].score).sum::<f64>() / run.len() as f64;
    variation(&spacings) + 0.5 * variation(&durations) + (1.0 - mean_score)
}

/// Coefficient of variation (0 for fewer than two values).
fn variation(values: &[f64]) -> f64 {
    if values.len() < 2 {
        return 0.0;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    if mean.abs() > 0.0 {
        var.sqrt() / mean.abs()
    } else {
        f64::INFINITY
    }
}

/// How a device's events lie on the reference jumps.
#[derive(Debug, Clone, PartialEq)]
pub struct PatternMatch {
    /// `reference ~ event + shift_s` (a first clock offset).
    pub shift_s: f64,
    /// Per reference jump: the index of its event, if any.
    pub pairs: Vec<Option<usize>>,
    /// Another shift, clearly different, that matched as many events.
    pub ambiguous_shift_s: Option<f64>,
}

impl PatternMatch {
    /// Number of reference jumps that have an event.
    pub fn matched(&self) -> usize {
        self.pairs.iter().filter(|p| p.is_some()).count()
    }
}

/// The shift that lays the most events onto `reference` (within `tol_s`),
/// ties broken by the smaller mismatch. Every pair (reference jump, event)
/// proposes a shift; each proposal is scored by the events it aligns.
pub fn match_reference(reference: &[f64], events: &[Event], tol_s: f64) -> Option<PatternMatch> {
    let tol = effective_tolerance(reference, tol_s);
    let order = time_order(events);
    let hypotheses: Vec<Hypothesis> = reference
        .iter()
        .flat_map(|&r| events.iter().map(move |e| r - e.time_s))
        .filter_map(|shift| Hypothesis::evaluate(reference, events, &order, shift, tol))
        .collect();
    let best = hypotheses
        .iter()
        .reduce(|b, h| if h.beats(b) { h } else { b })?;
    let ambiguous_shift_s = hypotheses
        .iter()
        .filter(|h| {
            h.count == best.count && h.count >= 2 && (h.shift - best.shift).abs() > 2.0 * tol
        })
        .map(|h| h.shift)
        .next();
    Some(PatternMatch {
        shift_s: best.shift,
        pairs: best.pairs.clone(),
        ambiguous_shift_s,
    })
}

/// No wider than half the closest reference spacing, so that one event can
/// never match two jumps.
fn effective_tolerance(reference: &[f64], tol_s: f64) -> f64 {
    let mut sorted = reference.to_vec();
    sorted.sort_by(f64::total_cmp);
    let min_spacing = sorted
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    tol_s.min(0.45 * min_spacing)
}

fn time_order(events: &[Event]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..events.len()).collect();
    order.sort_by(|&a, &b| events[a].time_s.total_cmp(&events[b].time_s));
    order
}

struct Hypothesis {
    shift: f64,
    pairs: Vec<Option<usize>>,
    count: usize,
    sq_mismatch: f64,
    score: f64,
}

impl Hypothesis {
    /// Aligns with `shift`, re-centres the shift on the aligned pairs, and
    /// aligns again with it.
    fn evaluate(
        reference: &[f64],
        events: &[Event],
        order: &[usize],
        shift: f64,
        tol: f64,
    ) -> Option<Self> {
        if !shift.is_finite() {
            return None;
        }
        let first = Self::align(reference, events, order, shift, tol);
        let deltas: Vec<f64> = first
            .pairs
            .iter()
            .zip(reference)
            .filter_map(|(p, &r)| p.map(|j| r - events[j].time_s))
            .collect();
        if deltas.is_empty() {
            return Some(first);
        }
        let centred = deltas.iter().sum::<f64>() / deltas.len() as f64;
        let second = Self::align(reference, events, order, centred, tol);
        Some(if second.count >= first.count {
            second
        } else {
            first
        })
    }

    fn align(reference: &[f64], events: &[Event], order: &[usize], shift: f64, tol: f64) -> Self {
        let mut pairs = Vec::with_capacity(reference.len());
        let (mut count, mut sq_mismatch, mut score) = (0, 0.0, 0.0);
        for &r in reference {
            let found = nearest(events, order, r - shift)
                .filter(|&j| (events[j].time_s + shift - r).abs() <= tol);
            if let Some(j) = found {
                count += 1;
                sq_mismatch += (events[j].time_s + shift - r).powi(2);
                score += events[j].score;
            }
            pairs.push(found);
        }
        Self {
            shift,
            pairs,
            count,
            sq_mismatch,
            score,
        }
    }

    fn beats(&self, other: &Self) -> bool {
        if self.count != other.count {
            return self.count > other.count;
        }
        // Equal counts: the tighter alignment, then the better events.
        let (a, b) = (self.sq_mismatch, other.sq_mismatch);
        if (a - b).abs() > 1e-12 {
            return a < b;
        }
        self.score > other.score
    }
}

/// Index of the event nearest to `t` (events visited in time order).
fn nearest(events: &[Event], order: &[usize], t: f64) -> Option<usize> {
    let pos = order.partition_point(|&i| events[i].time_s < t);
    let before = pos.checked_sub(1).map(|p| order[p]);
    let after = order.get(pos).copied();
    match (before, after) {
        (Some(b), Some(a)) => Some(if t - events[b].time_s <= events[a].time_s - t {
            b
        } else {
            a
        }),
        (b, a) => b.or(a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(t: f64) -> Event {
        Event {
            time_s: t,
            duration_s: 0.35,
            score: 0.9,
        }
    }

    #[test]
    fn picks_the_regular_run_among_distractors() {
        let jumps = [30.0, 32.7, 35.3, 38.1, 40.6];
        let mut events: Vec<Event> = jumps.iter().map(|&t| ev(t)).collect();
        events.push(ev(12.0)); // a sensor dropped during mounting
        events.push(Event {
            time_s: 36.6,
            duration_s: 0.16,
            score: 0.4,
        });
        events.push(ev(55.0));
        events.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        let chosen = select_regular(&events, 5).unwrap();
        let times: Vec<f64> = chosen.iter().map(|&i| events[i].time_s).collect();
        assert_eq!(times, jumps);
        assert_eq!(select_regular(&events, 0), None);
        assert_eq!(select_regular(&events[..3], 5), None);
    }

    #[test]
    fn huge_requests_do_not_hang() {
        let events: Vec<Event> = (0..400).map(|i| ev(i as f64 * 1.3)).collect();
        let chosen = select_regular(&events, 200).unwrap();
        assert_eq!(chosen.len(), 200);
    }

    #[test]
    fn finds_the_shift_of_the_pattern() {
        let reference = [55.4, 58.04, 60.94, 63.67, 66.13];
        let shift = 20.123;
        let mut events: Vec<Event> = reference.iter().map(|&r| ev(r - shift + 0.002)).collect();
        events.remove(2); // one missing
        events.push(ev(5.0));
        events.push(ev(reference[0] - shift - 2.65)); // a look-alike before
        let m = match_reference(&reference, &events, 0.1).unwrap();
        assert!((m.shift_s - shift + 0.002).abs() < 1e-9, "{}", m.shift_s);
        assert_eq!(m.matched(), 4);
        assert_eq!(m.pairs[2], None);
        assert!(match_reference(&reference, &[], 0.1).is_none());
    }

    #[test]
    fn periodic_pattern_with_too_few_events_is_flagged_ambiguous() {
        let reference = [10.0, 12.0, 14.0, 16.0];
        let events: Vec<Event> = [0.0, 2.0].iter().map(|&t| ev(t)).collect();
        let m = match_reference(&reference, &events, 0.1).unwrap();
        assert_eq!(m.matched(), 2);
        assert!(m.ambiguous_shift_s.is_some());
    }
}
