//! Rows of a result file formatted on every core and written in order.
//! Formatting numbers is most of writing a long session's CSVs, and each
//! row is independent of the others; a file is written in waves of
//! blocks, so memory holds a few blocks of text, never the whole file.

use std::io::{self, Write};

use skelfuse_core::parallel::in_waves;

/// Rows per block: large enough that a block's work dwarfs handing it to
/// a thread, small enough that a wave of them stays a few megabytes.
const ROWS_PER_BLOCK: usize = 2048;

/// Writes rows `0..rows`, each appended to a block's text by `push_row`
/// (which ends it with its newline), in order. The first failing row (in
/// row order) fails the whole write, as a row-by-row loop would.
pub fn write_rows<F>(out: &mut dyn Write, rows: usize, push_row: F) -> io::Result<()>
where
    F: Fn(usize, &mut String) -> io::Result<()> + Sync,
{
    // A block's text is kept from wave to wave: fresh megabytes per block
    // would be fresh pages the kernel has to zero.
    in_waves(
        rows,
        ROWS_PER_BLOCK,
        String::new,
        |range, text| {
            text.clear();
            range.into_iter().try_for_each(|row| push_row(row, text))
        },
        |_, text| out.write_all(text.as_bytes()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_come_out_in_order_across_blocks_and_waves() {
        let rows = ROWS_PER_BLOCK * 4 * rayon::current_num_threads() * 2 + 17;
        let mut out = Vec::new();
        write_rows(&mut out, rows, |row, text| {
            text.push_str(&row.to_string());
            text.push('\n');
            Ok(())
        })
        .unwrap();
        let expected: String = (0..rows).map(|r| format!("{r}\n")).collect();
        assert_eq!(String::from_utf8(out).unwrap(), expected);
    }

    #[test]
    fn the_first_failing_row_is_the_error() {
        let rows = ROWS_PER_BLOCK * 3;
        let mut out = Vec::new();
        let e = write_rows(&mut out, rows, |row, _| match row {
            5000 | 2100 => Err(io::Error::other(format!("row {row}"))),
            _ => Ok(()),
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "row 2100");
    }

    #[test]
    fn no_rows_write_nothing() {
        let mut out = Vec::new();
        write_rows(&mut out, 0, |_, _| unreachable!()).unwrap();
        assert!(out.is_empty());
    }
}
