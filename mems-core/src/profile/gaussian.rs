//! Gaussian capacitance profiles: one term [`GaussianTerm`], a sum of terms over a base value
//! [`GaussianSum`], and the centred Gaussian prepared for per-sample evaluation in the filters
//! [`CentredGaussian`].
//!
//! With u = (θ − c)/w and g = a·e^{−u²} a term has
//!
//! ```text
//! g′ = −2u·g/w,    g″ = (4u² − 2)·g/w²
//! ```
//!
//! **Evaluation order.** The circuits, estimators and plants evaluated these formulas in
//! different floating-point orders before they shared this module, and their outputs are kept
//! bit for bit; so where two call sites round differently they have distinct methods here, each
//! documented with its order (e.g. [`GaussianTerm::eval2`] and
//! [`GaussianTerm::slope_amplitude_first`]). Do not "simplify" one into the other: the FMU
//! outputs would change in the last bits.
use serde::{Deserialize, Serialize};

use crate::fma::{MulAdd, Separate};

/// One Gaussian term `a·exp(−((θ − c)/w)²)`: amplitude a \[F\], centre c \[rad\], width w \[rad\].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaussianTerm {
    pub amplitude: f64,
    pub center: f64,
    pub width: f64,
}

impl GaussianTerm {
    /// `a·e^{−u²}`, u = (θ − c)/w.
    #[inline]
    pub fn value(&self, theta: f64) -> f64 {
        let u = (theta - self.center) / self.width;
        self.amplitude * (-u * u).exp()
    }

    /// (u, g) = ((θ − c)/w, a·e^{−u²}).
    #[inline(always)]
    fn u_and_value(&self, theta: f64) -> (f64, f64) {
        let u = (theta - self.center) / self.width;
        (u, self.amplitude * (-u * u).exp())
    }

    /// (g, g′) as in [`eval2`](Self::eval2).
    #[inline]
    pub fn eval(&self, theta: f64) -> (f64, f64) {
        let (u, g) = self.u_and_value(theta);
        (g, -2.0 * u * g / self.width)
    }

    /// (g, g′, g″) as `g = a·e^{−u²}`, `g′ = ((−2u)·g)/w`, `g″ = ((4u·u − 2)·g)/(w·w)` (the order
    /// of the comb sensor, of the AMDM circuit's profile and of the hybrid EKF's drive).
    #[inline]
    pub fn eval2(&self, theta: f64) -> (f64, f64, f64) {
        let (g, d1) = self.eval(theta);
        let u = (theta - self.center) / self.width;
        (g, d1, (4.0 * u * u - 2.0) * g / (self.width * self.width))
    }

    /// g′ evaluated as `(((−2a)·u)/w)·e^{−u²}` (the order of the MuJoCo plants' torque; it
    /// rounds differently from the g′ of [`eval2`](Self::eval2)).
    #[inline]
    pub fn slope_amplitude_first(&self, theta: f64) -> f64 {
        let u = (theta - self.center) / self.width;
        -2.0 * self.amplitude * u / self.width * (-u * u).exp()
    }

    /// `−½·g″(0)` \[F/rad²\], evaluated as `((((−½)·a)·(4u² − 2))/(w·w))·e^{−u²}` with
    /// u = −c/w: the small-angle electrostatic stiffness per volt² of the term.
    pub fn stiffness_per_v2(&self) -> f64 {
        let u = -self.center / self.width;
        -0.5 * self.amplitude * (4.0 * u * u - 2.0) / (self.width * self.width) * (-u * u).exp()
    }

    /// Finite amplitude and centre, positive finite width.
    pub fn validate(&self) -> Result<(), String> {
        if self.width > 0.0 && self.width.is_finite() && self.amplitude.is_finite() && self.center.is_finite() {
            Ok(())
        } else {
            Err(format!("Gaussian term {self:?} needs a positive width and finite values"))
        }
    }
}

/// Most terms of a [`GaussianSum`] (a fixed capacity keeps the profile `Copy` and its
/// evaluation free of allocation; the devices of this repository have at most two).
pub const MAX_TERMS: usize = 8;

