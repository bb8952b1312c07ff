//! Rotational parallel-plate capacitive sensor of the case-A micro-stage (dissertation §3.4.3,
//! Eq. 35–47, Table A.1/A.2; SPEC §4.2 and §4.5). Pure math: no FMI types, no allocation in the
//! evaluation functions.
//!
//! # Model
//!
//! A rotor element above the stator point `(w_X, w_Y)` sees the gap (Eq. 38; Y is the main axis)
//!
//! ```text
//! D(w_X, w_Y) = D_n − w_X·tan θ_Y + w_Y·tan θ_X
//! ```
//!
//! and the channel capacitance is the integral over the stator rectangle (Eq. 40)
//!
//! ```text
//! C(θ_X, θ_Y) = ∫_{w3}^{w4} ∫_{w1}^{w2} ε0·εr / D(w_X, w_Y) dw_X dw_Y
//! ```
//!
//! with the limits of SPEC §4.2 ([`Geometry::limits`]). Its closed form is Eq. 41–42; with
//! θ_X = 0 it reduces to Eq. 46, written here with the sign that equals the integral (SPEC §4.2):
//!
//! ```text
//! C(θ) = ε0·εr·(w4 − w3) / tan θ · ln[(D_n − w1·tan θ) / (D_n − w2·tan θ)]
//! ```
//!
//! The sensing readout is the transimpedance of the motion current (Eq. 43–45, 47):
//!
//! ```text
//! y = η·[∂C/∂θ_X, ∂C/∂θ_Y]·[ω_X, ω_Y]ᵀ   (dual axis)        y = η·∂C/∂θ·ω   (single axis)
//! ```
//!
//! and the off-axis rejection ratio (Eq. 56–57, SPEC §4.5) compares the two readouts
//! ([`off_axis_rejection`]).
//!
//! # Numerically stable form of Eq. 41–42 and Eq. 46
//!
//! Taken literally, both closed forms are 0/0 at θ = 0. Eq. 46 divides a log ratio that is
//! O(θ) by tan θ (relative error ≈ ε·D_n/(|θ|·Δx): 5e-9 at θ = 1e-9, garbage at 1e-13).
//! Eq. 41 divides a mixed second difference of D·ln D (each term ≈ D_n·|ln D_n|, the
//! difference ≈ θ_X·θ_Y·A/D_n) by tan θ_X·tan θ_Y: it loses ≈ 4 digits at |θ| = 1e-3, all 16
//! at |θ_X·θ_Y| ≈ 1e-15, and is 0/0 when either angle is exactly 0.
//!
//! This module re-centres the integral on the gap at the electrode's midpoint,
//! `D_c = D_n − a·x_c + b·y_c` (a = tan θ_Y, b = tan θ_X, x_c, y_c the electrode centre,
//! Δx = w2 − w1, Δy = w4 − w3), and writes `D = D_c·(1 − σP + ρQ)`, σ, ρ ∈ [−1, 1], with
//!
//! ```text
//! P = a·Δx / (2·D_c),   Q = b·Δy / (2·D_c),   C = ε0·εr·Δx·Δy / D_c · k(P, Q),
//! k(P, Q) = ¼ ∬ dσ dρ / (1 − σP + ρQ) = [G(P+Q) − G(P−Q)] / (4PQ),
//! G(z) = (1+z)·ln(1+z) + (1−z)·ln(1−z).
//! ```
//!
//! The bracket is Eq. 41–42 rewritten in the centred variables (the linear terms of g cancel),
//! and k(P, 0) = artanh(P)/P is Eq. 46. Writing x = (P−Q)², y = (P+Q)², k is the divided
//! difference g[x, y] of g(w) = G(√w) = Σ_{n≥1} wⁿ/(n(2n−1)), hence
//!
//! ```text
//! k = Σ_{n≥0} hₙ(x, y) / ((2n+1)(n+1)),     hₙ(x, y) = Σ_{j=0}^{n} xʲ·y^{n−j},
//! ```
//!
//! a series of positive terms only: no cancellation at any angle, θ = 0 included. The
//! derivatives are ∂k/∂P = P·k̃_P, ∂k/∂Q = Q·k̃_Q with k̃_P = 2(S + 4Q²m), k̃_Q = 2(S + 4P²m),
//! where S = Σ hₙ/(2n+3) and m = Σ Mₙ/((2n+5)(n+3)) are again positive series (Mₙ from the
//! positive recurrences Uₙ = y·Uₙ₋₁ + (n+1)xⁿ, Mₙ = y·Mₙ₋₁ + Uₙ). So even the off-axis
//! gradient ∂C/∂θ_X ∝ θ_X at θ_X = 1e-12 comes out to full *relative* precision.
//!
//! **Cut-off.** The series converges like yⁿ times a cubic in n; y < 1 for every configuration
//! without plate contact (contact ⇔ |P| + |Q| ≥ 1). Terms are added until each new term is
//! below 1e-17 of its partial sum (≈ 13 terms at y = 0.04, the |θ| ≤ 6 mrad box of the default
//! geometry; ≈ 60 at y = 0.5). Above `y = 1/2` the series gets slow while the closed forms
//! become well conditioned, so the closed forms are used there: then max(|P|, |Q|) > 0.35, the
//! divisions by P (or by y − x = 4PQ) lose at most about one decimal digit, and the
//! remaining 0/0 in the *smaller* of P, Q is avoided by two sub-cases (see `kernel` in the
//! source). For the default geometry, y = 1/2 is reached only at |θ_Y| ≈ 13.0 mrad on the outer channels,
//! 94 % of the way to the contact angle (≈ 13.8 mrad), so the working range always runs the
//! series. Tests in this file check both regimes against adaptive quadrature.
//!
//! Outside the physical domain (D ≤ 0 anywhere on the electrode, or non-finite input) every
//! evaluation function returns NaN in all outputs.

use mems_core::quadrature::{gk15, integrate_abs};

/// Electric constant ε0 \[F/m\] (CODATA 2018).
pub const EPS0: f64 = 8.8541878128e-12;

/// The four sensing channels of one axis (Table A.1). Outer stators 1A, 2A are `S_A` wide,
/// inner stators 1B, 2B are `S_B` wide; 1A and 2B lie at negative w_X, 1B and 2A at positive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    Ch1A,
    Ch1B,
    Ch2A,
    Ch2B,
}

impl Channel {
    /// All channels, in the order the FMU reports them (1A, 1B, 2A, 2B).
    pub const ALL: [Channel; 4] = [Channel::Ch1A, Channel::Ch1B, Channel::Ch2A, Channel::Ch2B];

    /// "1A", "1B", "2A" or "2B".
    pub fn name(self) -> &'static str {
        match self {
            Channel::Ch1A => "1A",
            Channel::Ch1B => "1B",
            Channel::Ch2A => "2A",
            Channel::Ch2B => "2B",
        }
    }

    /// Position in [`Channel::ALL`].
    pub fn index(self) -> usize {
        match self {
            Channel::Ch1A => 0,
            Channel::Ch1B => 1,
            Channel::Ch2A => 2,
            Channel::Ch2B => 3,
        }
    }

    /// The mirror channel (1A ↔ 2A, 1B ↔ 2B): `C_mirror(θ_X, θ_Y) = C(θ_X, −θ_Y)`.
    pub fn mirror(self) -> Channel {
        match self {
            Channel::Ch1A => Channel::Ch2A,
            Channel::Ch1B => Channel::Ch2B,
            Channel::Ch2A => Channel::Ch1A,
            Channel::Ch2B => Channel::Ch1B,
        }
    }
}

/// Electrode dimensions (Table A.2), SI units \[m\]. `W` is the total width across the rotors,
/// `S_A`/`S_B` the outer/inner stator widths, `D_W` the distance between stators.
#[allow(non_snake_case)]
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geometry {
    pub W: f64,
    pub S_A: f64,
    pub S_B: f64,
    pub D_W: f64,
    /// Relative permittivity of the gap (1 for air).
    pub eps_r: f64,
}

impl Default for Geometry {
    /// Table A.2: W = 2780 µm, S_A = 400 µm, S_B = 320 µm, D_W = 195 µm, εr = 1.
    fn default() -> Self {
        Geometry {
            W: 2780e-6,
            S_A: 400e-6,
            S_B: 320e-6,
            D_W: 195e-6,
            eps_r: 1.0,
        }
    }
}

/// Integration limits of Eq. 40: w_X ∈ [w1, w2] (main-axis lever arm), w_Y ∈ [w3, w4].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Limits {
    pub w1: f64,
    pub w2: f64,
    pub w3: f64,
    pub w4: f64,
}

impl Limits {
    /// Stator area (w2 − w1)·(w4 − w3) \[m²\].
    pub fn area(&self) -> f64 {
        (self.w2 - self.w1) * (self.w4 - self.w3)
    }

    /// C at θ_X = θ_Y = 0: ε0·εr·A/D_n \[F\].
    pub fn nominal_capacitance(&self, d_n: f64, eps_r: f64) -> f64 {
        EPS0 * eps_r * self.area() / d_n
    }
}

impl Geometry {
    /// Integration limits of a channel (SPEC §4.2 table; the dump's garbled 2A row is replaced
    /// by the mirror image of 1A).
    pub fn limits(&self, ch: Channel) -> Limits {
        let h = 0.5 * self.W;
        let (w1, w2) = match ch {
            Channel::Ch1A => (-h, -h + self.S_A),
            Channel::Ch2B => (
                -h + self.S_A + self.D_W,
                -h + self.S_A + self.D_W + self.S_B,
            ),
            Channel::Ch1B => (h - self.S_A - self.D_W - self.S_B, h - self.S_A - self.D_W),
            Channel::Ch2A => (h - self.S_A, h),
        };
        Limits {
            w1,
            w2,
            w3: -0.5 * self.S_A,
            w4: 0.5 * self.S_A,
        }
    }
}

