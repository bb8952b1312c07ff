//! The data-acquisition converter that records a sensing voltage: quantisation and clipping.
//!
//! `bits` = 0 is no converter (the value passes unchanged, bit for bit). Otherwise a bipolar
//! converter of full scale ±`range` \[V\] with `2^bits` codes, two's complement:
//! - `LSB = 2·range/2^bits`;
//! - mid-tread rounding: code `k = round(y/LSB)` (halves away from zero), value `k·LSB`, so 0 V
//!   is a level and a signal smaller than LSB/2 reads 0;
//! - clipping at the end codes `k ∈ [−2^(bits−1), 2^(bits−1) − 1]`: the lowest reading is
//!   −range, the highest range − LSB (a converter's last code). A sample whose code falls
//!   outside is clipped and reported as such.
//!
//! Pure function of its input: no state.
use serde::{Deserialize, Serialize};

/// A converter (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Adc {
    bits: u32,
    range: f64,
}

impl Adc {
    /// No converter: [`Adc::quantise`] returns its input.
    pub const OFF: Adc = Adc { bits: 0, range: 0.0 };

    /// `adc_bits` 0 (off) or 1 … 32 and, with a converter, `adc_range` > 0 and finite \[V\].
    /// Messages name the variable and the value.
    pub fn new(bits: i32, range: f64) -> Result<Self, String> {
        if !(0..=32).contains(&bits) {
            return Err(format!("adc_bits = {bits} must be 0 (no converter) or 1 ... 32"));
        }
        if bits == 0 {
            return Ok(Adc::OFF);
        }
        if !(range.is_finite() && range > 0.0) {
            return Err(format!("adc_range = {range:?} V must be positive and finite with adc_bits = {bits}"));
        }
        Ok(Adc { bits: bits as u32, range })
    }

    pub fn is_on(&self) -> bool {
        self.bits > 0
    }

    /// The full scale \[V\] (0 when off).
    pub fn range(&self) -> f64 {
        self.range
    }

    /// The quantisation step \[V\] (0 when off).
    pub fn lsb(&self) -> f64 {
        if self.bits == 0 {
            0.0
        } else {
            2.0 * self.range / (self.bits as f64).exp2()
        }
    }

    /// The reading of `y` and whether it was clipped. NaN passes as NaN (not clipped).
    #[inline]
    pub fn quantise(&self, y: f64) -> (f64, bool) {
        if self.bits == 0 {
            return (y, false);
        }
        let lsb = self.lsb();
        let half = ((self.bits - 1) as f64).exp2();
        let k = (y / lsb).round();
        if k > half - 1.0 {
            ((half - 1.0) * lsb, true)
        } else if k < -half {
            (-half * lsb, true)
        } else {
            (k * lsb, false)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lsb_rounding_and_clipping() {
        let a = Adc::new(16, 1.0).expect("adc");
        let lsb = 2.0 / 65536.0;
        assert_eq!(a.lsb(), lsb);
        assert_eq!(a.quantise(0.0), (0.0, false));
        assert_eq!(a.quantise(0.49 * lsb), (0.0, false), "mid-tread: below LSB/2 reads 0");
        assert_eq!(a.quantise(0.51 * lsb), (lsb, false));
        assert_eq!(a.quantise(-0.51 * lsb), (-lsb, false));
        assert_eq!(a.quantise(0.5 * lsb), (lsb, false), "halves away from zero");
        assert_eq!(a.quantise(1000.3 * lsb), (1000.0 * lsb, false));
        // error within LSB/2 everywhere in range
        for i in 0..10_000 {
            let y = -1.0 + 2.0 * (i as f64 + 0.37) / 10_000.0 - lsb;
            let (q, c) = a.quantise(y);
            assert!(!c && (q - y).abs() <= lsb / 2.0, "{y} -> {q}");
        }
        assert_eq!(a.quantise(1.0 - lsb), (1.0 - lsb, false), "the highest code");
        assert_eq!(a.quantise(1.0), (1.0 - lsb, true));
        assert_eq!(a.quantise(5.0), (1.0 - lsb, true));
        assert_eq!(a.quantise(-1.0), (-1.0, false), "the lowest code");
        assert_eq!(a.quantise(-1.0 - lsb), (-1.0, true));
        assert_eq!(a.quantise(f64::NEG_INFINITY), (-1.0, true));
        assert!(a.quantise(f64::NAN).0.is_nan());
        let one = Adc::new(1, 2.0).expect("1 bit");
        assert_eq!((one.quantise(-3.0).0, one.quantise(-1.1).0, one.quantise(0.7).0), (-2.0, -2.0, 0.0));
        let wide = Adc::new(32, 10.0).expect("32 bits");
        assert_eq!(wide.quantise(3.0 * wide.lsb()), (3.0 * wide.lsb(), false));
    }

    #[test]
    fn off_is_the_identity_bit_for_bit() {
        let off = Adc::new(0, f64::NAN).expect("off ignores the range");
        for y in [0.0, -0.0, 1e-300, 123.456, -7.0e12, f64::INFINITY] {
            let (q, c) = off.quantise(y);
            assert_eq!((q.to_bits(), c), (y.to_bits(), false));
        }
        assert_eq!(off.lsb(), 0.0);
    }

    #[test]
    fn parameters_out_of_range_are_refused_naming_them() {
        assert!(Adc::new(33, 1.0).expect_err("bits").contains("adc_bits = 33"));
        assert!(Adc::new(-1, 1.0).expect_err("bits").contains("adc_bits = -1"));
        assert!(Adc::new(16, 0.0).expect_err("range").contains("adc_range = 0.0"));
        assert!(Adc::new(16, f64::INFINITY).expect_err("range").contains("adc_range = inf"));
    }
}