/// `C(θ) = Cb + Σᵢ aᵢ·exp(−((θ − cᵢ)/wᵢ)²)`, 1 to [`MAX_TERMS`] terms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaussianSum {
    cb: f64,
    len: usize,
    terms: [GaussianTerm; MAX_TERMS],
}

impl GaussianSum {
    /// The sum of `terms` (1 to [`MAX_TERMS`], each [`GaussianTerm::validate`]d) over the base
    /// value `cb` \[F\] (finite).
    pub fn new(cb: f64, terms: &[GaussianTerm]) -> Result<Self, String> {
        if terms.is_empty() || terms.len() > MAX_TERMS {
            return Err(format!("a Gaussian sum has 1 to {MAX_TERMS} terms, not {}", terms.len()));
        }
        for t in terms {
            t.validate()?;
        }
        if !cb.is_finite() {
            return Err(format!("the base capacitance Cb = {cb} of a Gaussian sum is not finite"));
        }
        let mut all = [GaussianTerm { amplitude: 0.0, center: 0.0, width: 1.0 }; MAX_TERMS];
        all[..terms.len()].copy_from_slice(terms);
        Ok(GaussianSum { cb, len: terms.len(), terms: all })
    }

    /// This sum with the asymmetry `a` of a fabricated comb (`mems_core::device`): a shoulder
    /// term of amplitude |a|·C₀ at c₀ + sign(a)·w₀ and width w₀, where (C₀, c₀, w₀) is the first
    /// term — the fingers on one side of the comb overlapping longer than on the other. `a = 0`
    /// gives the sum unchanged; a sum that is already full is refused.
    pub fn with_shoulder(&self, a: f64) -> Result<Self, String> {
        if !a.is_finite() {
            return Err(format!("comb asymmetry {a} is not finite"));
        }
        if a == 0.0 {
            return Ok(*self);
        }
        let t0 = self.terms[0];
        let mut terms = self.terms().to_vec();
        terms.push(GaussianTerm {
            amplitude: a.abs() * t0.amplitude,
            center: t0.center + a.signum() * t0.width,
            width: t0.width,
        });
        GaussianSum::new(self.cb, &terms)
    }

    /// The base value Cb \[F\].
    pub fn cb(&self) -> f64 {
        self.cb
    }

    /// The terms.
    #[inline]
    pub fn terms(&self) -> &[GaussianTerm] {
        &self.terms[..self.len.min(MAX_TERMS)]
    }

    /// The terms' `f` summed in the circuits' order: `(f₀ + f₁) + …`, where a term after the
    /// first whose amplitude is 0 adds exactly +0.0 (it is not evaluated).
    #[inline(always)]
    fn sum_terms<const N: usize>(&self, f: impl Fn(&GaussianTerm) -> [f64; N]) -> [f64; N] {
        let Some((first, rest)) = self.terms().split_first() else {
            return [0.0; N]; // no terms: only a state that was never checked has none
        };
        let mut acc = f(first);
        for t in rest {
            let v = if t.amplitude != 0.0 { f(t) } else { [0.0; N] };
            for (a, x) in acc.iter_mut().zip(v) {
                *a += x;
            }
        }
        acc
    }

    /// (C, C′) as `((g₀ + g₁) + …) + Cb`, `(g₀′ + g₁′) + …` with the terms'
    /// [`GaussianTerm::eval`]; a term after the first whose amplitude is 0 adds exactly +0.0 (it
    /// is not evaluated). This is the order of the AMDM circuit's two-Gaussian truth profile.
    #[inline]
    pub fn eval(&self, theta: f64) -> (f64, f64) {
        let [c, d1] = self.sum_terms(|t| {
            let (g, d1) = t.eval(theta);
            [g, d1]
        });
        (c + self.cb, d1)
    }

