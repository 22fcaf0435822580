//! `floor` and `round` of `f64` without a libm call, for the rasteriser's hot loops.

/// `x.floor()` without a libm call (the baseline x86-64 target has no rounding instruction);
/// the same value for every finite `x` below 2^52 in magnitude, and NaN or ±∞ pass through.
#[inline]
pub(super) fn floor(x: f64) -> f64 {
    if x.is_nan() || x.abs() >= 4.5e15 {
        return x.floor();
    }
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// `x.round()` (half away from zero) without a libm call, like [`floor`]: the same value for
/// every finite `x` below 2^52 in magnitude; NaN or ±∞ pass through.
#[inline]
pub(super) fn round(x: f64) -> f64 {
    if x.is_nan() || x.abs() >= 4.5e15 {
        return x.round();
    }
    let a = x.abs();
    let t = a as i64 as f64;
    // Branch-free: the fraction's test is a coin toss for snapped vertex coordinates.
    let r = t + f64::from(u8::from(a - t >= 0.5));
    r.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_and_floor_match_the_library() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut values = vec![
            0.5,
            -0.5,
            1.5,
            -2.5,
            0.49999999999999994,
            -0.0,
            4.4e15,
            -4.6e15,
        ];
        for _ in 0..100_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let u = (state >> 11) as f64 / (1u64 << 53) as f64;
            values.push((u - 0.5) * 2e6);
            values.push(((u - 0.5) * 4000.0).round() / 2.0); // halves
        }
        for v in values {
            assert_eq!(round(v), v.round(), "round({v})");
            assert_eq!(floor(v), v.floor(), "floor({v})");
        }
        assert!(round(f64::NAN).is_nan() && floor(f64::NAN).is_nan());
    }
}
