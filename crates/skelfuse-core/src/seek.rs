//! Sorted times searched from where the last search ended. The method's
//! passes read each series (a sensor's orientations, a correction, the
//! reference) at instants that mostly increase, so the answer is usually a
//! step or two on from the last one: walking there replaces a binary search
//! over a whole session per instant. Every answer is the index
//! `partition_point` gives, so what is read at it is the same to the bit.

/// The last answer, for the next search.
#[derive(Debug, Clone, Copy, Default)]
pub struct Seeker {
    last: usize,
}

/// Steps walked forward before the rest is searched: a jump far ahead
/// costs no more than a search.
const WALK: usize = 64;

impl Seeker {
    /// `times.partition_point(pred)` for `times` sorted so that `pred` is
    /// true on a prefix and false after it (`|x| x <= t`, `|x| x < t`).
    pub fn partition_point(&mut self, times: &[f64], pred: impl Fn(f64) -> bool) -> usize {
        let mut i = self.last.min(times.len());
        if i > 0 && !pred(times[i - 1]) {
            // Behind the last answer (or a NaN instant): a search.
            i = times.partition_point(|&x| pred(x));
        } else {
            let mut walked = 0;
            while i < times.len() && pred(times[i]) {
                i += 1;
                walked += 1;
                if walked == WALK {
                    i += times[i..].partition_point(|&x| pred(x));
                    break;
                }
            }
        }
        self.last = i;
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        #[test]
        fn every_answer_is_the_binary_search_s(
            steps in proptest::collection::vec(0.001f64..0.5, 0..300),
            queries in proptest::collection::vec(-1.0f64..160.0, 1..400),
            sorted in proptest::bool::ANY,
            at_or_before in proptest::bool::ANY,
        ) {
            let times: Vec<f64> = steps.iter().scan(0.0, |t, s| { *t += s; Some(*t) }).collect();
            // Increasing queries or any order, with the sample times
            // themselves, one far ahead and a NaN among them.
            let mut at = queries.clone();
            at.extend(times.iter().step_by(7));
            at.push(f64::NAN);
            if sorted {
                at.sort_by(f64::total_cmp);
            }
            let mut seeker = Seeker::default();
            for &t in &at {
                let (got, want) = match at_or_before {
                    true => (seeker.partition_point(&times, |x| x <= t), times.partition_point(|&x| x <= t)),
                    false => (seeker.partition_point(&times, |x| x < t), times.partition_point(|&x| x < t)),
                };
                proptest::prop_assert_eq!(got, want, "at {}", t);
            }
        }
    }
}