    /// (C, C′, C″): [`eval`](Self::eval) and `(g₀″ + g₁″) + …` ([`GaussianTerm::eval2`]).
    #[inline]
    pub fn eval2(&self, theta: f64) -> (f64, f64, f64) {
        let [c, d1, d2] = self.sum_terms(|t| {
            let (g, d1, d2) = t.eval2(theta);
            [g, d1, d2]
        });
        (c + self.cb, d1, d2)
    }

    /// `Cb + Σᵢ gᵢ` (summed by `Iterator::sum`, as the MuJoCo plants do) \[F\].
    #[inline]
    pub fn capacitance(&self, theta: f64) -> f64 {
        self.cb + self.terms().iter().map(|t| t.value(theta)).sum::<f64>()
    }

    /// `Σᵢ gᵢ′` with [`GaussianTerm::slope_amplitude_first`] (the plants' torque) \[F/rad\].
    #[inline]
    pub fn slope(&self, theta: f64) -> f64 {
        self.terms().iter().map(|t| t.slope_amplitude_first(theta)).sum()
    }

    /// Small-angle electrostatic stiffness per volt² at θ = 0, `−½·C″(0)` \[N·m/(rad·V²)\].
    pub fn stiffness_per_v2(&self) -> f64 {
        self.terms().iter().map(|t| t.stiffness_per_v2()).sum()
    }
}

/// The range |x| ≤ 2⁻⁸ of [`exp_series`].
pub const EXP_SERIES_RANGE: f64 = 1.0 / 256.0;

/// e^x for |x| ≤ [`EXP_SERIES_RANGE`] (the caller's to check) by a degree-6 Taylor polynomial in
/// Estrin form (remainder |x|⁷/7! ≤ 3e-21, far below one ulp). The filters evaluate the
/// Gaussian at angles close to one whose exp(−(θ/θ0)²) they already have: exp(−(θ_b/θ0)²) =
/// exp(−(θ/θ0)²)·e^{−(θ_b − θ)(θ_b + θ)/θ0²} with a tiny exponent, which this evaluates in a
/// few multiply-adds instead of a libm call ([`CentredGaussian::kernel_moved`]).
#[inline(always)]
pub fn exp_series(x: f64) -> f64 {
    exp_series_with::<Separate>(x)
}

/// [`exp_series`] with the multiply-adds of `A` ([`crate::fma`]; with [`Separate`] it is
/// `exp_series`, bit for bit). Branch-free: the caller tests the range of its arguments (the
/// scanner's UKF all of its sigma points' at once, so that they are evaluated in vectors).
#[inline(always)]
pub fn exp_series_with<A: MulAdd>(x: f64) -> f64 {
    let x2 = x * x;
    let x4 = x2 * x2;
    let lo = A::ma(x2, A::ma(x, 1.0 / 6.0, 0.5), 1.0 + x);
    let hi = A::ma(x2, 1.0 / 720.0, A::ma(x, 1.0 / 120.0, 1.0 / 24.0));
    A::ma(x4, hi, lo)
}

/// The range |x| ≤ 708 in which [`exp_poly`] computes e^x itself (beyond it, and for NaN, it
/// returns libm's `exp`: e^x is then subnormal, beyond f64 or not a number).
pub const EXP_POLY_RANGE: f64 = 708.0;

/// e^x, always inlined, by Cody–Waite range reduction x = n·ln 2 + r (|r| ≤ ½·ln 2 + 2⁻⁴⁴) and
/// a degree-13 Taylor polynomial of e^r in Estrin form, `(1 + r) + r²·q(r)`, scaled by 2ⁿ
/// through the exponent bits. Remainder |r|¹⁴/14! ≤ 4.4e-18 relative; the reduction is exact
/// but for the rounding of n·ln2_lo; the evaluation rounds the final sum once plus a few ulp
/// of the small term r²·q. The relative error to the correctly rounded e^x is below 2.3e-16
/// (about one ulp; tested against libm over the whole range). For the filters whose chain of
/// dependent operations goes through an exponential per sample (the Gaussian comb profile of
/// case B): a libm call spills every live floating-point register (the x86-64 SysV ABI saves
/// none) and its latency sits on the chain; this is a few dozen independent multiply-adds.
/// Outside [`EXP_POLY_RANGE`] (and NaN) it is libm's `exp`.
#[inline(always)]
pub fn exp_poly(x: f64) -> f64 {
    exp_poly_with::<Separate>(x)
}

