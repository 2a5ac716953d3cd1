//! Long per-instant work spread over the cores with memory that does not
//! grow with the session: the instants go in waves of blocks, each block
//! filled on a thread into a state kept from wave to wave, then drained in
//! order on the caller's thread (which appends to the results, writes a
//! file, or says how far it got).

use std::ops::Range;

use rayon::prelude::*;

/// Processes `0..count` in blocks of `block` items: `fill` computes a
/// block into its state (on any thread), `drain` takes the blocks in
/// order. `make` creates the states, as many as a wave has blocks. The
/// first error in item order stops it; `fill` then runs on no later wave.
pub fn in_waves<S, E, F, D>(
    count: usize,
    block: usize,
    mut make: impl FnMut() -> S,
    fill: F,
    mut drain: D,
) -> Result<(), E>
where
    S: Send,
    E: Send,
    F: Fn(Range<usize>, &mut S) -> Result<(), E> + Sync,
    D: FnMut(Range<usize>, &mut S) -> Result<(), E>,
{
    let block = block.max(1);
    let blocks_per_wave = 4 * rayon::current_num_threads().max(1);
    let wave = block * blocks_per_wave;
    let mut states: Vec<S> = (0..blocks_per_wave.min(count.div_ceil(block)))
        .map(|_| make())
        .collect();
    let mut start = 0;
    while start < count {
        let end = (start + wave).min(count);
        let range_of = |k: usize| {
            let from = (start + k * block).min(end);
            from..(from + block).min(end)
        };
        let filled: Vec<Result<(), E>> = states
            .par_iter_mut()
            .enumerate()
            .map(|(k, state)| fill(range_of(k), state))
            .collect();
        for (k, (state, filled)) in states.iter_mut().zip(filled).enumerate() {
            filled?;
            let range = range_of(k);
            if !range.is_empty() {
                drain(range, state)?;
            }
        }
        start = end;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_once_in_order_across_blocks_and_waves() {
        let count = 4 * rayon::current_num_threads() * 7 * 3 + 5;
        let mut seen = Vec::new();
        in_waves::<Vec<usize>, (), _, _>(
            count,
            7,
            Vec::new,
            |range, out| {
                out.clear();
                out.extend(range.map(|i| i * i));
                Ok(())
            },
            |range, out| {
                assert_eq!(range.len(), out.len());
                seen.append(out);
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(seen, (0..count).map(|i| i * i).collect::<Vec<_>>());
    }

    #[test]
    fn the_first_error_in_item_order_is_returned() {
        let result = in_waves(
            100,
            10,
            || (),
            |range, _| match range.contains(&57) || range.contains(&23) {
                true => Err(range.start),
                false => Ok(()),
            },
            |_, _| Ok(()),
        );
        assert_eq!(result, Err(20));
    }

    #[test]
    fn nothing_to_do_calls_nothing() {
        let result: Result<(), ()> =
            in_waves(0, 10, || (), |_, _| unreachable!(), |_, _| unreachable!());
        assert_eq!(result, Ok(()));
    }
}
