//! Parallel-plate sensor of case A: the multi-channel single-axis evaluator ([`SingleAxisBank`]).

use super::closed_form::capacitance_single_d2;
use super::geometry::Limits;
use super::EPS0;

/// Terms of the fixed-degree series of [`SingleAxisBank`] (degree `BANK_TERMS − 1` in s = P²).
pub(super) const BANK_TERMS: usize = 10;
/// s = P² up to which [`BANK_TERMS`] terms suffice: every one of the three positive series
/// (A, A′/P, A″ below) then has a tail below 2e-17 of its sum (c_N·s^N/(1 − s) with the
/// largest coefficient ratio; the tail is summed in the tests). For the default geometry s = 0.015 is
/// |θ| ≈ 6.8 mrad on the outer channels (closing side), ≈ 9.9 mrad on the inner ones, so the
/// whole 6 mrad box runs the fixed-degree path. Beyond it (and outside the physical domain)
/// the bank falls back to [`capacitance_single_d2`], i.e. the adaptive series up to s = 1/2
/// and the closed form above (the cut-off of [`kernel1`](super::kernel::kernel1)).
pub(super) const BANK_S_MAX: f64 = 0.015;

/// A(P) = artanh(P)/P = Σ sⁿ/(2n+1).
pub(super) const BANK_CA: [f64; BANK_TERMS] = {
    let mut t = [0.0; BANK_TERMS];
    let mut n = 0;
    while n < BANK_TERMS {
        t[n] = 1.0 / ((2 * n + 1) as f64);
        n += 1;
    }
    t
};

/// A′(P)/P = Σ 2(n+1)/(2n+3)·sⁿ.
pub(super) const BANK_CA1: [f64; BANK_TERMS] = {
    let mut t = [0.0; BANK_TERMS];
    let mut n = 0;
    while n < BANK_TERMS {
        t[n] = (2 * (n + 1)) as f64 / ((2 * n + 3) as f64);
        n += 1;
    }
    t
};

/// A″(P) = Σ (2n+1)(2n+2)/(2n+3)·sⁿ (= 2A_s + 4s·A_ss of [`kernel1`](super::kernel::kernel1)).
pub(super) const BANK_CA2: [f64; BANK_TERMS] = {
    let mut t = [0.0; BANK_TERMS];
    let mut n = 0;
    while n < BANK_TERMS {
        t[n] = ((2 * n + 1) * (2 * n + 2)) as f64 / ((2 * n + 3) as f64);
        n += 1;
    }
    t
};

/// Σ c_j·s^j for 10 coefficients by Estrin's scheme (s2 = s², s4 = s⁴, s8 = s⁸): four levels
/// of dependent operations instead of Horner's nine. With positive c_j and s ≥ 0 every
/// operation adds non-negative numbers, so the rounding error stays a few ulps like Horner's.
#[inline(always)]
pub(super) fn estrin10(c: &[f64; BANK_TERMS], s: f64, s2: f64, s4: f64, s8: f64) -> f64 {
    let e0 = c[0] + c[1] * s;
    let e1 = c[2] + c[3] * s;
    let e2 = c[4] + c[5] * s;
    let e3 = c[6] + c[7] * s;
    let e4 = c[8] + c[9] * s;
    let f0 = e0 + e1 * s2;
    let f1 = e2 + e3 * s2;
    (f0 + f1 * s4) + e4 * s8
}

/// |θ| up to which [`tan_small`] uses its polynomial.
pub(super) const TAN_POLY_MAX: f64 = 0.02;

/// tan θ: for |θ| ≤ 0.02 the Maclaurin series θ·(1 + t/3 + 2t²/15 + 17t³/315 + 62t⁴/2835),
/// t = θ² ≤ 4e-4 (next term 1382t⁵/155925 < 1e-19 relative), by Estrin's scheme; `f64::tan`
/// (libm) otherwise. Agrees with libm to ≈ 1 ulp (tested), at a fraction of its latency.
#[inline(always)]
pub(super) fn tan_small(theta: f64) -> f64 {
    if theta.abs() <= TAN_POLY_MAX {
        let t = theta * theta;
        let t2 = t * t;
        let lo = 1.0 + t * (1.0 / 3.0);
        let hi = (2.0 / 15.0 + t * (17.0 / 315.0)) + t2 * (62.0 / 2835.0);
        theta * (lo + t2 * hi)
    } else {
        theta.tan()
    }
}

/// Up to four channels' single-axis capacitance C(θ), C′(θ), C″(θ) (θ_X = 0, as
/// [`capacitance_single_d2`]) at one angle, evaluated together.
///
/// Built once from each channel's [`Limits`] and D_n and the common εr; everything that does
/// not depend on θ is precomputed (electrode centre and half-width, ε0·εr·Δx·Δy, (Δx/2)·D_n).
/// [`SingleAxisBank::eval`] computes tan θ and sec²θ once for all channels and, per channel,
/// one division and three fixed-degree polynomials in s = P² (Estrin's scheme; all
/// coefficients positive, so the series keeps its no-cancellation property), with
///
/// ```text
/// D_c = D_n − a·x_c,  u = 1/D_c,  P = a·(Δx/2)·u,  g = (Δx/2)·D_n·u,   a = tan θ
/// C    = pre·u·A
/// dC/da  = pre·u²·(A′·g + A·x_c)
/// d²C/da² = pre·u³·(A″·g² + 4A′·g·x_c + 2A·x_c²)
/// C′ = sec²θ·dC/da,   C″ = sec²θ·(sec²θ·d²C/da² + 2a·dC/da)
/// ```
///
/// (the chain rule of [`capacitance_single_d2`], regrouped). A channel whose s exceeds
/// `BANK_S_MAX` = 0.015 (default geometry: |θ| > 6.8 mrad on the outer channels), or that is
/// outside the physical domain, is handed to [`capacitance_single_d2`] itself, so the result is
/// that function's everywhere: inside the fixed-degree region the two agree to ≤ 2e-15
/// (tests: C 8e-16 relative, C′ 1.1e-15 and C″ 1.7e-15 of their scales; tan θ is
/// `tan_small`, within 2 ulp of `f64::tan`).
/// Channels are stored packed: a bank of n channels costs n channel evaluations, not four.
/// Allocation-free.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SingleAxisBank {
    /// enabled channels (packed lanes 0..n)
    n: usize,
    /// lane → position in the caller's array
    slot: [usize; 4],
    /// electrode centre x_c = (w1 + w2)/2
    xc: [f64; 4],
    /// half-width Δx/2
    h: [f64; 4],
    /// (Δx/2)·D_n
    hdn: [f64; 4],
    d_n: [f64; 4],
    /// ε0·εr·Δx·Δy
    pre: [f64; 4],
    /// for the fallback
    limits: [Limits; 4],
    eps_r: f64,
}

