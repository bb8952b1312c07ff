//! AMDM chain of case C: lumped model (Eq. 85–104) — [`lumped_model`], [`lumped_gain`].
//!
//! The dissertation assumes C_s quadratic in θ (Eq. 85) and θ sinusoidal at ω_dr/2 (Eq. 86),
//! so that C_s is a sinusoid at ω_dr (Eq. 88):
//!
//! ```text
//! C_s(t) = C̄ + α·cos(ω_d·t),  C_t = C_s + C_p,  b_t = C̄ + C_p      (88)–(90), ω_d = ω_dr
//! ```
//!
//! (C̄, α the mid-value and half-range of C_s). Of the six terms of V_o1 (Eq. 97–98), V1, V3, V5
//! (the drive band: f_dr, 2·f_dr) are removed by the high-pass; V2 + V4 + V6 are exactly the
//! carrier term R_f·d[V_c0·sin(ω_c t)·C_t]/dt. Writing it as Re{A·Z(t)·e^{jω_c t}} with
//!
//! ```text
//! A = R_f·V_c0·ω_c,    r = ω_d/ω_c,
//! Z = b_t + (α/2)·[(1 + r)·e^{jω_d t} + (1 − r)·e^{−jω_d t}]
//! ```
//!
//! keeps V2 (the dissertation drops it, Eq. 99: it is the (1 ± r) weighting of the sidebands).
//! After the high-pass, with H_c = H_HP(f_c), H_± = H_HP(f_c ± f_dr), the envelope is
//! Z_H = b_t·H_c + (α/2)·[(1 + r)·H_+·e^{jω_d t} + (1 − r)·H_−·e^{−jω_d t}]. The square law
//! (Eq. 100–102) gives b_d·V_o2² = (b_d·A²/2)·|Z_H|² + (terms at 2ω_c), and a_d·V_o2 sits at
//! ω_c; the low-pass (DC gain L_0 = 1, L_1 = H_LP(f_dr), L_2 = H_LP(2f_dr)) keeps
//!
//! ```text
//! |Z_H|²_{low} = DC + 2·b_t·α·Re{M·e^{jω_d t}} + (α²/2)(1 − r²)·Re{H_+·H_−*·e^{2jω_d t}}
//! DC = b_t²·|H_c|² + (α²/4)·[(1 + r)²·|H_+|² + (1 − r)²·|H_−|²]
//! M  = ½·[H_c*·H_+·(1 + r) + H_c·H_−*·(1 − r)]                       (≈ e^{−jω_d·τ_g,HP(f_c)})
//! ```
//!
//! Eliminating cos(ω_d t) with C_s (Eq. 103 → 104) and dropping the 2ω_d term, with
//! k = lp_gain·b_d·A²/2:
//!
//! ```text
//! y(t) ≈ a_cir·C_s(t − τ) + b_cir                                      (104)
//! a_cir = 2·k·b_t·|M·L_1|,   b_cir = k·L_0·DC − a_cir·C̄ + v_offset,
//! τ = −(arg M + arg L_1)/ω_d       (arg L_1 the continuous low-pass phase)
//! ```
//!
//! Approximations, all explicit: (i) the drive-band leak through the high-pass is neglected
//! (it is −97 dB at f_dr with the defaults; [`AmdmChain`](super::AmdmChain) simulates it); (ii) the low-pass
//! removes the ω_c and 2ω_c bands completely (−128 dB and −168 dB with the defaults);
//! (iii) the 2ω_d term of amplitude `ripple_2f` = |k|·(α²/2)(1 − r²)|H_+ H_− L_2| is dropped —
//! it is the intrinsic error of Eq. 104 (the full square law is quadratic in C_t; the
//! linear relation exists only because the low-pass attenuates 2ω_d); (iv) C_s is a pure
//! sinusoid at ω_d (exact for Eq. 85–86; a Gaussian or truth profile adds harmonics that see
//! other filter gains — that mismatch is kept on purpose, SPEC §7). a_cir and b_cir depend on
//! the range of C_s through b_t and C̄: they are secant, not tangent, coefficients.
//!
//! τ is a *phase* delay at f_dr (the delay of the line at f_dr, which is what a least-squares
//! fit of y against C_s(θ(t − d)) finds). [`chain_delay`] is the *group* (envelope) delay
//! τ_g,HP(f_c) + τ_g,LP(f); for a Butterworth low-pass close to its cut-off the two differ by
//! several µs (22.6 µs vs 17.6 µs with the defaults), so use [`chain_phase_delay`] /
//! `LumpedModel::delay` to calibrate an estimator's `delay`.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use super::params::design_filters;
use super::AmdmParams;

/// The lumped prediction of Eq. 99–104 (module doc) for a C_s that swings sinusoidally at
/// `f_dr` over a range.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LumpedModel {
    /// a_cir \[V/F\].
    pub a_cir: f64,
    /// b_cir \[V\].
    pub b_cir: f64,
    /// Delay τ of the f_dr line \[s\]: y(t) ≈ a_cir·C_s(t − τ) + b_cir. Defined modulo 1/f_dr
    /// for a purely sinusoidal C_s; this is the continuous-phase value.
    pub delay: f64,
    /// Amplitude of the neglected 2·f_dr term \[V\] (the intrinsic error of Eq. 104).
    pub ripple_2f: f64,
    /// |M·L_1|: the filters' combined gain on the f_dr line (1 for ideal filters).
    pub line_gain: f64,
}

