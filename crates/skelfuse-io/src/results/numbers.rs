//! Numbers into text as Rust's own formatting writes them, faster: an hour
//! of nine sensors is over a hundred million numbers, and `{}` / `{:.6}` on
//! an `f64` are most of writing them. The text is the same byte for byte
//! (tested against the standard library over random bit patterns), so the
//! files stay what they were and read back to the very same values.

use std::fmt::Write as _;

/// Appends `v` exactly as `format!("{v}")` would: the shortest digits that
/// read back as `v`, in plain decimal notation (never an exponent). The
/// digits come from `ryu` (the same shortest, closest digits as the
/// standard library's), laid out as the standard library lays them out.
pub fn push_shortest(line: &mut String, v: f64) {
    if !v.is_finite() || may_tie(v) {
        // NaN, inf, -inf, and values whose exact decimal expansion is short
        // enough for two shortest candidates to be equally close (the
        // standard library then rounds half up, ryu half to even): rare in
        // measured data, and the standard library's spelling decides.
        let _ = write!(line, "{v}");
        return;
    }
    let mut buffer = ryu::Buffer::new();
    let text = buffer.format_finite(v);
    let Some(e) = text.find('e') else {
        // `1.0` → `1`, `-0.0` → `-0`, `0.25` stays.
        line.push_str(text.strip_suffix(".0").unwrap_or(text));
        return;
    };
    let (mantissa, exponent) = (&text[..e], &text[e + 1..]);
    let Ok(exponent) = exponent.parse::<i32>() else {
        let _ = write!(line, "{v}");
        return;
    };
    let (negative, mantissa) = match mantissa.strip_prefix('-') {
        Some(m) => (true, m),
        None => (false, mantissa),
    };
    let (whole, fraction) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    // The significant digits without the point: ryu writes at most 17.
    let mut digits = [0u8; 24];
    let count = whole.len() + fraction.len();
    if count > digits.len() {
        let _ = write!(line, "{v}");
        return;
    }
    digits[..whole.len()].copy_from_slice(whole.as_bytes());
    digits[whole.len()..count].copy_from_slice(fraction.as_bytes());
    let digits = std::str::from_utf8(&digits[..count]).unwrap_or_default();
    // Where the decimal point falls, counted in digits from the left.
    let point = whole.len() as i32 + exponent;
    if negative {
        line.push('-');
    }
    if point <= 0 {
        line.push_str("0.");
        push_zeros(line, (-point) as usize);
        line.push_str(digits);
    } else if point as usize >= digits.len() {
        line.push_str(digits);
        push_zeros(line, point as usize - digits.len());
    } else {
        line.push_str(&digits[..point as usize]);
        line.push('.');
        line.push_str(&digits[point as usize..]);
    }
}

fn push_zeros(line: &mut String, count: usize) {
    const ZEROS: &str = "0000000000000000000000000000000000000000";
    let mut left = count;
    while left > 0 {
        let n = left.min(ZEROS.len());
        line.push_str(&ZEROS[..n]);
        left -= n;
    }
}

/// Whether two shortest decimal candidates for `v` could be equally close
/// to it. That needs its exact value, `m / 2^f`, to end at the digit after
/// the last one written: its exact decimal expansion (f decimals) then has
/// at most 18 significant digits. Values with more (every computed one,
/// whose binary fraction runs to the last bit) cannot tie.
fn may_tie(v: f64) -> bool {
    let a = v.abs();
    if a == 0.0 || a >= 9.0e15 {
        return a != 0.0;
    }
    let bits = a.to_bits();
    let exponent = ((bits >> 52) & 0x7ff) as i32;
    let mantissa = match exponent {
        0 => bits & ((1 << 52) - 1),
        _ => (bits & ((1 << 52) - 1)) | (1 << 52),
    };
    // a = mantissa · 2^(exponent − 1075) (subnormals: exponent − 1074).
    let scale = if exponent == 0 {
        -1074
    } else {
        exponent - 1075
    };
    let lowest = scale + mantissa.trailing_zeros() as i32;
    if lowest >= 0 {
        // An integer below 9e15: written exactly, never a tie.
        return false;
    }
    let decimals = -lowest;
    // Significant digits of the exact expansion: decimals + floor(log10 a)
    // + 1. a < 2^n (n: its bits above the binary point), so floor(log10 a)
    // is at most floor(n · log10 2); the bound (a multiplication, not a
    // logarithm per number) overstates the digits by at most two, which
    // only sends a borderline value to the standard library: ties need
    // 18 digits or fewer, the test allows 22.
    let bits_above = scale + 64 - mantissa.leading_zeros() as i32;
    // floor(n · log10 2) or just above it, in integers: 1234/4096 and
    // 1233/4096 bracket log10 2 (0.30103), above it for positive n and
    // below it, so nearer zero, for negative n.
    let log10_bound = match bits_above >= 0 {
        true => (bits_above * 1234) >> 12,
        false => (bits_above * 1233) >> 12,
    };
    let significant = decimals + log10_bound + 1;
    significant <= 22
}