impl SingleAxisBank {
    /// A bank of the channels given as `Some((limits, D_n))`; `None` entries are disabled and
    /// cost nothing in [`SingleAxisBank::eval`] (their outputs are NaN). Non-finite D_n or εr
    /// give NaN for that channel, like [`capacitance_single_d2`].
    pub fn new(channels: [Option<(Limits, f64)>; 4], eps_r: f64) -> Self {
        let zero = Limits { w1: 0.0, w2: 0.0, w3: 0.0, w4: 0.0 };
        let mut b = SingleAxisBank {
            n: 0,
            slot: [0; 4],
            xc: [0.0; 4],
            h: [0.0; 4],
            hdn: [0.0; 4],
            d_n: [f64::NAN; 4],
            pre: [0.0; 4],
            limits: [zero; 4],
            eps_r,
        };
        for (i, ch) in channels.iter().enumerate() {
            let Some((lim, d_n)) = *ch else { continue };
            let k = b.n;
            let dx = lim.w2 - lim.w1;
            let dy = lim.w4 - lim.w3;
            let ok = d_n.is_finite() && eps_r.is_finite();
            b.slot[k] = i;
            b.xc[k] = 0.5 * (lim.w1 + lim.w2);
            // a NaN half-width makes s NaN: such a channel always takes the fallback (NaN)
            b.h[k] = if ok { 0.5 * dx } else { f64::NAN };
            b.hdn[k] = 0.5 * dx * d_n;
            b.d_n[k] = d_n;
            b.pre[k] = EPS0 * eps_r * dx * dy;
            b.limits[k] = lim;
            b.n += 1;
        }
        b
    }

    /// Number of enabled channels.
    pub fn n_channels(&self) -> usize {
        self.n
    }

    /// (C \[F\], dC/dθ \[F/rad\], d²C/dθ² \[F/rad²\]) of every channel at the main-axis angle
    /// `theta`, in the positions given to [`SingleAxisBank::new`] (NaN for disabled channels,
    /// outside the physical domain and for non-finite input).
    #[inline]
    pub fn eval(&self, theta: f64) -> [(f64, f64, f64); 4] {
        let (packed, ok) = match self.n {
            1 => self.eval_lanes::<1>(theta),
            2 => self.eval_lanes::<2>(theta),
            3 => self.eval_lanes::<3>(theta),
            4 => self.eval_lanes::<4>(theta),
            _ => return [(f64::NAN, f64::NAN, f64::NAN); 4],
        };
        let mut out = [(f64::NAN, f64::NAN, f64::NAN); 4];
        for k in 0..self.n {
            out[self.slot[k]] = if ok & (1 << k) != 0 { packed[k] } else { self.fallback(k, theta) };
        }
        out
    }

    #[cold]
    #[inline(never)]
    fn fallback(&self, k: usize, theta: f64) -> (f64, f64, f64) {
        capacitance_single_d2(&self.limits[k], self.d_n[k], self.eps_r, theta)
    }

    /// Lanes 0..N by the fixed-degree series; bit k of the mask set if lane k is valid there.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // lane k of several structure-of-arrays fields
    pub(super) fn eval_lanes<const N: usize>(&self, theta: f64) -> ([(f64, f64, f64); 4], u32) {
        let a = tan_small(theta);
        let sa = 1.0 + a * a;
        let two_a = 2.0 * a;
        let mut out = [(0.0, 0.0, 0.0); 4];
        let mut ok = 0u32;
        for k in 0..N {
            let xc = self.xc[k];
            let dcn = self.d_n[k] - a * xc;
            let u = 1.0 / dcn;
            let p = a * self.h[k] * u;
            let s = p * p;
            let s2 = s * s;
            let s4 = s2 * s2;
            let s8 = s4 * s4;
            let ka = estrin10(&BANK_CA, s, s2, s4, s8);
            let k1 = estrin10(&BANK_CA1, s, s2, s4, s8);
            let k2 = estrin10(&BANK_CA2, s, s2, s4, s8);
            let ap = p * k1; // A′(P)
            let g = self.hdn[k] * u;
            let pu = self.pre[k] * u;
            let pu2 = pu * u;
            let pu3 = pu2 * u;
            let ag = ap * g;
            let c_a = pu2 * (ag + ka * xc);
            let c_aa = pu3 * (k2 * g * g + 4.0 * ag * xc + 2.0 * ka * xc * xc);
            out[k] = (pu * ka, sa * c_a, sa * (sa * c_aa + two_a * c_a));
            ok |= ((dcn > 0.0 && s <= BANK_S_MAX) as u32) << k;
        }
        (out, ok)
    }
}