/// [`exp_poly`] with the multiply-adds of `A` ([`crate::fma`]; with [`Separate`] it is
/// `exp_poly`). The bound on the error holds for both.
#[inline(always)]
pub fn exp_poly_with<A: MulAdd>(x: f64) -> f64 {
    if !(x.abs() <= EXP_POLY_RANGE) {
        return x.exp();
    }
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    // fdlibm's split of ln 2: n·LN2_HI is exact for |n| < 2¹¹
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // 1.5·2⁵²: adding it rounds to the nearest integer, which then sits in the low bits
    const SHIFT: f64 = 6755399441055744.0;
    let t = A::ma(x, LOG2E, SHIFT);
    let n = t - SHIFT;
    let r = A::ma(-n, LN2_LO, A::ma(-n, LN2_HI, x));
    // q(r) = Σ_{k=2}^{13} r^{k−2}/k!
    const C: [f64; 12] = [
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40320.0,
        1.0 / 362880.0,
        1.0 / 3628800.0,
        1.0 / 39916800.0,
        1.0 / 479001600.0,
        1.0 / 6227020800.0,
    ];
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let a = [
        A::ma(C[1], r, C[0]),
        A::ma(C[3], r, C[2]),
        A::ma(C[5], r, C[4]),
        A::ma(C[7], r, C[6]),
        A::ma(C[9], r, C[8]),
        A::ma(C[11], r, C[10]),
    ];
    let b = [A::ma(a[1], r2, a[0]), A::ma(a[3], r2, a[2]), A::ma(a[5], r2, a[4])];
    let q = A::ma(b[2], r8, A::ma(b[1], r4, b[0]));
    let p = A::ma(r2, q, 1.0 + r);
    // 2ⁿ: n + 1023 in the exponent field (|n| ≤ 1022 here, a normal number)
    let scale = f64::from_bits((t.to_bits().wrapping_add(1023)) << 52);
    p * scale
}

/// A centred Gaussian `C(θ) = a·e^{−θ²·κ} + b` with κ = 1/w² precomputed: the form the case-C
/// scanner filters evaluate several times per sample (1e7 samples/s). Besides value, slope and
/// curvature it moves a known kernel e^{−θ²κ} to a nearby angle with [`exp_series`] instead
/// of a libm `exp` (the kernel at θ + d is e^{−θ²κ}·e^{−(2θ + d)·d·κ}).
///
/// The scanner's measurement ŷ = a_cir·C(θ) + b_cir is the same form ([`scaled`](Self::scaled)).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CentredGaussian {
    /// κ = 1/w² \[1/rad²\]
    pub inv_w2: f64,
    /// a
    pub amplitude: f64,
    /// b
    pub base: f64,
}

impl CentredGaussian {
    /// `amplitude·e^{−(θ/width)²} + base` (κ = 1/(width·width)).
    pub fn new(amplitude: f64, width: f64, base: f64) -> Self {
        CentredGaussian { inv_w2: 1.0 / (width * width), amplitude, base }
    }

    /// `s·C(θ) + o`: amplitude s·a, base s·b + o (κ unchanged).
    pub fn scaled(&self, s: f64, o: f64) -> Self {
        CentredGaussian { inv_w2: self.inv_w2, amplitude: s * self.amplitude, base: s * self.base + o }
    }

    /// The kernel `e^{−(θ·θ)·κ}`.
    #[inline]
    pub fn kernel(&self, theta: f64) -> f64 {
        (-(theta * theta) * self.inv_w2).exp()
    }

