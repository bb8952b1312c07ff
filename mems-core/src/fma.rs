//! How a filter's fast path evaluates a·b + c ([`MulAdd`]), and its folded finiteness test
//! ([`all_finite`]). [`Separate`] (a multiplication,
//! then an addition, rounded twice: the bits of every general path) or [`Fused`] (one fused
//! multiply-add, rounded once: the AVX2 + FMA builds the filters choose at run time). A fast
//! path generic over it is compiled once per build; the two builds' results differ in the last
//! digits only, which the filters' tests bound.

/// a·b + c in one of two roundings (module doc).
pub trait MulAdd {
    fn ma(a: f64, b: f64, c: f64) -> f64;
}

/// a·b + c rounded twice.
pub enum Separate {}

/// a·b + c rounded once (`f64::mul_add`). Only for code compiled with the FMA instructions
/// (`#[target_feature(enable = "fma")]`): elsewhere `mul_add` is a libm call.
pub enum Fused {}

impl MulAdd for Separate {
    #[inline(always)]
    fn ma(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

impl MulAdd for Fused {
    #[inline(always)]
    fn ma(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

/// Whether this processor has AVX2 and FMA (the fast builds' instruction sets; the answer is
/// cached by the standard library after the first call).
#[inline]
pub fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Every value is finite, or (conservatively) false: the sum s of finite values is finite
/// unless it overflows, and s − s is 0 exactly for a finite s (NaN for ±∞ and NaN), so this is
/// one sum and one comparison (`is_finite` per value made the compiler test the bit patterns of
/// each in integer registers). A false "not finite" from an overflowing sum only sends the
/// sample to the general step.
#[inline(always)]
#[allow(clippy::eq_op)]
pub fn all_finite<const N: usize>(v: [f64; N]) -> bool {
    let s = v.iter().fold(0.0, |s, &x| s + x);
    s - s == 0.0
}
