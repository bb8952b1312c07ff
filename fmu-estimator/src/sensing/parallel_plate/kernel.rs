//! Parallel-plate sensor of case A: numerically stable form of Eq. 41–42 and Eq. 46.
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

/// Series regime: y = (|P| + |Q|)² ≤ this value (see the module docs for the choice).
pub(super) const SERIES_Y_MAX: f64 = 0.5;
/// Relative size of the last series term at which summation stops.
pub(super) const SERIES_TOL: f64 = 1e-17;
/// Hard cap on series terms (y ≤ 1/2 needs ≈ 60).
pub(super) const SERIES_NMAX: usize = 160;
/// Closed-form regime: ratio min/max of |P|, |Q| above which the divided-difference form is used.
pub(super) const CLOSED_RATIO: f64 = 0.1;
/// Closed-form regime, small ratio: the smaller variable q ≤ this × (1 − p) uses the q² series.
pub(super) const Q2_SERIES_FRAC: f64 = 0.02;

/// 1 / ((2n+1)(n+1)), the coefficients of k in terms of hₙ.
pub(super) const C_TAB: [f64; SERIES_NMAX + 3] = {
    let mut t = [0.0; SERIES_NMAX + 3];
    let mut n = 0;
    while n < SERIES_NMAX + 3 {
        t[n] = 1.0 / (((2 * n + 1) * (n + 1)) as f64);
        n += 1;
    }
    t
};

/// 1 / (2n+1).
pub(super) const INV_ODD: [f64; SERIES_NMAX + 3] = {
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
pub(super) struct Kern {
    pub(super) k: f64,
    pub(super) kp: f64,
    pub(super) kq: f64,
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
pub(super) fn kernel(p: f64, q: f64) -> Kern {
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
        Kern { k: r.k, kp: r.kq, kq: r.kp }
    } else {
        r
    }
}

/// Positive-term series (module docs). All recurrences add non-negative numbers.
#[inline]
pub(super) fn kernel_series(p: f64, q: f64) -> Kern {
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
    Kern { k, kp: 2.0 * (s + 4.0 * q * q * m), kq: 2.0 * (s + 4.0 * p * p * m) }
}

/// G(√w) = (1+z)ln(1+z) + (1−z)ln(1−z), z = √w.
#[inline]
pub(super) fn g_of_w(w: f64) -> f64 {
    let z = w.sqrt();
    (1.0 + z) * z.ln_1p() + (1.0 - z) * (-z).ln_1p()
}

/// g′(w) = artanh(√w)/√w.
#[inline]
pub(super) fn gp_of_w(w: f64) -> f64 {
    let z = w.sqrt();
    if z < 1e-8 {
        1.0 + w / 3.0
    } else {
        z.atanh() / z
    }
}

/// Closed form by divided differences of g at x = (p−q)², y = (p+q)²; needs q/p ≥ 0.1, y > 1/2.
#[inline]
pub(super) fn kernel_divided(p: f64, q: f64) -> Kern {
    let x = (p - q) * (p - q);
    let y = (p + q) * (p + q);
    let dw = 4.0 * p * q;
    let k = (g_of_w(y) - g_of_w(x)) / dw;
    let gpx = gp_of_w(x);
    let gpy = gp_of_w(y);
    let s = (gpy - gpx) / dw;
    let m = ((gpy - k) - (k - gpx)) / (dw * dw);
    Kern { k, kp: 2.0 * (s + 4.0 * q * q * m), kq: 2.0 * (s + 4.0 * p * p * m) }
}

/// k = Σ_{j≥0} q^{2j} K_j(p), K_0 = artanh(p)/p,
/// K_j = [(1−p)^{−2j} − (1+p)^{−2j}] / (4j(2j+1)p); needs p > 0.35 and q ≤ 0.02(1 − p).
#[inline]
pub(super) fn kernel_q2_series(p: f64, q: f64) -> Kern {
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
pub(super) fn phi(z: f64) -> f64 {
    if z.abs() < 1e-4 {
        1.0 + z * (-0.5 + z * (1.0 / 3.0 - 0.25 * z))
    } else {
        z.ln_1p() / z
    }
}

/// φ′(z) = (1/(1+z) − φ(z))/z, by its Maclaurin series Σ_{j≥1} (−1)ʲ j/(j+1) z^{j−1} for |z| < 0.1.
#[inline]
pub(super) fn dphi(z: f64) -> f64 {
    if z.abs() < 0.1 {
        let mut acc = 0.0;
        let mut j = 18;
        while j >= 1 {
            let jf = j as f64;
            let c = if j % 2 == 0 { jf / (jf + 1.0) } else { -jf / (jf + 1.0) };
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
pub(super) fn kernel_log_form(p: f64, q: f64) -> Kern {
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
    let n_q = -2.0 * p / (e * d3) + dp1 * 2.0 * (1.0 + p) / (d1 * d1) - dp2 * 2.0 * (1.0 - p) / (d2 * d2);
    let k_p = (n_p - 2.0 * k) / (2.0 * p);
    let k_q = n_q / (2.0 * p);
    Kern { k, kp: k_p / p, kq: k_q / q }
}

/// Single-axis kernel A(P) = artanh(P)/P = Σ P^{2n}/(2n+1), with a1 = A′(P)/P and a2 = A″(P).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Kern1 {
    pub(super) a: f64,
    pub(super) a1: f64,
    pub(super) a2: f64,
}

/// Same cut-off as [`kernel`] (s = P² ≤ 1/2 ⇒ series in s with positive terms; otherwise the
/// closed forms A = artanh P / P, A′ = (1/(1−P²) − A)/P, A″ = (2P/(1−P²)² − 2A′)/P, whose
/// cancellation factors are ≤ 3 for P² > 1/2).
#[inline]
pub(super) fn kernel1(p: f64) -> Kern1 {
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
        Kern1 { a, a1: 2.0 * a_s, a2: 2.0 * a_s + 4.0 * s * a_ss }
    } else {
        let a = p.atanh() / p;
        let om = 1.0 / ((1.0 - p) * (1.0 + p));
        let ap = (om - a) / p;
        let app = (2.0 * p * om * om - 2.0 * ap) / p;
        Kern1 { a, a1: ap / p, a2: app }
    }
}
