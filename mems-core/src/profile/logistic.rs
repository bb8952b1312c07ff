//! The logistic-gain comb model (dissertation Eq. 74–75, written about θ_th as SPEC §5.2 says —
//! the dump's Eq. 74 is centred at 0 because it is stated in the threshold frame):
//!
//! ```text
//! ĥ_cap(θ) = N_g·(1/(1 + e^{−N_θ·(θ − θ_th)}) − ½) = ½·N_g·tanh(N_θ·(θ − θ_th)/2)      (74)
//! ```
//!
//! N_g [V·s/rad] is the gain normalisation (ĥ saturates at ±N_g/2), N_θ [1/rad] the angle
//! normalisation (the slope at θ_th is dĥ/dθ = N_g·N_θ/4). **N_θ here is an absolute slope
//! parameter in 1/rad.** The dissertation sweeps "N_θ from 0.2 to 5" around the identified
//! baseline (Fig. 4.6b, 4.7) without stating the baseline's value or unit; this module reads
//! those numbers as *multipliers* of a baseline N0 and leaves N0 to the caller (the tests use
//! N0 = 200 /rad, a logistic core of width ≈ 4/N0 = 20 mrad, i.e. the gain saturates a few
//! θ_th away from the threshold, as in Fig. 4.7).
//!
//! The capacitance is the integral of the gain (Eq. 75), fixed by C_s(θ_th) = C0 + Cb (SPEC):
//!
//! ```text
//! C_s(θ) = C0 + Cb − 1/(R_s·V_bias) · ∫_{θ_th}^{θ} ĥ_cap(s) ds                          (75)
//! ```
//!
//! With x = θ − θ_th and u = N_θ·x, the softplus primitive ∫(σ(N s) − ½) ds =
//! (ln(1 + e^{N x}) − ln 2)/N − x/2 collapses to
//!
//! ```text
//! ∫_0^x ĥ_cap = N_g·ln cosh(N_θ·x/2) / N_θ        (ln(1+eᵘ) − ln 2 − u/2 = ln cosh(u/2))
//! ```
//!
//! which is ≥ 0 on both sides of θ_th (for N_g·N_θ > 0), so C_s(θ_th) = C0 + Cb is the
//! maximum, and dC_s/dθ = −ĥ_cap/(R_s·V_bias), hence the readout h_cap = −R_s·V_bias·dC_s/dθ is
//! ĥ_cap exactly. Note that the logistic capacitance is not bounded: beyond the core
//! (|x| ≫ 1/N_θ) it falls linearly, C_s ≈ C0 + Cb − N_g·(|x|/2 − ln 2/N_θ)/(R_s·V_bias); it is a
//! local model of the threshold region, as in the dissertation.
//!
//! **Numerics of ln cosh v** ([`ln_cosh`]): a Taylor series
//! v²/2 − v⁴/12 + v⁶/45 − 17v⁸/2520 + 31v¹⁰/14175 for |v| < 0.05 (truncation < 2e-16
//! relative), ½·ln1p(sinh²v) for 0.05 ≤ |v| < 20 (no cancellation: every step is relatively
//! accurate), and |v| − ln 2 + ln1p(e^{−2|v|}) beyond (no overflow). The integral itself is
//! formed as N_g·(x/2)·(ln cosh v)/v so that neither a tiny nor a huge N_θ under- or overflows.
//! The gain uses tanh, its slope sech² = 4e^{−2|v|}/(1 + e^{−2|v|})². All values stay finite for
//! |N_θ·x| far beyond 1e4.

use std::f64::consts::LN_2;

/// ln cosh v for any finite v, accurate to a few ulp relative (module doc); even in v.
pub fn ln_cosh(v: f64) -> f64 {
    let a = v.abs();
    if a < 0.05 {
        let u = a * a;
        u * (0.5 + u * (-1.0 / 12.0 + u * (1.0 / 45.0 + u * (-17.0 / 2520.0 + u * (31.0 / 14175.0)))))
    } else if a < 20.0 {
        let s = a.sinh();
        0.5 * (s * s).ln_1p()
    } else {
        a - LN_2 + (-2.0 * a).exp().ln_1p()
    }
}

/// (ln cosh v)/v, odd in v, 0 at v = 0; no underflow for tiny |v|.
fn ln_cosh_over(v: f64) -> f64 {
    let a = v.abs();
    if a < 0.05 {
        let u = a * a;
        v * (0.5 + u * (-1.0 / 12.0 + u * (1.0 / 45.0 + u * (-17.0 / 2520.0 + u * (31.0 / 14175.0)))))
    } else {
        ln_cosh(v) / v
    }
}

/// The logistic sensor gain of Eq. 74 at x = θ − θ_th: ĥ = N_g·(1/(1+e^{−N_θ·x}) − ½)
/// = ½·N_g·tanh(N_θ·x/2) \[V·s/rad\].
pub fn logistic_gain(n_g: f64, n_theta: f64, x: f64) -> f64 {
    0.5 * n_g * (0.5 * n_theta * x).tanh()
}

/// dĥ/dθ of Eq. 74 at x = θ − θ_th: N_g·N_θ·σ·(1 − σ) = ¼·N_g·N_θ·sech²(N_θ·x/2).
pub fn logistic_gain_slope(n_g: f64, n_theta: f64, x: f64) -> f64 {
    let e = (-(n_theta * x).abs()).exp();
    n_g * n_theta * e / ((1.0 + e) * (1.0 + e))
}

/// ∫_0^x ĥ(s) ds of Eq. 74–75 in closed form: N_g·ln cosh(N_θ·x/2)/N_θ \[V·s\]
/// (= N_g·(x/2)·(ln cosh v)/v with v = N_θ·x/2; 0 for N_θ = 0, the limit).
pub fn logistic_gain_integral(n_g: f64, n_theta: f64, x: f64) -> f64 {
    n_g * 0.5 * x * ln_cosh_over(0.5 * n_theta * x)
}