    /// The kernel at θ + d from the kernel `e` at θ: `e·exp_series(−(2θ + d)·d·κ)` for an
    /// exponent within the series' range; beyond it (a jump) the kernel at θ + d itself, by
    /// `exp`: the carried kernel times a large factor can be 0·∞ (NaN) or keep no digit.
    #[inline(always)]
    pub fn kernel_offset(&self, e: f64, theta: f64, d: f64) -> f64 {
        let x = -(2.0 * theta + d) * d * self.inv_w2;
        if x.abs() <= EXP_SERIES_RANGE {
            e * exp_series(x)
        } else {
            self.kernel(theta + d)
        }
    }

    /// The kernel at `to` from the kernel `e` at `from`: `e·exp_series(−(to − from)·(to + from)·κ)`,
    /// or (beyond the series' range, as [`kernel_offset`](Self::kernel_offset)) the kernel at `to`.
    #[inline(always)]
    pub fn kernel_moved(&self, e: f64, from: f64, to: f64) -> f64 {
        let x = -(to - from) * (to + from) * self.inv_w2;
        if x.abs() <= EXP_SERIES_RANGE {
            e * exp_series(x)
        } else {
            self.kernel(to)
        }
    }

    /// The term a·e^{−θ²κ} at `to` from the kernel `e` at `from`:
    /// `(a·e)·exp_series(−(to − from)·(to + from)·κ)`, or (beyond the series' range) `a·kernel(to)`.
    #[inline(always)]
    pub fn term_moved(&self, e: f64, from: f64, to: f64) -> f64 {
        let x = -(to - from) * (to + from) * self.inv_w2;
        if x.abs() <= EXP_SERIES_RANGE {
            self.amplitude * e * exp_series(x)
        } else {
            self.amplitude * self.kernel(to)
        }
    }

    /// C(θ) = `a·kernel + b`.
    #[inline]
    pub fn value(&self, theta: f64) -> f64 {
        self.amplitude * self.kernel(theta) + self.base
    }

    /// C′(θ) evaluated as `(((−2θ)·κ)·a)·kernel`.
    #[inline]
    pub fn slope(&self, theta: f64) -> f64 {
        -2.0 * theta * self.inv_w2 * self.amplitude * self.kernel(theta)
    }

    /// C″(θ) evaluated as `(((−2κ)·a)·e^{−s})·(1 − 2s)`, s = θ·θ·κ.
    #[inline]
    pub fn curvature(&self, theta: f64) -> f64 {
        let s = theta * theta * self.inv_w2;
        -2.0 * self.inv_w2 * self.amplitude * (-s).exp() * (1.0 - 2.0 * s)
    }

    /// The slope coefficient `−2κ·a`: C′(θ) = (−2κ·a)·θ·kernel.
    #[inline]
    pub fn slope_coefficient(&self) -> f64 {
        -2.0 * self.inv_w2 * self.amplitude
    }

    /// (C′, C″) at θ from the kernel `e` at θ, evaluated as `((−2θ)·κ)·(a·e)` and
    /// `((−2κ)·(a·e))·(1 − 2s)`, s = θ·θ·κ.
    #[inline]
    pub fn slope_curvature_from_kernel(&self, theta: f64, e: f64) -> (f64, f64) {
        let s = theta * theta * self.inv_w2;
        let ae = self.amplitude * e;
        (-2.0 * theta * self.inv_w2 * ae, -2.0 * self.inv_w2 * ae * (1.0 - 2.0 * s))
    }

    /// The slope of the term g = a·e^{−θ²κ} given g: `((−2θ)·κ)·g`.
    #[inline]
    pub fn slope_of_term(&self, theta: f64, g: f64) -> f64 {
        -2.0 * theta * self.inv_w2 * g
    }

    /// (C, C′) with C′ from the term g = a·kernel: `(g + b, ((−2θ)·κ)·g)` (rounds differently
    /// from [`slope`](Self::slope)).
    #[inline]
    pub fn value_and_slope(&self, theta: f64) -> (f64, f64) {
        let g = self.amplitude * self.kernel(theta);
        (g + self.base, self.slope_of_term(theta, g))
    }
}