/// Value and gradient of the capacitance: C \[F\], ∂C/∂θ_X and ∂C/∂θ_Y \[F/rad\].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CapGrad {
    pub c: f64,
    pub dc_dthx: f64,
    pub dc_dthy: f64,
}

impl CapGrad {
    const NAN: CapGrad = CapGrad {
        c: f64::NAN,
        dc_dthx: f64::NAN,
        dc_dthy: f64::NAN,
    };
}

// ---------------------------------------------------------------------------------------------
// Normalised kernel k(P, Q) = ¼ ∬_{[-1,1]²} dσ dρ / (1 − σP + ρQ) and its scaled derivatives.
// ---------------------------------------------------------------------------------------------

/// Series regime: y = (|P| + |Q|)² ≤ this value (see the module docs for the choice).
const SERIES_Y_MAX: f64 = 0.5;
/// Relative size of the last series term at which summation stops.
const SERIES_TOL: f64 = 1e-17;
/// Hard cap on series terms (y ≤ 1/2 needs ≈ 60).
const SERIES_NMAX: usize = 160;
/// Closed-form regime: ratio min/max of |P|, |Q| above which the divided-difference form is used.
const CLOSED_RATIO: f64 = 0.1;
/// Closed-form regime, small ratio: the smaller variable q ≤ this × (1 − p) uses the q² series.
const Q2_SERIES_FRAC: f64 = 0.02;

/// 1 / ((2n+1)(n+1)), the coefficients of k in terms of hₙ.
const C_TAB: [f64; SERIES_NMAX + 3] = {
    let mut t = [0.0; SERIES_NMAX + 3];
    let mut n = 0;
    while n < SERIES_NMAX + 3 {
        t[n] = 1.0 / (((2 * n + 1) * (n + 1)) as f64);
        n += 1;
    }
    t
};

/// 1 / (2n+1).
const INV_ODD: [f64; SERIES_NMAX + 3] = {
    let mut t = [0.0; SERIES_NMAX + 3];
    let mut n = 0;
    while n < SERIES_NMAX + 3 {
        t[n] = 1.0 / ((2 * n + 1) as f64);
        n += 1;
    }
    t
};

/// k(P, Q) with kp = (∂k/∂P)/P and kq = (∂k/∂Q)/Q (both even in P and Q, finite at 0).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Kern {
    k: f64,
    kp: f64,
    kq: f64,
}

/// Kernel dispatch. Preconditions: |P| + |Q| < 1 (checked by the callers).
///
/// * y = (|P|+|Q|)² ≤ 1/2: positive series in x = (P−Q)², y ([`kernel_series`]).
/// * otherwise, with p = max, q = min of |P|, |Q| (so p > 0.35):
///   - q/p ≥ 0.1: divided differences of g, g′ at x, y (y − x = 4pq ≥ y/3, no 0/0);
///   - q/p < 0.1 and q ≤ 0.02·(1 − p): series in q² with closed-form coefficients in p
///     (ratio q²/(1−p)² ≤ 4e-4, 7 terms);
///   - otherwise: Eq. 41 regrouped as [ln((1+p+q)/(1−p+q)) + φ(2q/(1+p−q)) − φ(2q/(1−p−q))]/(2p),
///     φ(z) = ln(1+z)/z, where q is bounded away from 0 relative to 1 − p.
#[inline]
fn kernel(p: f64, q: f64) -> Kern {
    let (p, q) = (p.abs(), q.abs());
    let s = p + q;
    if s * s <= SERIES_Y_MAX {
        return kernel_series(p, q);
    }
    let (hi, lo, swapped) = if p >= q { (p, q, false) } else { (q, p, true) };
    let r = if lo <= CLOSED_RATIO * hi {
        if lo <= Q2_SERIES_FRAC * (1.0 - hi) {
            kernel_q2_series(hi, lo)
        } else {
            kernel_log_form(hi, lo)
        }
    } else {
        kernel_divided(hi, lo)
    };
    if swapped {
        Kern {
            k: r.k,
            kp: r.kq,
            kq: r.kp,
        }
    } else {
        r
    }
}

/// Positive-term series (module docs). All recurrences add non-negative numbers.
#[inline]
fn kernel_series(p: f64, q: f64) -> Kern {
    let x = (p - q) * (p - q);
    let y = (p + q) * (p + q);
    let mut xn = 1.0; // xⁿ
    let mut h = 1.0; // hₙ
    let mut u = 1.0; // Uₙ = Σ (j+1) xʲ y^{n−j}
    let mut mm = 1.0; // Mₙ = Σ (j+1)(n+1−j) xʲ y^{n−j}
    let mut k = 1.0; // Σ hₙ C_TAB[n]
    let mut s = INV_ODD[1]; // Σ hₙ / (2n+3)   (= k_x + k_y)
    let mut m = C_TAB[2]; // Σ Mₙ C_TAB[n+2]  (= (k_y − k_x)/(y − x))
    let mut n = 1;
    while n < SERIES_NMAX {
        xn *= x;
        h = y * h + xn;
        u = y * u + (n + 1) as f64 * xn;
        mm = y * mm + u;
        let tk = h * C_TAB[n];
        let ts = h * INV_ODD[n + 1];
        let tm = mm * C_TAB[n + 2];
        k += tk;
        s += ts;
        m += tm;
        if tk <= SERIES_TOL * k && ts <= SERIES_TOL * s && tm <= SERIES_TOL * m {
            break;
        }
        n += 1;
    }
    Kern {
        k,
        kp: 2.0 * (s + 4.0 * q * q * m),
        kq: 2.0 * (s + 4.0 * p * p * m),
    }
}

/// G(√w) = (1+z)ln(1+z) + (1−z)ln(1−z), z = √w.
#[inline]
fn g_of_w(w: f64) -> f64 {
    let z = w.sqrt();
    (1.0 + z) * z.ln_1p() + (1.0 - z) * (-z).ln_1p()
}

/// g′(w) = artanh(√w)/√w.
#[inline]
fn gp_of_w(w: f64) -> f64 {
    let z = w.sqrt();
    if z < 1e-8 {
        1.0 + w / 3.0
    } else {
        z.atanh() / z
    }
}

/// Closed form by divided differences of g at x = (p−q)², y = (p+q)²; needs q/p ≥ 0.1, y > 1/2.
#[inline]
fn kernel_divided(p: f64, q: f64) -> Kern {
    let x = (p - q) * (p - q);
    let y = (p + q) * (p + q);
    let dw = 4.0 * p * q;
    let k = (g_of_w(y) - g_of_w(x)) / dw;
    let gpx = gp_of_w(x);
    let gpy = gp_of_w(y);
    let s = (gpy - gpx) / dw;
    let m = ((gpy - k) - (k - gpx)) / (dw * dw);
    Kern {
        k,
        kp: 2.0 * (s + 4.0 * q * q * m),
        kq: 2.0 * (s + 4.0 * p * p * m),
    }
}

/// k = Σ_{j≥0} q^{2j} K_j(p), K_0 = artanh(p)/p,
/// K_j = [(1−p)^{−2j} − (1+p)^{−2j}] / (4j(2j+1)p); needs p > 0.35 and q ≤ 0.02(1 − p).
#[inline]
fn kernel_q2_series(p: f64, q: f64) -> Kern {
    let t = q * q;
    let ip = 1.0 / (1.0 - p);
    let jp = 1.0 / (1.0 + p);
    let k0 = p.atanh() / p;
    let k0p = (ip * jp - k0) / p;
    let (mut k, mut kdp, mut kq) = (k0, k0p, 0.0);
    let (ip2, jp2) = (ip * ip, jp * jp);
    let (mut ap, mut bp) = (ip2, jp2); // (1−p)^{−2j}, (1+p)^{−2j}
    let mut tj1 = 1.0; // t^{j−1}
    for j in 1..=7 {
        let jf = j as f64;
        let am = ap - bp;
        let amp = 2.0 * jf * (ap * ip + bp * jp);
        let den = 4.0 * jf * (2.0 * jf + 1.0);
        let kj = am / (den * p);
        let kjp = (amp * p - am) / (den * p * p);
        kq += 2.0 * jf * tj1 * kj;
        let tj = tj1 * t;
        k += tj * kj;
        kdp += tj * kjp;
        tj1 = tj;
        ap *= ip2;
        bp *= jp2;
    }
    Kern { k, kp: kdp / p, kq }
}

/// φ(z) = ln(1+z)/z.
#[inline]
fn phi(z: f64) -> f64 {
    if z.abs() < 1e-4 {
        1.0 + z * (-0.5 + z * (1.0 / 3.0 - 0.25 * z))
    } else {
        z.ln_1p() / z
    }
}

/// φ′(z) = (1/(1+z) − φ(z))/z, by its Maclaurin series Σ_{j≥1} (−1)ʲ j/(j+1) z^{j−1} for |z| < 0.1.
#[inline]
fn dphi(z: f64) -> f64 {
    if z.abs() < 0.1 {
        let mut acc = 0.0;
        let mut j = 18;
        while j >= 1 {
            let jf = j as f64;
            let c = if j % 2 == 0 {
                jf / (jf + 1.0)
            } else {
                -jf / (jf + 1.0)
            };
            acc = c + z * acc;
            j -= 1;
        }
        acc
    } else {
        (1.0 / (1.0 + z) - phi(z)) / z
    }
}