/// Appends `v` exactly as `format!("{v:.6}")` would (the exact binary value
/// rounded half to even at the sixth decimal). Where the scaled value is
/// not close to a rounding boundary the integer rounding is exact; near
/// one, and for large or non-finite values, the standard library decides.
pub fn push_fixed6(line: &mut String, v: f64) {
    const SCALE: f64 = 1e6;
    let scaled = v * SCALE;
    // Below 2^52 the scaled value's own rounding error is under a
    // millionth of a unit; a fraction that far from one half cannot round
    // the other way than the exact product does.
    let fraction = scaled.abs().fract();
    if !scaled.is_finite() || scaled.abs() >= 4.0e15 || (fraction - 0.5).abs() < 1e-6 {
        let _ = write!(line, "{v:.6}");
        return;
    }
    let units = scaled.abs().round() as u64;
    if v.is_sign_negative() {
        line.push('-');
    }
    line.push_str(itoa::Buffer::new().format(units / 1_000_000));
    // The six decimals, leading zeros kept, without the formatting machinery.
    let mut decimals = *b".000000";
    let mut rest = units % 1_000_000;
    for d in decimals[1..].iter_mut().rev() {
        *d = b'0' + (rest % 10) as u8;
        rest /= 10;
    }
    line.push_str(std::str::from_utf8(&decimals).unwrap_or_default());
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn shortest(v: f64) -> String {
        let mut s = String::new();
        push_shortest(&mut s, v);
        s
    }

    fn fixed6(v: f64) -> String {
        let mut s = String::new();
        push_fixed6(&mut s, v);
        s
    }

    #[test]
    fn edge_cases_read_as_the_standard_library_writes_them() {
        for v in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1e-7,
            1.5e-7,
            1e16,
            1e21,
            123456789.125,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            36.42578125,
            -0.0000005,
            0.0000005,
            0.0000015,
            2.5e-6,
            -1e-9,
            4.0e9 + 0.5e-6,
        ] {
            assert_eq!(shortest(v), format!("{v}"), "{v:e}");
            assert_eq!(fixed6(v), format!("{v:.6}"), "{v:e}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]

        #[test]
        fn any_bit_pattern_is_written_as_the_standard_library_writes_it(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            prop_assert_eq!(shortest(v), format!("{}", v));
            prop_assert_eq!(fixed6(v), format!("{:.6}", v));
        }

        #[test]
        fn short_binary_fractions_are_written_as_the_standard_library_writes_them(
            k in 0u64..(1 << 53),
            m in 0i32..70,
            negative in any::<bool>(),
        ) {
            // k / 2^m: where two shortest candidates can be equally close.
            let v = (k as f64) / 2f64.powi(m) * if negative { -1.0 } else { 1.0 };
            prop_assert_eq!(shortest(v), format!("{}", v));
            prop_assert_eq!(fixed6(v), format!("{:.6}", v));
        }

        #[test]
        fn measured_magnitudes_are_written_as_the_standard_library_writes_them(
            v in -1e4f64..1e4,
            k in 0u32..9,
        ) {
            // Values of the files' own kinds: angles, rates, metres, and
            // decimals with few digits (a scaled value near one half).
            let v = v / 10f64.powi(k as i32);
            prop_assert_eq!(shortest(v), format!("{}", v));
            prop_assert_eq!(fixed6(v), format!("{:.6}", v));
            let few = (v * 1e7).round() / 1e7;
            prop_assert_eq!(fixed6(few), format!("{:.6}", few));
        }
    }
}