#[derive(Clone, Copy, Debug)]
struct Cx {
    re: f64,
    im: f64,
}

impl Cx {
    fn polar(m: f64, p: f64) -> Cx {
        Cx { re: m * p.cos(), im: m * p.sin() }
    }
    fn mul(self, o: Cx) -> Cx {
        Cx { re: self.re * o.re - self.im * o.im, im: self.re * o.im + self.im * o.re }
    }
    fn conj(self) -> Cx {
        Cx { re: self.re, im: -self.im }
    }
    fn add(self, o: Cx) -> Cx {
        Cx { re: self.re + o.re, im: self.im + o.im }
    }
    fn scale(self, s: f64) -> Cx {
        Cx { re: self.re * s, im: self.im * s }
    }
    fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
    fn arg(self) -> f64 {
        self.im.atan2(self.re)
    }
}

/// Full lumped prediction (a_cir, b_cir, delay, neglected ripple) from Eq. 99–104 with the
/// chain's actual discrete filter responses at f_c, f_c ± f_dr, 0, f_dr and 2·f_dr (module
/// doc). `c_s_range` = (min, max) of C_s \[F\] over the motion, `f_dr` the frequency of C_s(t)
/// (the drive frequency, twice the motion frequency).
pub fn lumped_model(p: &AmdmParams, c_s_range: (f64, f64), f_dr: f64) -> Result<LumpedModel, String> {
    p.validate()?;
    if !(f_dr > 0.0 && f_dr < p.f_c) {
        return Err(format!("f_dr = {f_dr} Hz must be positive and below the carrier f_c = {} Hz", p.f_c));
    }
    let (hp, lp) = design_filters(p)?;
    let fi = p.f_internal;
    let h = |f: f64| {
        let (m, ph) = hp.response(f, fi);
        Cx::polar(m, ph)
    };
    let (h_c, h_p, h_m) = (h(p.f_c), h(p.f_c + f_dr), h(p.f_c - f_dr));
    let r = f_dr / p.f_c;
    let (l0, _) = lp.response(0.0, fi);
    let (l1, phi1) = lp.response(f_dr, fi);
    let (l2, _) = lp.response(2.0 * f_dr, fi);
    let a = p.r_f * p.v_c0 * 2.0 * PI * p.f_c;
    let c_bar = 0.5 * (c_s_range.0 + c_s_range.1);
    let alpha = 0.5 * (c_s_range.1 - c_s_range.0);
    let b_t = c_bar + p.c_p;
    let m = h_c.conj().mul(h_p).scale(1.0 + r).add(h_c.mul(h_m.conj()).scale(1.0 - r)).scale(0.5);
    let k = 0.5 * p.lp_gain * p.b_d * a * a;
    let dc = b_t * b_t * h_c.abs().powi(2)
        + 0.25 * alpha * alpha * ((1.0 + r).powi(2) * h_p.abs().powi(2) + (1.0 - r).powi(2) * h_m.abs().powi(2));
    let line_gain = m.abs() * l1;
    let a_cir = 2.0 * k * b_t * line_gain;
    let b_cir = k * l0 * dc - a_cir * c_bar + p.v_offset;
    let delay = -(m.arg() + phi1) / (2.0 * PI * f_dr);
    let ripple_2f = (k * 0.5 * alpha * alpha * (1.0 - r * r) * h_p.abs() * h_m.abs() * l2).abs();
    Ok(LumpedModel { a_cir, b_cir, delay, ripple_2f, line_gain })
}

/// (a_cir \[V/F\], b_cir \[V\]) of the lumped model y = a_cir·C_s + b_cir (Eq. 104) for C_s
/// swinging over `c_s_range` at `f_dr`; see [`lumped_model`]. NaN for invalid arguments.
pub fn lumped_gain(p: &AmdmParams, c_s_range: (f64, f64), f_dr: f64) -> (f64, f64) {
    match lumped_model(p, c_s_range, f_dr) {
        Ok(m) => (m.a_cir, m.b_cir),
        Err(_) => (f64::NAN, f64::NAN),
    }
}

/// Envelope (group) delay of the chain: τ_g,HP(f_c) + τ_g,LP(f) \[s\] (0 for a bypassed
/// high-pass). Close to, but not the same as, the delay of a sinusoidal envelope line at f
/// (see [`chain_phase_delay`] and the module doc). NaN for invalid parameters.
pub fn chain_delay(p: &AmdmParams, f: f64) -> f64 {
    match p.validate().and_then(|_| design_filters(p)) {
        Ok((hp, lp)) => hp.group_delay(p.f_c, p.f_internal) + lp.group_delay(f, p.f_internal),
        Err(_) => f64::NAN,
    }
}

/// Delay of a sinusoidal envelope line at f \[s\]: the high-pass sideband delay −arg M/ω
/// plus the low-pass phase delay −arg H_LP(f)/ω, ω = 2π·f (module doc; independent of the C_s
/// range). This is what a fit of y against C_s(t − d) finds. NaN for invalid arguments.
pub fn chain_phase_delay(p: &AmdmParams, f: f64) -> f64 {
    match lumped_model(p, (10e-12, 16e-12), f) {
        Ok(m) => m.delay,
        Err(_) => f64::NAN,
    }
}