/// Eq. 41 regrouped for q ≪ p: 2p·k = L + φ(z1) − φ(z2), L = ln((1+p+q)/(1−p+q)),
/// z1 = 2q/(1+p−q), z2 = 2q/(1−p−q). Needs p > 0.35 and q > 0.02(1 − p).
#[inline]
fn kernel_log_form(p: f64, q: f64) -> Kern {
    let e = 1.0 + p + q;
    let d1 = 1.0 + p - q;
    let d2 = 1.0 - p - q;
    let d3 = 1.0 - p + q;
    let l = (2.0 * p / d3).ln_1p();
    let z1 = 2.0 * q / d1;
    let z2 = 2.0 * q / d2;
    let (dp1, dp2) = (dphi(z1), dphi(z2));
    let n = l + phi(z1) - phi(z2);
    let k = n / (2.0 * p);
    let n_p = 1.0 / e + 1.0 / d3 - dp1 * z1 / d1 - dp2 * z2 / d2;
    let n_q =
        -2.0 * p / (e * d3) + dp1 * 2.0 * (1.0 + p) / (d1 * d1) - dp2 * 2.0 * (1.0 - p) / (d2 * d2);
    let k_p = (n_p - 2.0 * k) / (2.0 * p);
    let k_q = n_q / (2.0 * p);
    Kern {
        k,
        kp: k_p / p,
        kq: k_q / q,
    }
}

/// Single-axis kernel A(P) = artanh(P)/P = Σ P^{2n}/(2n+1), with a1 = A′(P)/P and a2 = A″(P).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Kern1 {
    a: f64,
    a1: f64,
    a2: f64,
}

