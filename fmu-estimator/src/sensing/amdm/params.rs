//! AMDM chain of case C: default component values ([`AmdmParams::default`]) and why.
//!
//! | parameter | value | reason |
//! |---|---|---|
//! | V_c0, f_c, R_f | 6 V, 500 kHz, 17.86 kΩ | SPEC §3.3, Table 5.1 |
//! | C_p | 2 pF | stray capacitance between the driven electrode and the sense node (bond pads, wiring): a few pF; it adds to b_t and to the drive feedthrough |
//! | f_hp, n_hp | 200 kHz, 6 | keeps f_c ± f_dr = 469/531 kHz flat (|H| ≥ 0.99998, τ_g = 0.53 µs) and rejects f_dr by 97 dB, 2·f_dr by 61 dB, 3·f_dr by 40 dB; an order-4 filter gives only 40 dB at 2·f_dr |
//! | f_lp, n_lp | 40 kHz, 6 | "just above f_dr" (1.29·f_dr): |L(f_dr)| = 0.9765, |L(2f_dr)| = 0.0705 so the 2ω_d term of Eq. 102 is 0.36 % of the signal line (order 4: 0.9 %), and the carrier is rejected by 128 dB; order 8 would halve the 2ω_d term again for +5 µs delay |
//! | a_d, b_d | 0.5, 0.1077 1/V | square-law detector V_o3 = a_d·V_o2 + b_d·V_o2² (Eq. 100). The carrier at V_o2 is A·b_t ≈ 5.05 V (A = R_f·V_c0·ω_c = 0.337 V/pF, b_t = 15 pF), so the square term yields b_d·(A·b_t)²/2 ≈ 1.4 V of envelope; a_d only passes the carrier (removed by the low-pass) and the drive leak; b_d sets the gain |
//! | lp_gain | −2 | inverting output stage of gain 2 (the sign gives a_cir < 0) |
//! | v_offset | 4.548 V | output level shift, makes b_cir = 6.3945 V (previous section) |
//! | f_internal | 20 MHz | SPEC §3.3 |
//!
//! With these, for C_s ∈ [10, 16] pF at f_dr = 31.1 kHz (θ = 0.06 rad at 15.55 kHz on the
//! quadratic profile of the tests), the lumped model gives a_cir = −0.3575 V/pF,
//! b_cir = 6.3947 V (the offset-free chain alone: b_cir = 1.847 V), τ = 17.58 µs; see the tests
//! for the simulated (fitted) values.

use serde::{Deserialize, Serialize};

use crate::sensing::filters::Sos;

/// Parameters of the AMDM chain (SPEC §3.3). SI units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AmdmParams {
    /// Carrier amplitude V_c0 \[V\] (Eq. 96; 6 V, SPEC §6.1).
    pub v_c0: f64,
    /// Carrier frequency f_c \[Hz\] (500 kHz).
    pub f_c: f64,
    /// Transimpedance feedback resistance R_f \[Ω\] (17.86 kΩ; Eq. 92).
    pub r_f: f64,
    /// Parasitic capacitance C_p in parallel with C_s \[F\] (Eq. 89, 92).
    pub c_p: f64,
    /// Linear coefficient of the square-law detector a_d \[V/V\] (Eq. 100).
    pub a_d: f64,
    /// Quadratic coefficient of the square-law detector b_d \[1/V\] (Eq. 100).
    pub b_d: f64,
    /// High-pass (Butterworth) cut-off \[Hz\].
    pub f_hp: f64,
    /// High-pass order (1..=8).
    pub n_hp: usize,
    /// Low-pass (Butterworth) cut-off \[Hz\].
    pub f_lp: f64,
    /// Low-pass order (1..=8).
    pub n_lp: usize,
    /// Bypass the high-pass (V_o2 = V_o1), to show the drive feedthrough it removes.
    pub hp_bypass: bool,
    /// Gain of the output stage after the low-pass \[V/V\]; negative = inverting.
    pub lp_gain: f64,
    /// Output offset (level shift) of the output stage \[V\]; see the module doc for why the
    /// published a_cir, b_cir need it.
    pub v_offset: f64,
    /// Internal integration rate \[Hz\] (≥ 20 MHz recommended; must exceed 4·f_c).
    pub f_internal: f64,
    /// Order of the input extrapolation inside a step: 1 the SPEC §3.3 form
    /// θ(τ) = θ_k + ω_k·(τ − t_k), V_dr(τ) = v_k + dv_k·(τ − t_k); 2 adds the second-order term
    /// with θ̈ and V̈_dr from the backward differences of the ω and dV_dr/dt inputs (see
    /// [`AmdmChain::advance`](super::AmdmChain::advance)).
    #[serde(default = "one")]
    pub input_order: usize,
}