/// Same cut-off as [`kernel`] (s = P² ≤ 1/2 ⇒ series in s with positive terms; otherwise the
/// closed forms A = artanh P / P, A′ = (1/(1−P²) − A)/P, A″ = (2P/(1−P²)² − 2A′)/P, whose
/// cancellation factors are ≤ 3 for P² > 1/2).
#[inline]
fn kernel1(p: f64) -> Kern1 {
    let s = p * p;
    if s <= SERIES_Y_MAX {
        // A = Σ sⁿ/(2n+1), A_s = Σ (n+1) sⁿ/(2n+3), A_ss = Σ (n+1)(n+2) sⁿ/(2n+5)
        let mut sn = 1.0;
        let mut a = 1.0;
        let mut a_s = INV_ODD[1];
        let mut a_ss = 2.0 * INV_ODD[2];
        let mut n = 1;
        while n < SERIES_NMAX {
            sn *= s;
            let nf = n as f64;
            let t0 = sn * INV_ODD[n];
            let t1 = (nf + 1.0) * sn * INV_ODD[n + 1];
            let t2 = (nf + 1.0) * (nf + 2.0) * sn * INV_ODD[n + 2];
            a += t0;
            a_s += t1;
            a_ss += t2;
            if t0 <= SERIES_TOL * a && t1 <= SERIES_TOL * a_s && t2 <= SERIES_TOL * a_ss {
                break;
            }
            n += 1;
        }
        Kern1 {
            a,
            a1: 2.0 * a_s,
            a2: 2.0 * a_s + 4.0 * s * a_ss,
        }
    } else {
        let a = p.atanh() / p;
        let om = 1.0 / ((1.0 - p) * (1.0 + p));
        let ap = (om - a) / p;
        let app = (2.0 * p * om * om - 2.0 * ap) / p;
        Kern1 {
            a,
            a1: ap / p,
            a2: app,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Public closed forms
// ---------------------------------------------------------------------------------------------

/// Single-axis closed form (Eq. 46 with the SPEC's sign): `theta` is the main-axis (Y) angle,
/// θ_X = 0. Returns (C \[F\], dC/dθ \[F/rad\]). Allocation-free, O(10) flops + a short series.
/// NaN if the plates would touch (D ≤ 0 somewhere on the electrode) or input is not finite.
pub fn capacitance_single(lim: &Limits, d_n: f64, eps_r: f64, theta: f64) -> (f64, f64) {
    let (c, dc, _) = capacitance_single_d2(lim, d_n, eps_r, theta);
    (c, dc)
}

/// Single-axis closed form with the second derivative: (C, dC/dθ, d²C/dθ²). The second
/// derivative is what the full EKF Jacobian ∂(η·C′(θ)·ω)/∂θ = η·C″(θ)·ω needs (SPEC §4.3).
pub fn capacitance_single_d2(lim: &Limits, d_n: f64, eps_r: f64, theta: f64) -> (f64, f64, f64) {
    let a = theta.tan();
    let sa = 1.0 + a * a;
    let dx = lim.w2 - lim.w1;
    let dy = lim.w4 - lim.w3;
    let xc = 0.5 * (lim.w1 + lim.w2);
    let dcn = d_n - a * xc;
    let p = a * dx / (2.0 * dcn);
    if !(dcn > 0.0 && p.abs() < 1.0 && d_n.is_finite() && eps_r.is_finite()) {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let kk = kernel1(p);
    let pre = EPS0 * eps_r * dx * dy;
    let u = 1.0 / dcn;
    let u_a = xc * u * u;
    let u_aa = 2.0 * xc * xc * u * u * u;
    let p_a = 0.5 * dx * d_n * u * u;
    let p_aa = dx * d_n * xc * u * u * u;
    let a_p = p * kk.a1; // A′(P)
    let c = pre * kk.a * u;
    let c_a = pre * (a_p * p_a * u + kk.a * u_a);
    let c_aa = pre * (kk.a2 * p_a * p_a * u + a_p * p_aa * u + 2.0 * a_p * p_a * u_a + kk.a * u_aa);
    (c, sa * c_a, sa * sa * c_aa + 2.0 * a * sa * c_a)
}

/// Dual-axis closed form (Eq. 41–42), gap D = D_n − w_X·tan θ_Y + w_Y·tan θ_X,
/// w_X ∈ [w1, w2], w_Y ∈ [w3, w4]. Value and gradient; allocation-free.
/// NaN in all fields if the plates would touch or input is not finite.
pub fn capacitance_dual(lim: &Limits, d_n: f64, eps_r: f64, theta_x: f64, theta_y: f64) -> CapGrad {
    let a = theta_y.tan();
    let b = theta_x.tan();
    let dx = lim.w2 - lim.w1;
    let dy = lim.w4 - lim.w3;
    let xc = 0.5 * (lim.w1 + lim.w2);
    let yc = 0.5 * (lim.w3 + lim.w4);
    let dcn = d_n - a * xc + b * yc;
    let p = a * dx / (2.0 * dcn);
    let q = b * dy / (2.0 * dcn);
    if !(dcn > 0.0 && p.abs() + q.abs() < 1.0 && d_n.is_finite() && eps_r.is_finite()) {
        return CapGrad::NAN;
    }
    let kk = kernel(p, q);
    let pre = EPS0 * eps_r * dx * dy;
    let u = 1.0 / dcn;
    let f = pre * u * u;
    // ∂C/∂a = pre/D_c² [k_P (Δx/2)(D_n + b y_c)/D_c + (Q k_Q + k) x_c]
    // ∂C/∂b = pre/D_c² [k_Q (Δy/2)(D_n − a x_c)/D_c − (P k_P + k) y_c],  k_P = P·kp, k_Q = Q·kq
    let dc_da = f * (p * kk.kp * 0.5 * dx * (d_n + b * yc) * u + (q * q * kk.kq + kk.k) * xc);
    let dc_db = f * (q * kk.kq * 0.5 * dy * (d_n - a * xc) * u - (p * p * kk.kp + kk.k) * yc);
    CapGrad {
        c: pre * kk.k * u,
        dc_dthx: (1.0 + b * b) * dc_db,
        dc_dthy: (1.0 + a * a) * dc_da,
    }
}

// ---------------------------------------------------------------------------------------------
// Multi-channel single-axis evaluator
// ---------------------------------------------------------------------------------------------

/// Terms of the fixed-degree series of [`SingleAxisBank`] (degree `BANK_TERMS − 1` in s = P²).
const BANK_TERMS: usize = 10;
/// s = P² up to which [`BANK_TERMS`] terms suffice: every one of the three positive series
/// (A, A′/P, A″ below) then has a tail below 2e-17 of its sum (c_N·s^N/(1 − s) with the
/// largest coefficient ratio; the tail is summed in the tests). For the default geometry s = 0.015 is
/// |θ| ≈ 6.8 mrad on the outer channels (closing side), ≈ 9.9 mrad on the inner ones, so the
/// whole 6 mrad box runs the fixed-degree path. Beyond it (and outside the physical domain)
/// the bank falls back to [`capacitance_single_d2`], i.e. the adaptive series up to s = 1/2
/// and the closed form above (the cut-off of [`kernel1`]).
const BANK_S_MAX: f64 = 0.015;

/// A(P) = artanh(P)/P = Σ sⁿ/(2n+1).
const BANK_CA: [f64; BANK_TERMS] = {
    let mut t = [0.0; BANK_TERMS];
    let mut n = 0;
    while n < BANK_TERMS {
        t[n] = 1.0 / ((2 * n + 1) as f64);
        n += 1;
    }
    t
};

/// A′(P)/P = Σ 2(n+1)/(2n+3)·sⁿ.
const BANK_CA1: [f64; BANK_TERMS] = {
    let mut t = [0.0; BANK_TERMS];
    let mut n = 0;
    while n < BANK_TERMS {
        t[n] = (2 * (n + 1)) as f64 / ((2 * n + 3) as f64);
        n += 1;
    }
    t
};

/// A″(P) = Σ (2n+1)(2n+2)/(2n+3)·sⁿ (= 2A_s + 4s·A_ss of [`kernel1`]).
const BANK_CA2: [f64; BANK_TERMS] = {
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
fn estrin10(c: &[f64; BANK_TERMS], s: f64, s2: f64, s4: f64, s8: f64) -> f64 {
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
const TAN_POLY_MAX: f64 = 0.02;

/// tan θ: for |θ| ≤ 0.02 the Maclaurin series θ·(1 + t/3 + 2t²/15 + 17t³/315 + 62t⁴/2835),
/// t = θ² ≤ 4e-4 (next term 1382t⁵/155925 < 1e-19 relative), by Estrin's scheme; `f64::tan`
/// (libm) otherwise. Agrees with libm to ≈ 1 ulp (tested), at a fraction of its latency.
#[inline(always)]
fn tan_small(theta: f64) -> f64 {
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
        let zero = Limits {
            w1: 0.0,
            w2: 0.0,
            w3: 0.0,
            w4: 0.0,
        };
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
            out[self.slot[k]] = if ok & (1 << k) != 0 {
                packed[k]
            } else {
                self.fallback(k, theta)
            };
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
    fn eval_lanes<const N: usize>(&self, theta: f64) -> ([(f64, f64, f64); 4], u32) {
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

// ---------------------------------------------------------------------------------------------
// Reference quadrature of Eq. 40
// ---------------------------------------------------------------------------------------------

/// ∬ f(w_X, w_Y) over the limits by nested adaptive Gauss–Kronrod, relative tolerance `rel`
/// with respect to ∬|f| (which makes integrals that vanish by symmetry terminate).
fn quad2<F: Fn(f64, f64) -> f64>(f: &F, lim: &Limits, rel: f64) -> f64 {
    let inner_abs = |y: f64| gk15(&|x: f64| f(x, y), lim.w1, lim.w2).abs;
    let scale = gk15(&inner_abs, lim.w3, lim.w4).abs;
    let dy = (lim.w4 - lim.w3).abs();
    let tol = rel * scale;
    let inner_tol = 0.1 * tol / dy;
    let outer = |y: f64| integrate_abs(&|x: f64| f(x, y), lim.w1, lim.w2, inner_tol, 30);
    integrate_abs(&outer, lim.w3, lim.w4, tol, 30)
}

/// Reference: nested adaptive Gauss–Kronrod (G7–K15) quadrature of Eq. 40 and of its
/// θ-derivatives differentiated under the integral,
/// ∂C/∂θ_Y = ε0εr·sec²θ_Y ∬ w_X/D², ∂C/∂θ_X = −ε0εr·sec²θ_X ∬ w_Y/D²,
/// to ≈ 1e-14 relative (for ∂C/∂θ_X also when it is tiny, see the split below).
/// Slow (thousands of integrand calls); for tests and cross-checks.
/// NaN if the plates would touch.
pub fn capacitance_quadrature(
    lim: &Limits,
    d_n: f64,
    eps_r: f64,
    theta_x: f64,
    theta_y: f64,
) -> CapGrad {
    let a = theta_y.tan();
    let b = theta_x.tan();
    let gap = |x: f64, y: f64| d_n - x * a + y * b;
    let corners = [
        gap(lim.w1, lim.w3),
        gap(lim.w1, lim.w4),
        gap(lim.w2, lim.w3),
        gap(lim.w2, lim.w4),
    ];
    if !(corners.iter().all(|&d| d > 0.0) && d_n.is_finite() && eps_r.is_finite()) {
        return CapGrad::NAN;
    }
    const REL: f64 = 1e-14;
    let e = EPS0 * eps_r;
    let c = quad2(&|x, y| 1.0 / gap(x, y), lim, REL);
    let ix = quad2(
        &|x, y| {
            let d = gap(x, y);
            x / (d * d)
        },
        lim,
        REL,
    );
    // ∬ w_Y/D² nearly vanishes by symmetry, so it is split exactly into the b-independent part
    // with D0 = D_n − w_X·a (elementary, zero for symmetric w_Y limits) and a sign-definite
    // remainder w_Y/D² − w_Y/D0² = −b·w_Y²·(D0 + D)/(D²·D0²): the quadrature then stays
    // *relatively* accurate for tiny θ_X instead of carrying ε·∬|w_Y/D²| of round-off.
    let iy0 = 0.5 * (lim.w4 * lim.w4 - lim.w3 * lim.w3) * (lim.w2 - lim.w1)
        / ((d_n - a * lim.w1) * (d_n - a * lim.w2));
    let iy = iy0
        + quad2(
            &|x, y| {
                let d0 = d_n - x * a;
                let d = d0 + y * b;
                -b * y * y * (d0 + d) / (d * d * d0 * d0)
            },
            lim,
            REL,
        );
    CapGrad {
        c: e * c,
        dc_dthx: -e * (1.0 + b * b) * iy,
        dc_dthy: e * (1.0 + a * a) * ix,
    }
}

// ---------------------------------------------------------------------------------------------
// Off-axis rejection (Eq. 56–57)
// ---------------------------------------------------------------------------------------------

/// Off-axis rejection ratio (Eq. 56–57 as corrected by SPEC §4.5):
/// `R_off = 1 − (E_y / RMS(y_single)) / (θ̄_off/θ̄_main)`, `E_y = RMS(y_single − y_dual)`,
/// where `off_ratio` = θ̄_off/θ̄_main (e.g. 0.1 for 10 %). Returned as a fraction (0.9998 = 99.98 %).
/// Allocation-free. Panics if the slices differ in length; NaN for empty or all-zero y_single.
pub fn off_axis_rejection(y_single: &[f64], y_dual: &[f64], off_ratio: f64) -> f64 {
    assert_eq!(
        y_single.len(),
        y_dual.len(),
        "off_axis_rejection: y_single and y_dual differ in length"
    );
    let mut se = 0.0;
    let mut ss = 0.0;
    for (&s, &d) in y_single.iter().zip(y_dual) {
        let e = s - d;
        se += e * e;
        ss += s * s;
    }
    if y_single.is_empty() || ss == 0.0 {
        return f64::NAN;
    }
    // E_y / RMS(y_single) = sqrt(Σe² / Σs²): the 1/N factors cancel.
    1.0 - (se / ss).sqrt() / off_ratio
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const DN: f64 = 19.2e-6;
    const ETA: f64 = -2.40752e7;

    fn geo() -> Geometry {
        Geometry::default()
    }

    /// Gradient scale G = ε0·εr·A·w_max/D_n²: |∂C/∂θ_Y| at θ = 0 is G·|x_c|/w_max.
    fn grad_scale(lim: &Limits, d_n: f64) -> f64 {
        let wmax = lim
            .w1
            .abs()
            .max(lim.w2.abs())
            .max(lim.w3.abs())
            .max(lim.w4.abs());
        EPS0 * lim.area().abs() * wmax / (d_n * d_n)
    }

    /// Floor of the derivative norm: |Δ| / max(|ref|, DERIV_FLOOR·G). Components whose exact
    /// value is below 1e-6·G (only ∂C/∂θ_X with |θ_X| ≲ 1e-6 rad) are judged on absolute error
    /// ≤ tol·1e-6·G = 1e-13·G; everything else is judged relatively.
    const DERIV_FLOOR: f64 = 1e-6;

    fn rel(v: f64, r: f64) -> f64 {
        if v == r {
            0.0
        } else {
            (v - r).abs() / r.abs()
        }
    }

    fn rel_d(v: f64, r: f64, g: f64) -> f64 {
        (v - r).abs() / r.abs().max(DERIV_FLOOR * g)
    }

    /// Angles of the accuracy grid: exact zero, sub-1e-8 values, and up to the 6 mrad box.
    const ANGLES: [f64; 19] = [
        0.0, 1e-9, -3e-12, 1e-8, -1e-8, 1e-6, -1e-6, 1e-4, -1e-4, 1e-3, -1e-3, 3e-3, -3e-3, 4.5e-3,
        -4.5e-3, 6e-3, -6e-3, 5.99e-3, -2.2e-3,
    ];

    /// Eq. 46 literally (SPEC sign), for θ not tiny.
    fn eq46_literal(lim: &Limits, d_n: f64, theta: f64) -> f64 {
        let t = theta.tan();
        EPS0 * (lim.w4 - lim.w3) / t * ((d_n - lim.w1 * t) / (d_n - lim.w2 * t)).ln()
    }

    /// Eq. 41–42 literally (SPEC sign), for θ_X, θ_Y not tiny.
    fn eq41_literal(lim: &Limits, d_n: f64, theta_x: f64, theta_y: f64) -> f64 {
        let (ty, tx) = (theta_y.tan(), theta_x.tan());
        let g = |wx: f64, wy: f64| {
            let d = d_n - wx * ty + wy * tx;
            d * d.ln() - d
        };
        -EPS0 / (tx * ty)
            * (g(lim.w2, lim.w4) - g(lim.w2, lim.w3) - g(lim.w1, lim.w4) + g(lim.w1, lim.w3))
    }

    #[test]
    fn limits_match_spec_table() {
        let g = geo();
        let l = g.limits(Channel::Ch1A);
        assert_eq!(
            (l.w1, l.w2, l.w3, l.w4),
            (-1390e-6, -1390e-6 + 400e-6, -200e-6, 200e-6)
        );
        let l2 = g.limits(Channel::Ch2A);
        assert_eq!((l2.w1, l2.w2), (1390e-6 - 400e-6, 1390e-6));
        let b2 = g.limits(Channel::Ch2B);
        assert!(
            (b2.w1 - (-1390e-6 + 595e-6)).abs() < 1e-18
                && (b2.w2 - (-1390e-6 + 915e-6)).abs() < 1e-18
        );
        let b1 = g.limits(Channel::Ch1B);
        assert!(
            (b1.w1 - (1390e-6 - 915e-6)).abs() < 1e-18
                && (b1.w2 - (1390e-6 - 595e-6)).abs() < 1e-18
        );
        for ch in Channel::ALL {
            let (l, m) = (g.limits(ch), g.limits(ch.mirror()));
            assert!(
                (l.w1 + m.w2).abs() < 1e-18 && (l.w2 + m.w1).abs() < 1e-18,
                "{}",
                ch.name()
            );
            assert_eq!(Channel::ALL[ch.index()], ch);
        }
        let names: Vec<_> = Channel::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(names, ["1A", "1B", "2A", "2B"]);
    }

    #[test]
    fn nominal_capacitance_and_gradient_at_zero() {
        let g = geo();
        for ch in Channel::ALL {
            let l = g.limits(ch);
            for eps_r in [1.0, 1.0006] {
                let c0 = EPS0 * eps_r * (l.w2 - l.w1) * (l.w4 - l.w3) / DN;
                let dy0 = c0 * 0.5 * (l.w1 + l.w2) / DN; // ε0εr A x_c / D_n²
                let (cs, ds) = capacitance_single(&l, DN, eps_r, 0.0);
                let d = capacitance_dual(&l, DN, eps_r, 0.0, 0.0);
                for (v, r) in [(cs, c0), (d.c, c0), (ds, dy0), (d.dc_dthy, dy0)] {
                    assert!(rel(v, r) <= 4.0 * f64::EPSILON, "{}: {v} vs {r}", ch.name());
                }
                assert_eq!(d.dc_dthx, 0.0);
                assert!(rel(l.nominal_capacitance(DN, eps_r), c0) <= 2.0 * f64::EPSILON);
            }
        }
    }

    #[test]
    fn closed_forms_match_quadrature_over_the_6mrad_box() {
        // Required accuracy (brief): C ≤ 1e-9 relative, ∂C/∂θ ≤ 1e-7 in the floor norm of
        // `rel_d`. Design accuracy (what this implementation achieves; ≈1e-15 measured):
        // C ≤ 1e-13, ∂C/∂θ ≤ 1e-12, and ∂C/∂θ_X ≤ 1e-12 in *plain* relative error for every
        // θ_X ≠ 0 (the reference is relatively accurate there, see capacitance_quadrature).
        // Asserting the design level too makes a regression far below the requirement fail.
        const REQ_C: f64 = 1e-9;
        const REQ_D: f64 = 1e-7;
        const DESIGN_C: f64 = 1e-13;
        const DESIGN_D: f64 = 1e-12;
        let g = geo();
        let (mut worst_c, mut worst_dx, mut worst_dy) = (0.0f64, 0.0f64, 0.0f64);
        let mut worst_single = (0.0f64, 0.0f64);
        let mut worst_dx_plain = 0.0f64; // plain |Δ|/|exact| over every nonzero reference
        for ch in Channel::ALL {
            let l = g.limits(ch);
            let gs = grad_scale(&l, DN);
            for &ty in &ANGLES {
                for &tx in &ANGLES {
                    let r = capacitance_quadrature(&l, DN, 1.0, tx, ty);
                    let d = capacitance_dual(&l, DN, 1.0, tx, ty);
                    let ec = rel(d.c, r.c);
                    let ex = rel_d(d.dc_dthx, r.dc_dthx, gs);
                    let ey = rel_d(d.dc_dthy, r.dc_dthy, gs);
                    let at = format!("{} at (θX, θY) = ({tx:e}, {ty:e})", ch.name());
                    assert!(ec <= REQ_C, "{at}: C {} vs {} ({ec:e})", d.c, r.c);
                    assert!(
                        ex <= REQ_D,
                        "{at}: dC/dθX {} vs {} ({ex:e})",
                        d.dc_dthx,
                        r.dc_dthx
                    );
                    assert!(
                        ey <= REQ_D,
                        "{at}: dC/dθY {} vs {} ({ey:e})",
                        d.dc_dthy,
                        r.dc_dthy
                    );
                    assert!(
                        ec <= DESIGN_C && ex <= DESIGN_D && ey <= DESIGN_D,
                        "{at}: {ec:e} {ex:e} {ey:e}"
                    );
                    worst_c = worst_c.max(ec);
                    worst_dx = worst_dx.max(ex);
                    worst_dy = worst_dy.max(ey);
                    if tx == 0.0 {
                        assert_eq!(d.dc_dthx, 0.0);
                        let (cs, dcs) = capacitance_single(&l, DN, 1.0, ty);
                        let (e1, e2) = (rel(cs, r.c), rel_d(dcs, r.dc_dthy, gs));
                        assert!(e1 <= REQ_C && e2 <= REQ_D, "{at}: single {e1:e} {e2:e}");
                        assert!(
                            e1 <= DESIGN_C && e2 <= DESIGN_D,
                            "{at}: single {e1:e} {e2:e}"
                        );
                        worst_single = (worst_single.0.max(e1), worst_single.1.max(e2));
                    } else {
                        let e = rel(d.dc_dthx, r.dc_dthx);
                        assert!(e <= DESIGN_D, "{at}: dC/dθX plain relative {e:e}");
                        worst_dx_plain = worst_dx_plain.max(e);
                    }
                }
            }
        }
        eprintln!(
            "closed vs quadrature, |θ| ≤ 6 mrad, 4 channels × {}² angles: dual C {worst_c:.2e}, \
             dC/dθX {worst_dx:.2e} (plain relative, all θX ≠ 0: {worst_dx_plain:.2e}), \
             dC/dθY {worst_dy:.2e}; single C {:.2e}, dC/dθ {:.2e}",
            ANGLES.len(),
            worst_single.0,
            worst_single.1
        );
    }

    /// ∂C/∂θ_X ∝ θ_X near 0; at θ_X = 1e-9 the closed form must still be *relatively* exact.
    /// Reference slope: ∂²C/∂θ_X²|₀ = 2ε0 ∬ w_Y²/D³ (quadrature); ∂C/∂θ_X(θ_X) = slope·θ_X·(1 + O(θ_X²)).
    #[test]
    fn tiny_off_axis_gradient_is_relatively_accurate() {
        let g = geo();
        let mut worst = 0.0f64;
        for ch in Channel::ALL {
            let l = g.limits(ch);
            for ty in [0.0, 1e-9, -2e-3, 6e-3, -6e-3] {
                let a = f64::tan(ty);
                let slope = 2.0
                    * EPS0
                    * quad2(
                        &|x, y| {
                            let d = DN - x * a;
                            y * y / (d * d * d)
                        },
                        &l,
                        1e-14,
                    );
                // the reference slope·θ_X omits the θ_X³ term: relative ≈ 130·θ_X² here
                // (Q = 10.4·tan θ_X), i.e. 1.3e-12 at 1e-7 — below the 1e-9 tolerance.
                for tx in [1e-9, -3e-12, 1e-8, -1e-7] {
                    let d = capacitance_dual(&l, DN, 1.0, tx, ty);
                    let e = rel(d.dc_dthx, slope * tx);
                    worst = worst.max(e);
                    assert!(
                        e < 1e-9,
                        "{} θY={ty} θX={tx}: {} vs {} ({e:e})",
                        ch.name(),
                        d.dc_dthx,
                        slope * tx
                    );
                }
            }
        }
        eprintln!("tiny-θX gradient vs quadrature slope: worst pure relative error {worst:.2e}");
    }

    #[test]
    fn single_axis_equals_dual_axis_at_zero_off_axis() {
        let g = geo();
        for ch in Channel::ALL {
            let l = g.limits(ch);
            let mut th = -0.0135;
            while th <= 0.0135 {
                let (cs, ds) = capacitance_single(&l, DN, 1.0, th);
                let d = capacitance_dual(&l, DN, 1.0, 0.0, th);
                if cs.is_nan() {
                    assert!(d.c.is_nan());
                } else {
                    assert!(
                        rel(cs, d.c) < 1e-14 && rel(ds, d.dc_dthy) < 1e-14,
                        "{} θ={th}",
                        ch.name()
                    );
                    assert_eq!(d.dc_dthx, 0.0);
                }
                th += 1.7e-5;
            }
        }
    }

    #[test]
    fn literal_eq41_and_eq46_agree_at_moderate_angles() {
        let g = geo();
        for ch in Channel::ALL {
            let l = g.limits(ch);
            for (tx, ty) in [(6e-3, 6e-3), (-4e-3, 5e-3), (3e-3, -6e-3), (-6e-3, -2e-3)] {
                let lit = eq41_literal(&l, DN, tx, ty);
                let d = capacitance_dual(&l, DN, 1.0, tx, ty);
                assert!(
                    rel(d.c, lit) < 1e-8,
                    "{} Eq41 ({tx},{ty}): {} vs {lit}",
                    ch.name(),
                    d.c
                );
            }
            for ty in [6e-3, -6e-3, 1e-3, -3e-3, 0.012] {
                let lit = eq46_literal(&l, DN, ty);
                let (c, _) = capacitance_single(&l, DN, 1.0, ty);
                assert!(
                    rel(c, lit) < 1e-11,
                    "{} Eq46 ({ty}): {c} vs {lit}",
                    ch.name()
                );
            }
        }
    }

    #[test]
    fn derivatives_match_central_differences() {
        // Richardson-extrapolated central differences, (4·D(h/2) − D(h))/3: truncation
        // O(h⁴·C⁽⁵⁾) ≈ (h/(θ_c − |θ|))⁴ relative (θ_c ≈ 13.8 mrad contact angle), round-off
        // ≈ ε·C/h ≈ 1e-10·θ_c·|C′|/… — both < 1e-8 for h = 2e-6 at the angles below.
        fn rich(f: &dyn Fn(f64) -> f64, x: f64, h: f64) -> f64 {
            let d = |h: f64| (f(x + h) - f(x - h)) / (2.0 * h);
            (4.0 * d(0.5 * h) - d(h)) / 3.0
        }
        let g = geo();
        let h = 2e-6;
        let (mut worst, mut worst1) = (0.0f64, 0.0f64);
        for ch in Channel::ALL {
            let l = g.limits(ch);
            let gs = grad_scale(&l, DN);
            for (tx, ty) in [
                (0.0, 0.0),
                (0.0, 4e-3),
                (3e-3, -5e-3),
                (-6e-3, 6e-3),
                (5e-3, 1e-9),
                (2e-4, -6e-3),
            ] {
                let d = capacitance_dual(&l, DN, 1.0, tx, ty);
                let fdx = rich(&|t| capacitance_dual(&l, DN, 1.0, t, ty).c, tx, h);
                let fdy = rich(&|t| capacitance_dual(&l, DN, 1.0, tx, t).c, ty, h);
                let (ex, ey) = (rel_d(d.dc_dthx, fdx, gs), rel_d(d.dc_dthy, fdy, gs));
                assert!(
                    ex < 1e-7 && ey < 1e-7,
                    "{} ({tx},{ty}): {ex:e} {ey:e}",
                    ch.name()
                );
                worst = worst.max(ex).max(ey);
            }
            for ty in [0.0, 1e-9, 3e-3, -6e-3, 0.0125, -0.013] {
                let (_, d1, d2) = capacitance_single_d2(&l, DN, 1.0, ty);
                let fd1 = rich(&|t| capacitance_single_d2(&l, DN, 1.0, t).0, ty, h);
                let fd2 = rich(&|t| capacitance_single_d2(&l, DN, 1.0, t).1, ty, h);
                let (e1, e2) = (rel(d1, fd1), rel(d2, fd2));
                assert!(
                    e1 < 1e-7,
                    "{} single C′({ty}): {d1} vs {fd1} ({e1:e})",
                    ch.name()
                );
                assert!(
                    e2 < 1e-7,
                    "{} single C″({ty}): {d2} vs {fd2} ({e2:e})",
                    ch.name()
                );
                worst1 = worst1.max(e1).max(e2);
            }
        }
        eprintln!("gradient vs Richardson central differences (h = 2e-6): dual {worst:.2e}, single C′/C″ {worst1:.2e}");
    }

    #[test]
    fn second_derivative_matches_quadrature() {
        // d²C/dθ² = sec⁴θ·2ε0∬w_X²/D³ + 2·tanθ·sec²θ·ε0∬w_X/D²
        let g = geo();
        for ch in Channel::ALL {
            let l = g.limits(ch);
            for ty in [0.0, -3e-12, 2e-3, -6e-3, 0.0132] {
                let a = f64::tan(ty);
                let sa = 1.0 + a * a;
                let i2 = quad2(
                    &|x, _y| {
                        let d = DN - x * a;
                        x * x / (d * d * d)
                    },
                    &l,
                    1e-14,
                );
                let i1 = quad2(
                    &|x, _y| {
                        let d = DN - x * a;
                        x / (d * d)
                    },
                    &l,
                    1e-14,
                );
                let r = EPS0 * (sa * sa * 2.0 * i2 + 2.0 * a * sa * i1);
                let (_, _, d2) = capacitance_single_d2(&l, DN, 1.0, ty);
                assert!(rel(d2, r) < 1e-11, "{} C″({ty}): {d2} vs {r}", ch.name());
            }
        }
    }

    #[test]
    fn mirror_and_off_axis_symmetry() {
        let g = geo();
        for ch in Channel::ALL {
            let (l, m) = (g.limits(ch), g.limits(ch.mirror()));
            for (tx, ty) in [
                (0.0, 3e-3),
                (1e-9, -6e-3),
                (4e-3, 2e-3),
                (-6e-3, 6e-3),
                (2e-3, 0.0),
            ] {
                let d = capacitance_dual(&l, DN, 1.0, tx, ty);
                let dm = capacitance_dual(&m, DN, 1.0, tx, -ty);
                let dn = capacitance_dual(&l, DN, 1.0, -tx, ty);
                assert!(rel(d.c, dm.c) < 1e-14, "{}", ch.name());
                assert!(rel(d.dc_dthy, -dm.dc_dthy) < 1e-13, "{}", ch.name());
                assert!(rel(d.dc_dthx, dm.dc_dthx) < 1e-13, "{}", ch.name());
                assert_eq!(d.c, dn.c);
                assert_eq!(d.dc_dthx, -dn.dc_dthx);
                assert_eq!(d.dc_dthy, dn.dc_dthy);
                let (cs, ds) = capacitance_single(&l, DN, 1.0, ty);
                let (csm, dsm) = capacitance_single(&m, DN, 1.0, -ty);
                assert!(rel(cs, csm) < 1e-14 && rel(ds, -dsm) < 1e-13);
            }
        }
    }

    /// Kernel against direct quadrature in every regime (series, divided differences,
    /// q² series, log form), both argument orders.
    #[test]
    fn kernel_all_regimes_match_quadrature() {
        let unit = Limits {
            w1: -1.0,
            w2: 1.0,
            w3: -1.0,
            w4: 1.0,
        };
        let cases = [
            (0.0, 0.0),
            (1e-9, 0.0),
            (0.3, 1e-10),
            (0.2, 0.2),
            (0.7, 0.0),   // > cut-off, q = 0: q² series
            (0.7, 1e-3),  // q² series
            (0.9, 1e-3),  // q² series (1 − p = 0.1 → frac 0.01)
            (0.9, 0.005), // log form
            (0.8, 0.05),  // log form
            (0.6, 0.3),   // divided differences
            (0.45, 0.45), // divided differences, x = 0
            (0.97, 0.02), // log form near contact
            (0.705, 0.003),
        ];
        for &(p0, q0) in &cases {
            for &(p, q) in &[(p0, q0), (q0, p0), (-p0, q0)] {
                let kk = kernel(p, q);
                let rk = 0.25 * quad2(&|s, r| 1.0 / (1.0 - s * p + r * q), &unit, 1e-15);
                // ∂k/∂P = ¼∬ σ/u², ∂k/∂Q = −¼∬ ρ/u²
                let rp = 0.25
                    * quad2(
                        &|s, r| {
                            let u = 1.0 - s * p + r * q;
                            s / (u * u)
                        },
                        &unit,
                        1e-15,
                    );
                let rq = -0.25
                    * quad2(
                        &|s, r| {
                            let u = 1.0 - s * p + r * q;
                            r / (u * u)
                        },
                        &unit,
                        1e-15,
                    );
                // k_P, k_Q are O(1) at most; below 1e-5 judge on absolute error (≤ 1e-16,
                // the quadrature's own round-off floor). Tiny-angle relative accuracy is tested
                // separately (tiny_off_axis_gradient_is_relatively_accurate).
                let floor = 1e-5;
                assert!(rel(kk.k, rk) < 1e-13, "k({p},{q}) = {} vs {rk}", kk.k);
                let ep = (p * kk.kp - rp).abs() / rp.abs().max(floor);
                let eq = (q * kk.kq - rq).abs() / rq.abs().max(floor);
                assert!(ep < 1e-11, "k_P({p},{q}) = {} vs {rp} ({ep:e})", p * kk.kp);
                assert!(eq < 1e-11, "k_Q({p},{q}) = {} vs {rq} ({eq:e})", q * kk.kq);
                assert!(kk.kp.is_finite() && kk.kq.is_finite());
            }
        }
    }

    #[test]
    fn regime_boundaries_are_continuous() {
        let y0 = SERIES_Y_MAX.sqrt();
        for split in [0.0, 0.03, 0.3, 0.5] {
            let (p, q) = (y0 * (1.0 - split), y0 * split);
            let below = kernel_series(p * (1.0 - 1e-13), q * (1.0 - 1e-13));
            let above = kernel(p * (1.0 + 1e-13), q * (1.0 + 1e-13));
            for (a, b) in [
                (below.k, above.k),
                (below.kp, above.kp),
                (below.kq, above.kq),
            ] {
                assert!(rel(a, b) < 1e-11, "split {split}: {a} vs {b}");
            }
        }
        // q/p = 0.1 and q = 0.02(1 − p) inside the closed-form regime
        let p = 0.8;
        for q in [0.1 * p, 0.02 * (1.0 - p)] {
            let lo = kernel(p, q * (1.0 - 1e-12));
            let hi = kernel(p, q * (1.0 + 1e-12));
            for (a, b) in [(lo.k, hi.k), (lo.kp, hi.kp), (lo.kq, hi.kq)] {
                assert!(rel(a, b) < 1e-10, "q {q}: {a} vs {b}");
            }
        }
        let s = kernel1(y0 * (1.0 - 1e-13));
        let c = kernel1(y0 * (1.0 + 1e-13));
        for (a, b) in [(s.a, c.a), (s.a1, c.a1), (s.a2, c.a2)] {
            assert!(rel(a, b) < 1e-11);
        }
    }

    #[test]
    fn near_contact_closed_forms_match_quadrature() {
        let g = geo();
        for ch in Channel::ALL {
            let l = g.limits(ch);
            let gs = grad_scale(&l, DN);
            // angle at which the outer edge touches (single axis)
            let wfar = if l.w1.abs() > l.w2.abs() { l.w1 } else { l.w2 };
            let th_c = (DN / wfar).atan(); // D_n − w_far·tanθ = 0
            for f in [0.9, 0.95, 0.99] {
                for tx in [0.0, 1e-9, 1e-4, 2e-3, -5e-3] {
                    let ty = f * th_c;
                    let d = capacitance_dual(&l, DN, 1.0, tx, ty);
                    if d.c.is_nan() {
                        continue;
                    }
                    let r = capacitance_quadrature(&l, DN, 1.0, tx, ty);
                    assert!(rel(d.c, r.c) < 1e-11, "{} ({tx},{ty}) C", ch.name());
                    assert!(
                        rel_d(d.dc_dthy, r.dc_dthy, gs) < 1e-9,
                        "{} ({tx},{ty}) dy",
                        ch.name()
                    );
                    assert!(
                        rel_d(d.dc_dthx, r.dc_dthx, gs) < 1e-9,
                        "{} ({tx},{ty}) dx",
                        ch.name()
                    );
                }
            }
        }
    }

    #[test]
    fn contact_and_bad_input_give_nan() {
        let l = geo().limits(Channel::Ch2A);
        let th_c = (DN / l.w2).atan();
        assert!(capacitance_dual(&l, DN, 1.0, 0.0, th_c * 1.0001).c.is_nan());
        assert!(capacitance_single(&l, DN, 1.0, th_c * 1.0001).0.is_nan());
        assert!(capacitance_single(&l, DN, 1.0, th_c * 0.999).0.is_finite());
        assert!(capacitance_dual(&l, -DN, 1.0, 0.0, 0.0).c.is_nan());
        assert!(capacitance_dual(&l, DN, 1.0, f64::NAN, 0.0)
            .dc_dthy
            .is_nan());
        assert!(capacitance_single(&l, DN, 1.0, f64::NAN).1.is_nan());
        assert!(capacitance_quadrature(&l, DN, 1.0, 0.0, th_c * 1.0001)
            .c
            .is_nan());
        // off-axis tilt shrinks the contact angle: |P| + |Q| < 1 is the exact criterion
        let tx = 0.004;
        for tyf in [0.95, 0.96, 0.97, 0.98] {
            let ty = th_c * tyf;
            let d = capacitance_dual(&l, DN, 1.0, tx, ty);
            let min_gap = (DN - l.w2 * ty.tan() + l.w3 * tx.tan())
                .min(DN - l.w2 * ty.tan() + l.w4 * tx.tan());
            assert_eq!(
                d.c.is_nan(),
                min_gap <= 0.0,
                "θY = {tyf}·θc: min gap {min_gap:e}"
            );
        }
    }

    #[test]
    fn off_axis_rejection_metric() {
        let s = [1.0, -2.0, 3.0, 0.5];
        assert_eq!(off_axis_rejection(&s, &s, 0.1), 1.0);
        // y_dual = 1.01·y_single → E/RMS = 0.01 → R = 1 − 0.01/0.5 = 0.98
        let d: Vec<f64> = s.iter().map(|v| 1.01 * v).collect();
        assert!((off_axis_rejection(&s, &d, 0.5) - 0.98).abs() < 1e-14);
        assert!(off_axis_rejection(&[], &[], 0.1).is_nan());
        assert!(off_axis_rejection(&[0.0, 0.0], &[1.0, 1.0], 0.1).is_nan());
    }

    /// One period of the SPEC §4.5 experiment; returns R_off as a fraction.
    fn r_off(l: &Limits, ratio: f64, phase: f64) -> f64 {
        const N: usize = 4000;
        let amp = 0.003;
        let w = 2.0 * PI * 1700.0;
        let mut ys = vec![0.0; N];
        let mut yd = vec![0.0; N];
        for i in 0..N {
            let t = i as f64 / (N as f64 * 1700.0);
            let (thy, wy) = (amp * (w * t).sin(), amp * w * (w * t).cos());
            let (thx, wx) = (
                ratio * amp * (w * t + phase).sin(),
                ratio * amp * w * (w * t + phase).cos(),
            );
            let d = capacitance_dual(l, DN, 1.0, thx, thy);
            let (_, dcs) = capacitance_single(l, DN, 1.0, thy);
            yd[i] = ETA * (d.dc_dthx * wx + d.dc_dthy * wy);
            ys[i] = ETA * dcs * wy;
        }
        off_axis_rejection(&ys, &yd, ratio)
    }

    #[test]
    fn off_axis_rejection_reproduces_spec_4_5() {
        let g = geo();
        let phases = [
            (0.0, "0"),
            (PI / 4.0, "π/4"),
            (PI / 2.0, "π/2"),
            (3.0 * PI / 4.0, "3π/4"),
        ];
        let ratios = [0.01, 0.10, 0.50];
        eprintln!("R_off [%], θY = 3 mrad·sin(2π·1700t), θX = ratio·3 mrad·sin(2π·1700t + φ), D_n = 19.2 µm");
        for &(ph, name) in &phases {
            for ch in Channel::ALL {
                let l = g.limits(ch);
                let r: Vec<f64> = ratios.iter().map(|&k| 100.0 * r_off(&l, k, ph)).collect();
                eprintln!(
                    "  φ = {name:>4}  {}:  1 %: {:.4}   10 %: {:.4}   50 %: {:.4}",
                    ch.name(),
                    r[0],
                    r[1],
                    r[2]
                );
                if matches!(ch, Channel::Ch1A | Channel::Ch2A) {
                    assert!(
                        (r[1] - 99.98).abs() <= 0.03,
                        "{} φ={name} 10 %: {}",
                        ch.name(),
                        r[1]
                    );
                    assert!(
                        (r[2] - 99.90).abs() <= 0.03,
                        "{} φ={name} 50 %: {}",
                        ch.name(),
                        r[2]
                    );
                    assert!(r[0] > r[1] && r[1] > r[2]);
                } else {
                    // inner channels reject less (SPEC §4.5: ≈ 99.97 % / 99.82 % at 10/50 %)
                    let lo = g.limits(Channel::Ch1A);
                    assert!(r[2] < 100.0 * r_off(&lo, 0.5, ph));
                }
            }
        }
        // mirror channels give identical numbers
        for &(ph, _) in &phases {
            let a = r_off(&g.limits(Channel::Ch1A), 0.1, ph);
            let b = r_off(&g.limits(Channel::Ch2A), 0.1, ph);
            assert!((a - b).abs() < 1e-9);
        }
        // readout amplitude for the record
        let l = g.limits(Channel::Ch1A);
        let (_, dc) = capacitance_single(&l, DN, 1.0, 0.0);
        eprintln!(
            "  (|y| peak at θ≈0 on 1A: η·C′·ω = {:.3e} V with C′ = {:.4e} F/rad, ω = {:.2} rad/s)",
            (ETA * dc * 0.003 * 2.0 * PI * 1700.0).abs(),
            dc,
            0.003 * 2.0 * PI * 1700.0
        );
    }

    #[test]
    fn cut_off_in_angle_terms() {
        // where y = (|P|+|Q|)² = 1/2 falls for the default geometry (single axis), vs contact
        let g = geo();
        for ch in [Channel::Ch1A, Channel::Ch2B] {
            let l = g.limits(ch);
            let (dx, xc) = (l.w2 - l.w1, 0.5 * (l.w1 + l.w2));
            // P = a·Δx/(2(D_n − a x_c)) = ±1/√2 with a of the sign of x_c (closing the gap)
            let pc = SERIES_Y_MAX.sqrt();
            let a = xc.signum() * 2.0 * pc * DN / (dx + 2.0 * pc * xc.abs());
            let contact = DN / (xc + 0.5 * dx * xc.signum());
            let (th, thc) = (a.atan(), contact.atan());
            let dcn = DN - a * xc;
            assert!(((a * dx / (2.0 * dcn)).abs() - pc).abs() < 1e-12);
            eprintln!(
                "{}: series/closed cut-off at |θY| = {:.3} mrad, contact at {:.3} mrad ({:.1} %)",
                ch.name(),
                th.abs() * 1e3,
                thc.abs() * 1e3,
                100.0 * th / thc
            );
            assert!(th.abs() > 0.006);
        }
    }

    // ---- SingleAxisBank ----------------------------------------------------------------------

    /// Scale of C″: ε0·εr·A·w_max²/D_n³ (|C″| at θ = 0 is 2·ε0εr·A·(x_c² + Δx²/12)/D_n³).
    fn grad2_scale(lim: &Limits, d_n: f64) -> f64 {
        let wmax = lim.w1.abs().max(lim.w2.abs());
        EPS0 * lim.area().abs() * wmax * wmax / (d_n * d_n * d_n)
    }

    fn bank_of(g: &Geometry, use_ch: [bool; 4], d_n: [f64; 4]) -> SingleAxisBank {
        let mut chs = [None; 4];
        for (i, ch) in Channel::ALL.into_iter().enumerate() {
            if use_ch[i] {
                chs[i] = Some((g.limits(ch), d_n[i]));
            }
        }
        SingleAxisBank::new(chs, g.eps_r)
    }

    /// Dense grid of |θ| ≤ 6 mrad plus exact zero and tiny angles.
    fn bank_angles() -> Vec<f64> {
        let mut v: Vec<f64> = ANGLES.to_vec();
        v.extend([
            f64::MIN_POSITIVE,
            -5e-324,
            1e-300,
            1e-15,
            -2e-13,
            6e-3,
            -6e-3,
        ]);
        let n = 1200;
        for i in 0..=n {
            v.push(-6e-3 + 12e-3 * i as f64 / n as f64);
        }
        v
    }

    #[test]
    fn bank_matches_capacitance_single_d2() {
        let mut worst = (0.0f64, 0.0f64, 0.0f64);
        for eps_r in [1.0, 1.0006] {
            let g = Geometry { eps_r, ..geo() };
            for d_n in [[DN; 4], [19.2e-6, 18.7e-6, 19.9e-6, 19.4e-6]] {
                let bank = bank_of(&g, [true; 4], d_n);
                assert_eq!(bank.n_channels(), 4);
                for th in bank_angles() {
                    // every angle of the box runs the fixed-degree series on every channel
                    assert_eq!(bank.eval_lanes::<4>(th).1, 0b1111, "θ = {th:e}");
                    let out = bank.eval(th);
                    for (i, ch) in Channel::ALL.into_iter().enumerate() {
                        let l = g.limits(ch);
                        let (c, d1, d2) = capacitance_single_d2(&l, d_n[i], eps_r, th);
                        let (bc, b1, b2) = out[i];
                        let ec = rel(bc, c);
                        let e1 = rel_d(b1, d1, grad_scale(&l, d_n[i]));
                        let e2 = rel_d(b2, d2, grad2_scale(&l, d_n[i]));
                        assert!(
                            ec <= 1e-13 && e1 <= 1e-12 && e2 <= 1e-12,
                            "{} θ = {th:e}: C {ec:e}, C′ {e1:e}, C″ {e2:e}",
                            ch.name()
                        );
                        // plain relative too (C′ is O(1)·G at every angle here, C″ likewise)
                        assert!(rel(b1, d1) <= 1e-12 && rel(b2, d2) <= 1e-12);
                        worst = (worst.0.max(ec), worst.1.max(e1), worst.2.max(e2));
                    }
                }
            }
        }
        eprintln!(
            "SingleAxisBank vs capacitance_single_d2, |θ| ≤ 6 mrad: C {:.2e}, C′ {:.2e}, C″ {:.2e}",
            worst.0, worst.1, worst.2
        );
    }

    #[test]
    fn bank_falls_back_outside_the_series_region() {
        let g = geo();
        let bank = bank_of(&g, [true; 4], [DN; 4]);
        let mut n_fallback = 0;
        let mut th = -0.0145;
        while th <= 0.0145 {
            let out = bank.eval(th);
            let mask = bank.eval_lanes::<4>(th).1;
            for (i, ch) in Channel::ALL.into_iter().enumerate() {
                let l = g.limits(ch);
                let r = capacitance_single_d2(&l, DN, 1.0, th);
                let b = out[i];
                if mask & (1 << i) == 0 {
                    n_fallback += 1;
                    // the fallback *is* capacitance_single_d2 (NaN beyond contact included)
                    assert!(
                        (b.0 == r.0 || (b.0.is_nan() && r.0.is_nan()))
                            && (b.1 == r.1 || (b.1.is_nan() && r.1.is_nan()))
                            && (b.2 == r.2 || (b.2.is_nan() && r.2.is_nan())),
                        "{} θ = {th}",
                        ch.name()
                    );
                } else {
                    assert!(
                        rel(b.0, r.0) < 1e-13 && rel(b.1, r.1) < 1e-12 && rel(b.2, r.2) < 1e-12
                    );
                }
            }
            th += 1.3e-5;
        }
        assert!(n_fallback > 100);
        // beyond contact, non-finite input
        let th_c = (DN / g.limits(Channel::Ch2A).w2).atan();
        let o = bank.eval(th_c * 1.0001);
        assert!(o[2].0.is_nan() && o[2].1.is_nan() && o[2].2.is_nan());
        assert!(o[0].1.is_finite()); // 1A opens its gap at positive θ
        for t in [f64::NAN, f64::INFINITY, -f64::INFINITY] {
            assert!(bank
                .eval(t)
                .iter()
                .all(|v| v.0.is_nan() && v.1.is_nan() && v.2.is_nan()));
        }
        let bad = bank_of(&g, [true; 4], [DN, f64::NAN, DN, f64::INFINITY]);
        let o = bad.eval(1e-3);
        assert!(o[1].1.is_nan() && o[3].1.is_nan() && o[0].1.is_finite() && o[2].1.is_finite());
        let bad_eps = SingleAxisBank::new(
            [Some((g.limits(Channel::Ch1A), DN)), None, None, None],
            f64::NAN,
        );
        assert!(bad_eps.eval(1e-3)[0].0.is_nan());
    }

    #[test]
    fn bank_subsets_are_packed_and_give_the_same_values() {
        let g = geo();
        let d_n = [19.2e-6, 18.7e-6, 19.9e-6, 19.4e-6];
        let full = bank_of(&g, [true; 4], d_n);
        for mask in 0u32..16 {
            let use_ch = [mask & 1 != 0, mask & 2 != 0, mask & 4 != 0, mask & 8 != 0];
            let b = bank_of(&g, use_ch, d_n);
            assert_eq!(b.n_channels(), mask.count_ones() as usize);
            for th in [0.0, 1e-9, -2e-3, 5.5e-3, 0.0125, 0.02] {
                let (o, f) = (b.eval(th), full.eval(th));
                for i in 0..4 {
                    if use_ch[i] {
                        // bit-identical: same arithmetic per lane whatever the lane count
                        assert_eq!(o[i].0.to_bits(), f[i].0.to_bits());
                        assert_eq!(o[i].1.to_bits(), f[i].1.to_bits());
                        assert_eq!(o[i].2.to_bits(), f[i].2.to_bits());
                    } else {
                        assert!(o[i].0.is_nan() && o[i].1.is_nan() && o[i].2.is_nan());
                    }
                }
            }
        }
    }

    #[test]
    fn bank_matches_quadrature() {
        let g = geo();
        let bank = bank_of(&g, [true; 4], [DN; 4]);
        let mut worst = (0.0f64, 0.0f64, 0.0f64);
        for ty in [
            0.0, 1e-9, -3e-12, 1e-4, -1e-3, 2e-3, -4.5e-3, 6e-3, -6e-3, 0.0132,
        ] {
            let out = bank.eval(ty);
            let a = f64::tan(ty);
            let sa = 1.0 + a * a;
            for (i, ch) in Channel::ALL.into_iter().enumerate() {
                let l = g.limits(ch);
                let r = capacitance_quadrature(&l, DN, 1.0, 0.0, ty);
                let i2 = quad2(
                    &|x, _y| {
                        let d = DN - x * a;
                        x * x / (d * d * d)
                    },
                    &l,
                    1e-14,
                );
                let i1 = quad2(
                    &|x, _y| {
                        let d = DN - x * a;
                        x / (d * d)
                    },
                    &l,
                    1e-14,
                );
                let r2 = EPS0 * (sa * sa * 2.0 * i2 + 2.0 * a * sa * i1);
                let (ec, e1, e2) = (
                    rel(out[i].0, r.c),
                    rel_d(out[i].1, r.dc_dthy, grad_scale(&l, DN)),
                    rel_d(out[i].2, r2, grad2_scale(&l, DN)),
                );
                assert!(
                    ec < 1e-13 && e1 < 1e-12 && e2 < 1e-11,
                    "{} θ = {ty}: {ec:e} {e1:e} {e2:e}",
                    ch.name()
                );
                worst = (worst.0.max(ec), worst.1.max(e1), worst.2.max(e2));
            }
        }
        eprintln!(
            "SingleAxisBank vs quadrature: C {:.2e}, C′ {:.2e}, C″ {:.2e}",
            worst.0, worst.1, worst.2
        );
    }

    #[test]
    fn tan_small_matches_libm() {
        let mut worst = 0.0f64;
        let n = 20000;
        for i in 0..=n {
            let th = -0.025 + 0.05 * i as f64 / n as f64;
            for th in [th, th * 1e-3, th * 1e-9] {
                let (a, r) = (tan_small(th), th.tan());
                let e = rel(a, r);
                worst = worst.max(e);
                assert!(
                    e <= 3.0 * f64::EPSILON,
                    "θ = {th:e}: {a:e} vs {r:e} ({e:e})"
                );
            }
        }
        assert_eq!(tan_small(0.0), 0.0);
        assert!(tan_small(f64::NAN).is_nan() && tan_small(f64::INFINITY).is_nan());
        eprintln!(
            "tan_small vs f64::tan: worst {:.2} ulp-relative",
            worst / f64::EPSILON
        );
    }

    /// The fixed degree is enough up to BANK_S_MAX: each series' tail past BANK_TERMS terms is
    /// below 2e-17 of its sum there; and the coefficients are those of kernel1's series.
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn bank_series_truncation_bound() {
        let s = BANK_S_MAX;
        let series: [&dyn Fn(usize) -> f64; 3] = [
            &|n| 1.0 / (2 * n + 1) as f64,
            &|n| (2 * (n + 1)) as f64 / (2 * n + 3) as f64,
            &|n| ((2 * n + 1) * (2 * n + 2)) as f64 / (2 * n + 3) as f64,
        ];
        let tabs = [&BANK_CA, &BANK_CA1, &BANK_CA2];
        for (c, tab) in series.iter().zip(tabs) {
            let (mut head, mut tail) = (0.0, 0.0);
            for n in 0..400 {
                let t = c(n) * s.powi(n as i32);
                if n < BANK_TERMS {
                    assert_eq!(tab[n], c(n));
                    head += t;
                } else {
                    tail += t;
                }
            }
            assert!(tail < 2e-17 * head, "tail {:e}", tail / head);
        }
        let k = kernel1(s.sqrt());
        let est = |tab: &[f64; BANK_TERMS]| {
            let s2 = s * s;
            estrin10(tab, s, s2, s2 * s2, s2 * s2 * s2 * s2)
        };
        assert!(rel(est(&BANK_CA), k.a) < 1e-15);
        assert!(rel(est(&BANK_CA1), k.a1) < 1e-15);
        assert!(rel(est(&BANK_CA2), k.a2) < 1e-15);
    }
}