fn one() -> usize {
    1
}

impl Default for AmdmParams {
    /// The component values of the module doc's table.
    fn default() -> Self {
        AmdmParams {
            v_c0: 6.0,
            f_c: 500e3,
            r_f: 17.86e3,
            c_p: 2e-12,
            a_d: 0.5,
            b_d: 0.1077,
            f_hp: 200e3,
            n_hp: 6,
            f_lp: 40e3,
            n_lp: 6,
            hp_bypass: false,
            lp_gain: -2.0,
            v_offset: 4.548,
            f_internal: 20e6,
            input_order: 1,
        }
    }
}

impl AmdmParams {
    /// Checks the parameters: all finite; f_internal > 0; 0 < f_c < f_internal/4 (the square
    /// law's 2·f_c must stay below Nyquist); f_hp < f_c (unless bypassed) and f_lp < f_c; both
    /// filters designable (cut-offs below f_internal/2, orders 1..=8).
    pub fn validate(&self) -> Result<(), String> {
        let named = [
            ("V_c0", self.v_c0),
            ("f_c", self.f_c),
            ("R_f", self.r_f),
            ("C_p", self.c_p),
            ("a_d", self.a_d),
            ("b_d", self.b_d),
            ("f_hp", self.f_hp),
            ("f_lp", self.f_lp),
            ("lp_gain", self.lp_gain),
            ("v_offset", self.v_offset),
            ("f_internal", self.f_internal),
        ];
        for (name, v) in named {
            if !v.is_finite() {
                return Err(format!("AMDM parameter {name} must be finite, got {v}"));
            }
        }
        if !(1..=2).contains(&self.input_order) {
            return Err(format!(
                "input_order must be 1 (first-order extrapolation) or 2 (second order), got {}",
                self.input_order
            ));
        }
        if self.f_internal <= 0.0 {
            return Err(format!("f_internal must be positive, got {}", self.f_internal));
        }
        if self.f_c <= 0.0 || 4.0 * self.f_c >= self.f_internal {
            return Err(format!(
                "carrier f_c = {} Hz must be positive and below f_internal/4 = {} Hz (the square law doubles it; 2·f_c must stay below the Nyquist frequency)",
                self.f_c,
                0.25 * self.f_internal
            ));
        }
        if !self.hp_bypass && self.f_hp >= self.f_c {
            return Err(format!(
                "high-pass cut-off f_hp = {} Hz must lie below the carrier f_c = {} Hz",
                self.f_hp, self.f_c
            ));
        }
        if self.f_lp >= self.f_c {
            return Err(format!(
                "low-pass cut-off f_lp = {} Hz must lie below the carrier f_c = {} Hz",
                self.f_lp, self.f_c
            ));
        }
        design_filters(self).map(|_| ())
    }
}

/// High-pass (identity when bypassed) and low-pass of the chain at f_internal.
pub(super) fn design_filters(p: &AmdmParams) -> Result<(Sos, Sos), String> {
    let hp = if p.hp_bypass {
        Sos::identity()
    } else {
        Sos::butterworth_highpass(p.n_hp, p.f_hp, p.f_internal).map_err(|e| format!("AMDM high-pass: {e}"))?
    };
    let lp = Sos::butterworth_lowpass(p.n_lp, p.f_lp, p.f_internal).map_err(|e| format!("AMDM low-pass: {e}"))?;
    Ok((hp, lp))
}
