//! Amplitude-modulation/demodulation (AMDM) sensing chain of the case-C endomicroscope scanner
//! (dissertation §5.3.3, Fig. 5.2, Eq. 85–107; SPEC §3.3, §6.1, §6.2, §7). The same comb
//! electrodes drive and sense: a 500 kHz carrier is summed onto the drive, the motion
//! modulates the carrier's amplitude through C_s(θ), and the chain
//! TIA → high-pass → square-law detector → low-pass recovers y_cap ≈ a_cir·C_s(θ) + b_cir.
//! Pure math: no FMI types, no allocation anywhere in this module's non-test code.
//!
//! # The chain, per internal sample (what [`AmdmChain::advance`] computes)
//!
//! ```text
//! V(τ)     = V_dr(τ) + V_c0·sin(ω_c·τ)                               (94), (96)
//! dV/dτ    = dV_dr/dτ + V_c0·ω_c·cos(ω_c·τ)
//! V_o1     = R_f·d[V·(C_s + C_p)]/dτ
//!          = R_f·(dV/dτ·(C_s + C_p) + V·(dC_s/dθ)·ω)                  (92), (93)
//! V_o2     = HPF(V_o1)              (or V_o1 with the high-pass bypassed)   (99)
//! V_o3     = a_d·V_o2 + b_d·V_o2²                                     (100)
//! y        = lp_gain·LPF(V_o3) + v_offset                              (103)
//! ```
//!
//! Everything is analytic — dV/dτ and dC_s/dτ = C_s'(θ)·ω come from their closed forms, nothing
//! is differentiated numerically. C_s and C_s' come from a closure, so any profile (the
//! estimator's Gaussian, Eq. 105, or a richer truth profile, SPEC §6.1/§7) can be plugged in.
//!
//! **Internal grid.** The chain runs at `f_internal` (≥ 20 MHz: 40 samples per carrier period,
//! so the square law's 2·f_c = 1 MHz product is still 10× below Nyquist) on the absolute grid
//! τ_j = j/f_internal, j an integer counter. A communication step (t_k, t_k + h] processes the
//! grid points inside it (boundary tolerance 1e-9 of a sample, so t = n·h lands exactly) with
//! the inputs extrapolated as SPEC §3.3 requires:
//!
//! ```text
//! θ(τ) = θ_k + ω_k·(τ − t_k),   ω(τ) = ω_k,   V_dr(τ) = v_k + dv_k·(τ − t_k)
//! ```
//!
//! (holding θ and V_dr constant would make d(V·C)/dt a train of impulses at the step rate).
//! Because the grid is absolute, two runs with different h produce their outputs at the same
//! instants from the same filter recursion; they differ only through the extrapolation
//! error, which is O(h²) (see the step-size test). The carrier phase is computed from the
//! integer counter, ω_c·τ_j = 2π·frac(j·f_c/f_internal), so it never drifts.
//!
//! # Lumped model (Eq. 85–104) — [`lumped_model`], [`lumped_gain`]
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
//! (it is −97 dB at f_dr with the defaults; [`AmdmChain`] simulates it); (ii) the low-pass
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
//!
//! # Why an output offset (`v_offset`) is needed to reach the dissertation's a_cir, b_cir
//!
//! The dissertation identified a_cir = −0.3574 V/pF and b_cir = 6.3945 V on hardware, i.e. a
//! positive output (y ≈ 0.7…2.8 V for C_s = 16…10 pF) that *falls* with C_s. Without an offset
//! the chain gives y = k·LPF(|Z_H|²) (plus the small ripple), whose sign is the sign of k
//! (|Z_H|² > 0) and whose slope in C_s has the sign of k·b_t. With b_t = C̄ + C_p > 0 (any
//! non-negative parasitic) a falling output needs k < 0, and then y < 0: the published pair
//! cannot come out of Eq. 92–103 alone. (Its zero crossing −b_cir/a_cir = 17.9 pF would need
//! C_p ≈ −23 pF, i.e. a compensation capacitor fed with the inverted carrier — a different
//! circuit.) Real output stages have an offset/level shift; the model therefore has
//! y = lp_gain·LPF(V_o3) + v_offset, with an inverting output stage (lp_gain < 0).
//!
//! # Default component values ([`AmdmParams::default`]) and why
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

use super::filters::Sos;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Boundary tolerance of the internal grid, as a fraction of one internal sample.
const GRID_TOL: f64 = 1e-9;

/// Two steps are contiguous (the charge-conserving hold joins them) when one starts within
/// this fraction of an internal sample of where the previous one ended (a master's
/// accumulated time t += h drifts by a few ulp).
const JOIN_TOL: f64 = 1e-3;

/// The carrier phasor is re-evaluated exactly whenever j is a multiple of this, and rotated by
/// the exact per-sample increment in between (a deterministic function of j only).
const CARRIER_RESYNC: i64 = 64;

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
    /// [`AmdmChain::advance`]).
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
            return Err(format!(
                "f_internal must be positive, got {}",
                self.f_internal
            ));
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
fn design_filters(p: &AmdmParams) -> Result<(Sos, Sos), String> {
    let hp = if p.hp_bypass {
        Sos::identity()
    } else {
        Sos::butterworth_highpass(p.n_hp, p.f_hp, p.f_internal)
            .map_err(|e| format!("AMDM high-pass: {e}"))?
    };
    let lp = Sos::butterworth_lowpass(p.n_lp, p.f_lp, p.f_internal)
        .map_err(|e| format!("AMDM low-pass: {e}"))?;
    Ok((hp, lp))
}

/// Node voltages of Fig. 5.2 at one internal sample \[V\].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Nodes {
    /// TIA output V_o1 (Eq. 92–93).
    pub v_o1: f64,
    /// High-pass output V_o2 (Eq. 99).
    pub v_o2: f64,
    /// Square-law detector output V_o3 (Eq. 100).
    pub v_o3: f64,
    /// Chain output y_cap = lp_gain·LPF(V_o3) + v_offset (Eq. 103).
    pub y: f64,
}

/// The AMDM chain with its state (filters, internal sample counter, latest nodes). Part of an
/// FMU's saved state (serde).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AmdmChain {
    p: AmdmParams,
    hp: Sos,
    lp: Sos,
    /// Index j of the last processed internal sample (valid when `started`).
    k: i64,
    started: bool,
    nodes: Nodes,
    /// End time and charge V·(C_s + C_p) of the previous step's extrapolated path (the
    /// charge-conserving hold, [`AmdmChain::advance`]); `None` before the first step.
    q_end: Option<(f64, f64)>,
    /// (t_k, ω_k, dv_k) of the previous step's inputs (the second-order extrapolation).
    prev_in: Option<(f64, f64, f64)>,
    /// Carrier phasor (sin, cos)(ω_c·τ_k) at the last processed sample.
    car: (f64, f64),
    /// Per-sample carrier rotation (sin, cos)(2π·f_c/f_internal).
    rot: (f64, f64),
    /// f_c and f_internal as integers when both are whole numbers of Hz below 2^53 (then the
    /// carrier phase is reduced exactly in integer arithmetic), else 0.
    fc_int: u64,
    fi_int: u64,
}

/// `f` as an integer if it is a whole number in (0, 2^53), else 0.
fn whole_hz(f: f64) -> u64 {
    if f > 0.0 && f < 9.007_199_254_740_992e15 && f.fract() == 0.0 {
        f as u64
    } else {
        0
    }
}

impl AmdmChain {
    /// Builds the chain (filters designed at f_internal) after [`AmdmParams::validate`].
    pub fn new(p: &AmdmParams) -> Result<Self, String> {
        p.validate()?;
        let (hp, lp) = design_filters(p)?;
        Ok(AmdmChain {
            p: p.clone(),
            hp,
            lp,
            k: 0,
            started: false,
            nodes: Nodes::default(),
            q_end: None,
            prev_in: None,
            car: (0.0, 1.0),
            rot: (2.0 * PI * p.f_c / p.f_internal).sin_cos(),
            fc_int: if whole_hz(p.f_internal) > 0 {
                whole_hz(p.f_c)
            } else {
                0
            },
            fi_int: if whole_hz(p.f_c) > 0 {
                whole_hz(p.f_internal)
            } else {
                0
            },
        })
    }

    /// Back to the freshly built state: filters at rest, no sample processed, nodes zero.
    pub fn reset(&mut self) {
        self.hp.reset();
        self.lp.reset();
        self.k = 0;
        self.started = false;
        self.nodes = Nodes::default();
        self.q_end = None;
        self.prev_in = None;
        self.car = (0.0, 1.0);
    }

    /// The parameters the chain was built with.
    pub fn params(&self) -> &AmdmParams {
        &self.p
    }

    /// Node values at the last processed internal sample (zero before the first one).
    pub fn nodes(&self) -> Nodes {
        self.nodes
    }

    /// A chain read back from untrusted bytes (an FMU state), against `fresh` (the chain built
    /// from the same parameters) at instance time `now`: the same parameters, filter designs
    /// and carrier constants; a finite filter state and nodes; a unit carrier phasor; and an
    /// internal grid index that agrees with `now` (the last processed sample is the last one
    /// at or before `now`, ±1 for the rounding of a master's time), with the charge-conserving
    /// hold's and the second-order terms' times at and before `now`. A chain that has not
    /// stepped must be `fresh` itself.
    pub fn check_restored(&self, fresh: &AmdmChain, now: f64) -> Result<(), String> {
        use mems_core::state_check::{all_finite, ensure, finite, same};
        same("the AMDM parameters", &self.p, &fresh.p)?;
        self.hp.check_restored("high-pass", &fresh.hp)?;
        self.lp.check_restored("low-pass", &fresh.lp)?;
        same("the carrier rotation", &self.rot, &fresh.rot)?;
        same("the integer carrier frequencies", &(self.fc_int, self.fi_int), &(fresh.fc_int, fresh.fi_int))?;
        if !self.started {
            let mut reset = fresh.clone();
            reset.reset();
            return ensure(*self == reset, || "the AMDM chain has not stepped but is not at rest".into());
        }
        let n = &self.nodes;
        all_finite("the AMDM nodes", &[n.v_o1, n.v_o2, n.v_o3, n.y])?;
        let (cs, cc) = self.car;
        ensure(cs.is_finite() && cc.is_finite() && (cs * cs + cc * cc - 1.0).abs() <= 1e-9, || {
            format!("the carrier phasor ({cs:e}, {cc:e}) is not a unit phasor")
        })?;
        let fi = self.p.f_internal;
        let j_now = (now * fi + GRID_TOL).floor();
        ensure(j_now.abs() < 9e15 && (self.k as f64 - j_now).abs() <= 1.0, || {
            format!("the AMDM grid index {} does not agree with the instance time {now:?} s (index {j_now} at {fi:e} Hz)", self.k)
        })?;
        let Some((t_e, q)) = self.q_end else {
            return Err("a stepped AMDM chain holds no end charge".into());
        };
        finite("the end charge", q)?;
        ensure((t_e - now).abs() <= JOIN_TOL / fi + 1e-9 * now.abs(), || {
            format!("the end time of the last step {t_e:?} s is not the instance time {now:?} s")
        })?;
        let Some((t_p, w_p, dv_p)) = self.prev_in else {
            return Err("a stepped AMDM chain holds no previous inputs".into());
        };
        all_finite("the previous inputs", &[w_p, dv_p])?;
        ensure(t_p.is_finite() && t_p <= t_e, || format!("the previous step's start {t_p:?} s is after its end {t_e:?} s"))
    }

    /// Index j and time j/f_internal of the last processed internal sample.
    pub fn last_sample(&self) -> Option<(i64, f64)> {
        if self.started {
            Some((self.k, self.k as f64 / self.p.f_internal))
        } else {
            None
        }
    }

    /// Exact carrier phasor (sin, cos)(2π·frac(j·f_c/f_internal)): the fractional cycle is
    /// reduced in exact integer arithmetic for whole-Hz frequencies (so the phase error does
    /// not grow with t), else from (j·f_c)/f_internal in f64 (exact product up to j·f_c < 2^53).
    fn carrier_exact(&self, j: i64) -> (f64, f64) {
        let frac = if self.fi_int > 0 {
            let rem = (i128::from(j) * i128::from(self.fc_int)).rem_euclid(i128::from(self.fi_int));
            rem as f64 / self.fi_int as f64
        } else {
            let cyc = (j as f64 * self.p.f_c) / self.p.f_internal;
            cyc - cyc.floor()
        };
        (2.0 * PI * frac).sin_cos()
    }

    /// Advances over the communication step (t_k, t_k + h]: processes every internal sample
    /// τ_j = j/f_internal with t_k < τ_j ≤ t_k + h (tolerance 1e-9 of a sample) using the
    /// extrapolated inputs θ(τ) = θ_k + ω_k·s, ω = ω_k, V_dr(τ) = v_k + dv_k·s, dV_dr/dτ = dv_k
    /// (s = τ − t_k; `input_order` 1, SPEC §3.3), and returns the nodes at the last internal
    /// sample ≤ t_k + h. `cap(θ)` returns (C_s \[F\], dC_s/dθ \[F/rad\]).
    ///
    /// **Second-order extrapolation** (`input_order` 2). With ω held at ω_k the node V_o1 at
    /// the end of a step, R_f·V·C_s'·ω_k, carries the rate of t_k at t_k + h: the motion current
    /// lags by h in its ω factor (an error −R_f·V·C_s'·θ̈·h, 1 % of the current at 15.5 kHz and
    /// h = 0.1 µs), which in the ring-down of Eq. 108 biases the capacitance integrated from the
    /// sampled V_o1 by a drift and a ≈ 30 ns shift against θ. Order 2 estimates θ̈ ≈ (ω_k −
    /// ω_{k−1})/(t_k − t_{k−1}) and V̈_dr from the dv inputs of the previous contiguous step and
    /// extrapolates θ(τ) = θ_k + ω_k·s + ½θ̈·s², ω(τ) = ω_k + θ̈·s (and V_dr alike): the error
    /// becomes O(h²). The first step, and a step after a gap, fall back to order 1.
    ///
    /// **Charge-conserving hold** (both orders). The extrapolated path of a step does not end
    /// at the θ_{k+1} the next step starts from (order 1: they differ by ½·θ̈·h²), and likewise
    /// for V_dr, so the drive-side charge Q_dr = V_dr·(C_s + C_p) jumps at every communication
    /// point. The derivative of the path alone never sees those jumps: ∫V_o1 dτ would drift
    /// from R_f·ΔQ by (h/2)·R_f·∫(V_dr·C_s'·θ̈ + V̈_dr·C_t) dτ, which does not average out
    /// (C_s'·θ̈ ≥ 0 for a profile peaked at θ = 0). So the jump ΔQ_dr found at the start of a
    /// step (when it starts where the previous one ended) is spread over the step as the
    /// constant current ΔQ_dr/h added to V_o1/R_f: ∫V_o1 dτ then telescopes to R_f·ΔQ over
    /// contiguous steps up to the carrier's share of the jumps, V_c·ΔC_s, which oscillates at
    /// f_c and has no mean (it is left out: held over a step it would distort the carrier band
    /// at long steps). Each jump is released one step late; two profile evaluations per step.
    ///
    /// Samples are counted, not re-derived from t_k: a step that starts (by rounding of a
    /// master's accumulated time) a hair after an unprocessed grid point still processes it,
    /// and no grid point is processed twice. A forward jump of more than one sample beyond the
    /// last processed one (a master that skipped time) restarts the counting at t_k; a step
    /// ending before the last processed sample processes nothing and returns the last nodes
    /// (as does a non-finite t_k or h). No allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn advance<F: Fn(f64) -> (f64, f64)>(
        &mut self,
        t_k: f64,
        h: f64,
        theta_k: f64,
        omega_k: f64,
        v_k: f64,
        dv_k: f64,
        cap: &F,
    ) -> Nodes {
        let fi = self.p.f_internal;
        if !(t_k.is_finite() && h.is_finite() && self.grid_exact_at(t_k) && self.grid_exact_at(t_k + h)) {
            return self.nodes;
        }
        let j_first_t = ((t_k * fi + GRID_TOL).floor() as i64).saturating_add(1);
        let j_end = ((t_k + h) * fi + GRID_TOL).floor() as i64;
        // so a step never processes more samples than its own length holds (plus the one a
        // rounded start may have left): an index behind t_k restarts the counting
        if !self.started || j_first_t > self.k.saturating_add(2) {
            self.k = j_first_t - 1;
            self.started = true;
            self.car = self.carrier_exact(self.k);
        }
        let (v_c0, w_c, r_f, c_p) = (self.p.v_c0, 2.0 * PI * self.p.f_c, self.p.r_f, self.p.c_p);
        let (a_d, b_d, g, off) = (self.p.a_d, self.p.b_d, self.p.lp_gain, self.p.v_offset);
        let bypass = self.p.hp_bypass;
        let (rs, rc) = self.rot;
        let contiguous = matches!(self.q_end, Some((t_e, _)) if (t_e - t_k).abs() <= JOIN_TOL / fi);
        // Second-order terms θ̈, V̈_dr from the previous inputs (input_order 2, contiguous steps).
        let (acc, vdd) = match self.prev_in {
            Some((t_p, w_p, dv_p)) if self.p.input_order == 2 && contiguous && t_k > t_p => {
                ((omega_k - w_p) / (t_k - t_p), (dv_k - dv_p) / (t_k - t_p))
            }
            _ => (0.0, 0.0),
        };
        self.prev_in = Some((t_k, omega_k, dv_k));
        // Charge-conserving hold (doc above): the jump of Q_dr at t_k, spread over this step.
        let q_start = v_k * (cap(theta_k).0 + c_p);
        let i_jump = match self.q_end {
            Some((_, q_e)) if h > 0.0 && contiguous => (q_start - q_e) / h,
            _ => 0.0,
        };
        let t_e = t_k + h;
        let theta_e = theta_k + (omega_k + 0.5 * acc * h) * h;
        let v_e = v_k + (dv_k + 0.5 * vdd * h) * h;
        self.q_end = Some((t_e, v_e * (cap(theta_e).0 + c_p)));
        // a range, not `j += 1` up to `j_end`: at i64::MAX that would wrap and never end
        for j in self.k.saturating_add(1)..=j_end {
            let tau = j as f64 / fi;
            let s = tau - t_k;
            // Carrier phasor at j: exact at multiples of CARRIER_RESYNC, else rotated from j − 1.
            let (cs, cc) = if j % CARRIER_RESYNC == 0 {
                self.carrier_exact(j)
            } else {
                let (ps, pc) = self.car;
                (ps * rc + pc * rs, pc * rc - ps * rs)
            };
            self.car = (cs, cc);
            let omega = omega_k + acc * s;
            let theta = theta_k + (omega_k + 0.5 * acc * s) * s;
            let v = v_k + (dv_k + 0.5 * vdd * s) * s + v_c0 * cs; // (94)
            let dv = dv_k + vdd * s + v_c0 * w_c * cc;
            let (c_s, dc_s) = cap(theta);
            let v_o1 = r_f * (dv * (c_s + c_p) + v * dc_s * omega + i_jump); // (93)
            let v_o2 = if bypass { v_o1 } else { self.hp.process(v_o1) }; // (99)
            let v_o3 = a_d * v_o2 + b_d * v_o2 * v_o2; // (100)
            let y = g * self.lp.process(v_o3) + off; // (103)
            self.nodes = Nodes {
                v_o1,
                v_o2,
                v_o3,
                y,
            };
            self.k = j;
        }
        self.nodes
    }

    /// Whether a step ending at `t_end` keeps the internal grid exact: `t_end·f_internal` below
    /// 2^53 (4.5e8 s at 20 MHz), so that each grid index is an exact integer in f64 and
    /// fits i64. Beyond it [`AmdmChain::advance`] would compute garbage indices.
    pub fn grid_exact_at(&self, t_end: f64) -> bool {
        (t_end.abs() * self.p.f_internal) < 9.007_199_254_740_992e15
    }
}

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
        Cx {
            re: m * p.cos(),
            im: m * p.sin(),
        }
    }
    fn mul(self, o: Cx) -> Cx {
        Cx {
            re: self.re * o.re - self.im * o.im,
            im: self.re * o.im + self.im * o.re,
        }
    }
    fn conj(self) -> Cx {
        Cx {
            re: self.re,
            im: -self.im,
        }
    }
    fn add(self, o: Cx) -> Cx {
        Cx {
            re: self.re + o.re,
            im: self.im + o.im,
        }
    }
    fn scale(self, s: f64) -> Cx {
        Cx {
            re: self.re * s,
            im: self.im * s,
        }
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
pub fn lumped_model(
    p: &AmdmParams,
    c_s_range: (f64, f64),
    f_dr: f64,
) -> Result<LumpedModel, String> {
    p.validate()?;
    if !(f_dr > 0.0 && f_dr < p.f_c) {
        return Err(format!(
            "f_dr = {f_dr} Hz must be positive and below the carrier f_c = {} Hz",
            p.f_c
        ));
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
    let m = h_c
        .conj()
        .mul(h_p)
        .scale(1.0 + r)
        .add(h_c.mul(h_m.conj()).scale(1.0 - r))
        .scale(0.5);
    let k = 0.5 * p.lp_gain * p.b_d * a * a;
    let dc = b_t * b_t * h_c.abs().powi(2)
        + 0.25
            * alpha
            * alpha
            * ((1.0 + r).powi(2) * h_p.abs().powi(2) + (1.0 - r).powi(2) * h_m.abs().powi(2));
    let line_gain = m.abs() * l1;
    let a_cir = 2.0 * k * b_t * line_gain;
    let b_cir = k * l0 * dc - a_cir * c_bar + p.v_offset;
    let delay = -(m.arg() + phi1) / (2.0 * PI * f_dr);
    let ripple_2f = (k * 0.5 * alpha * alpha * (1.0 - r * r) * h_p.abs() * h_m.abs() * l2).abs();
    Ok(LumpedModel {
        a_cir,
        b_cir,
        delay,
        ripple_2f,
        line_gain,
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    const F_DR: f64 = 31.1e3;
    const F_M: f64 = 0.5 * F_DR;
    const THETA_A: f64 = 0.06;
    /// Quadratic profile of Eq. 85: C_s = a_s·θ² + b_s, 16 pF at θ = 0, 10 pF at θ = 0.06 rad.
    const B_S: f64 = 16e-12;
    const A_S: f64 = -6e-12 / (THETA_A * THETA_A);

    fn quad(theta: f64) -> (f64, f64) {
        (A_S * theta * theta + B_S, 2.0 * A_S * theta)
    }

    fn theta_of(t: f64) -> (f64, f64) {
        let w = 2.0 * PI * F_M;
        (THETA_A * (w * t).sin(), THETA_A * w * (w * t).cos())
    }

    /// Drive of SPEC §6.1: V_dr = 30 + 30·sin(2π·31.1e3·t), and its derivative.
    fn drive(t: f64) -> (f64, f64) {
        let w = 2.0 * PI * F_DR;
        (30.0 + 30.0 * (w * t).sin(), 30.0 * w * (w * t).cos())
    }

    /// Runs the chain with exact inputs sampled at t_k = n·h, calls `out(t_k + h, nodes)`.
    fn run<C: Fn(f64) -> (f64, f64), M: Fn(f64) -> (f64, f64), O: FnMut(f64, Nodes)>(
        p: &AmdmParams,
        h: f64,
        t_end: f64,
        motion: &M,
        cap: &C,
        mut out: O,
    ) {
        let mut chain = AmdmChain::new(p).expect("valid parameters");
        let n = (t_end / h).round() as i64;
        for i in 0..n {
            let t = i as f64 * h;
            let (th, om) = motion(t);
            let (v, dv) = drive(t);
            let nodes = chain.advance(t, h, th, om, v, dv, cap);
            out((i + 1) as f64 * h, nodes);
        }
    }

    /// Least-squares fit y ≈ a·x + b; returns (a, b, rms residual, max |residual|).
    fn fit_line(x: &[f64], y: &[f64]) -> (f64, f64, f64, f64) {
        let n = x.len() as f64;
        let (sx, sy) = (x.iter().sum::<f64>(), y.iter().sum::<f64>());
        let (mx, my) = (sx / n, sy / n);
        let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
        let sxy: f64 = x.iter().zip(y).map(|(u, v)| (u - mx) * (v - my)).sum();
        let a = sxy / sxx;
        let b = my - a * mx;
        let res: Vec<f64> = x.iter().zip(y).map(|(u, v)| v - a * u - b).collect();
        let rms = (res.iter().map(|r| r * r).sum::<f64>() / n).sqrt();
        let max = res.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        (a, b, rms, max)
    }

    /// Amplitudes of the lines at f, 2f, 3f in a record, by a least-squares fit of
    /// c0 + Σ_{m=1}^{3} (a_m·cos(2πmft) + b_m·sin(2πmft)) (exact for any record length, unlike a
    /// DFT bin when the record is not a whole number of periods and carries a large mean).
    fn line_amplitudes(t: &[f64], y: &[f64], f: f64) -> [f64; 3] {
        const N: usize = 7;
        let basis = |ti: f64| -> [f64; N] {
            let w = 2.0 * PI * f * ti;
            [
                1.0,
                w.cos(),
                w.sin(),
                (2.0 * w).cos(),
                (2.0 * w).sin(),
                (3.0 * w).cos(),
                (3.0 * w).sin(),
            ]
        };
        let mut a = [[0.0f64; N + 1]; N];
        for (&ti, &yi) in t.iter().zip(y) {
            let b = basis(ti);
            for r in 0..N {
                for c in 0..N {
                    a[r][c] += b[r] * b[c];
                }
                a[r][N] += b[r] * yi;
            }
        }
        // Gaussian elimination with partial pivoting.
        for col in 0..N {
            let piv = (col..N)
                .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
                .expect("non-empty");
            a.swap(col, piv);
            let pivot_row = a[col];
            for (r, row) in a.iter_mut().enumerate() {
                if r != col {
                    let fct = row[col] / pivot_row[col];
                    for (v, pv) in row.iter_mut().zip(pivot_row.iter()).skip(col) {
                        *v -= fct * pv;
                    }
                }
            }
        }
        let x: [f64; N] = core::array::from_fn(|i| a[i][N] / a[i][i]);
        [x[1].hypot(x[2]), x[3].hypot(x[4]), x[5].hypot(x[6])]
    }

    #[test]
    fn parameter_validation() {
        let ok = AmdmParams::default();
        assert!(ok.validate().is_ok());
        assert!(AmdmChain::new(&ok).is_ok());
        let bad = |f: fn(&mut AmdmParams)| {
            let mut p = AmdmParams::default();
            f(&mut p);
            AmdmChain::new(&p).is_err()
        };
        assert!(bad(|p| p.f_internal = 1.9e6)); // 4·f_c > f_internal
        assert!(bad(|p| p.f_c = 0.0));
        assert!(bad(|p| p.f_hp = 600e3)); // above the carrier
        assert!(bad(|p| p.f_lp = 600e3));
        assert!(bad(|p| p.f_lp = 0.0));
        assert!(bad(|p| p.n_hp = 0));
        assert!(bad(|p| p.n_lp = 9));
        assert!(bad(|p| p.r_f = f64::NAN));
        assert!(bad(|p| p.f_internal = -20e6));
        // A bypassed high-pass ignores its (otherwise invalid) design.
        let p = AmdmParams {
            hp_bypass: true,
            n_hp: 0,
            ..AmdmParams::default()
        };
        assert!(AmdmChain::new(&p).is_ok());
        assert!(lumped_model(&ok, (10e-12, 16e-12), 0.0).is_err());
        assert!(chain_delay(
            &AmdmParams {
                n_lp: 0,
                ..ok.clone()
            },
            F_DR
        )
        .is_nan());
    }

    /// The default values reproduce the dissertation's lumped gain (a_cir = −0.3574 V/pF,
    /// b_cir = 6.3945 V) within 0.1 % for C_s ∈ [10, 16] pF at f_dr = 31.1 kHz.
    #[test]
    fn default_lumped_gain_near_dissertation() {
        let p = AmdmParams::default();
        let m = lumped_model(&p, (10e-12, 16e-12), F_DR).expect("valid");
        println!(
            "lumped (defaults, C_s 10–16 pF): a_cir = {:.5} V/pF, b_cir = {:.5} V, delay = {:.4} µs (phase), chain_delay (group) = {:.4} µs, ripple_2f = {:.3} mV, |M·L1| = {:.6}",
            m.a_cir * 1e-12,
            m.b_cir,
            m.delay * 1e6,
            chain_delay(&p, F_DR) * 1e6,
            m.ripple_2f * 1e3,
            m.line_gain
        );
        let m0 = lumped_model(
            &AmdmParams {
                v_offset: 0.0,
                ..p.clone()
            },
            (10e-12, 16e-12),
            F_DR,
        )
        .expect("valid");
        println!("  without the output offset: b_cir = {:.5} V", m0.b_cir);
        for range in [(12.5e-12, 15.8e-12), (14.84e-12, 15.5e-12)] {
            let m = lumped_model(&p, range, F_DR).expect("valid");
            println!(
                "  C_s range {:?} pF: a_cir = {:.5} V/pF, b_cir = {:.5} V",
                (range.0 * 1e12, range.1 * 1e12),
                m.a_cir * 1e-12,
                m.b_cir
            );
        }
        assert!((m.a_cir / -0.3574e12 - 1.0).abs() < 1e-3);
        assert!((m.b_cir - 6.3945).abs() < 6.4e-3);
        // Phase delay vs the group-delay sum: both positive, phase delay the smaller here.
        assert!(m.delay > 0.0 && m.delay < chain_delay(&p, F_DR));
        assert!((chain_phase_delay(&p, F_DR) - m.delay).abs() < 1e-15);
    }

    /// V_o1 is the exact derivative of R_f·V·(C_s + C_p) along the extrapolated inputs
    /// (Eq. 92–93): compared with a central difference (step 1e-12 s, tolerance 1e-6 of the
    /// node's scale) at a few internal samples.
    #[test]
    fn v_o1_is_derivative_of_charge() {
        let p = AmdmParams::default();
        let mut chain = AmdmChain::new(&p).expect("valid");
        let (t_k, h) = (3.3e-6, 1e-6);
        let (th, om) = theta_of(t_k);
        let (v, dv) = drive(t_k);
        let nodes = chain.advance(t_k, h, th, om, v, dv, &quad);
        let (j, tau) = chain.last_sample().expect("started");
        assert_eq!(j, 86); // last grid point ≤ 4.3 µs at 20 MHz
        assert!((tau - 4.3e-6).abs() < 1e-18);
        let q = |t: f64| {
            let s = t - t_k;
            let vv = v + dv * s + p.v_c0 * (2.0 * PI * p.f_c * t).sin();
            p.r_f * vv * (quad(th + om * s).0 + p.c_p)
        };
        let d = 1e-12;
        let fd = (q(tau + d) - q(tau - d)) / (2.0 * d);
        assert!(
            (fd - nodes.v_o1).abs() < 1e-6 * 10.0,
            "{fd} vs {}",
            nodes.v_o1
        );
        // V_o3 is the square law of V_o2.
        assert!(
            (nodes.v_o3 - (p.a_d * nodes.v_o2 + p.b_d * nodes.v_o2 * nodes.v_o2)).abs() < 1e-12
        );
    }

    /// Grid bookkeeping: steps of h = 0.1 µs process exactly two samples and end on t_k + h;
    /// steps shorter than one sample return the last nodes; a rounding-perturbed master time
    /// neither skips nor repeats a sample; the result equals one long step.
    #[test]
    fn internal_grid_is_global() {
        let p = AmdmParams::default();
        let inputs = |t: f64| {
            let (th, om) = theta_of(t);
            let (v, dv) = drive(t);
            (th, om, v, dv)
        };
        // Reference: one step per internal sample.
        let mut a = AmdmChain::new(&p).expect("valid");
        let dt = 1.0 / p.f_internal;
        let mut ya = [0.0; 400];
        for (i, y) in ya.iter_mut().enumerate() {
            let t = i as f64 * dt;
            let (th, om, v, dv) = inputs(t);
            *y = a.advance(t, dt, th, om, v, dv, &quad).y;
            assert_eq!(a.last_sample().map(|s| s.0), Some(i as i64 + 1));
        }
        // Same inputs held over 2-sample steps from exactly-known times: after the first step the
        // extrapolated inputs differ, so compare bookkeeping only, plus a perturbed-time run.
        let mut b = AmdmChain::new(&p).expect("valid");
        let mut c = AmdmChain::new(&p).expect("valid");
        let h = 1e-7;
        let mut t_acc = 0.0;
        for i in 0..200 {
            let t = i as f64 * h;
            let (th, om, v, dv) = inputs(t);
            let yb = b.advance(t, h, th, om, v, dv, &quad).y;
            assert_eq!(b.last_sample().map(|s| s.0), Some(2 * (i as i64 + 1)));
            // Master that accumulates t += h (rounding drift) sees the same samples.
            let (th, om, v, dv) = inputs(t_acc);
            let yc = c.advance(t_acc, h, th, om, v, dv, &quad).y;
            t_acc += h;
            assert!(c.last_sample().map(|s| s.0).expect("started") > 2 * i as i64);
            let _ = (yb, yc);
        }
        assert_eq!(c.last_sample().map(|s| s.0), Some(400));
        // Sub-sample steps: 0.02 µs (= 0.4 samples) — nodes change only on steps containing a
        // grid point.
        let mut d = AmdmChain::new(&p).expect("valid");
        let hs = 0.4 * dt;
        let mut last = d.nodes();
        let mut processed = 0;
        for i in 0..100 {
            let t = i as f64 * hs;
            let (th, om, v, dv) = inputs(t);
            let before = d.last_sample().map_or(0, |s| s.0);
            let n = d.advance(t, hs, th, om, v, dv, &quad);
            if d.last_sample().map_or(0, |s| s.0) == before {
                assert_eq!(n, last);
            } else {
                processed += 1;
            }
            last = n;
        }
        assert_eq!(processed, 40);
        // One long step of 400 samples with constant extrapolated inputs equals 400 one-sample
        // steps fed with the same (extrapolated) inputs.
        let (th0, om0, v0, dv0) = inputs(0.0);
        let mut e = AmdmChain::new(&p).expect("valid");
        let ye = e.advance(0.0, 400.0 * dt, th0, om0, v0, dv0, &quad).y;
        let mut f = AmdmChain::new(&p).expect("valid");
        let mut yf = 0.0;
        for i in 0..400 {
            let t = i as f64 * dt;
            yf = f
                .advance(t, dt, th0 + om0 * t, om0, v0 + dv0 * t, dv0, &quad)
                .y;
        }
        assert!((ye - yf).abs() < 1e-12, "{ye} vs {yf}");
        let _ = ya;
    }

    /// Simulated chain vs lumped model: C_s = a_s·θ² + b_s (Eq. 85, 10–16 pF),
    /// θ = 0.06·sin(2π·15.55 kHz·t), drive 30 + 30·sin(2π·31.1 kHz·t), h = 0.1 µs, 2.5 ms at
    /// 20 MHz. After 0.5 ms (filters settled) fit y ≈ a·C_s(θ(t − d)) + b by least squares over
    /// a delay grid (coarse 50 ns over one drive period with a < 0, then 0.5 ns), on an integer
    /// number (62) of drive periods so the neglected 2·f_dr term is orthogonal to the fit.
    /// Tolerances: a and b within 1e-3 relative of the lumped prediction (the remaining
    /// differences — extrapolation bias ~1e-4, drive leak 2e-5 — are smaller), d within 2 ns of
    /// the lumped phase delay, and the residual is the predicted 2·f_dr ripple (max within
    /// 10 % + 0.2 mV, rms ≈ ripple/√2).
    #[test]
    fn simulation_matches_lumped_model() {
        let p = AmdmParams::default();
        let h = 1e-7;
        let (t0, n_per) = (0.5e-3, 62.0);
        let t1 = t0 + n_per / F_DR;
        let mut ts = Vec::new();
        let mut ys = Vec::new();
        run(&p, h, 2.5e-3, &theta_of, &quad, |t, nd| {
            if t > t0 && t <= t1 {
                ts.push(t);
                ys.push(nd.y);
            }
        });
        let cs = |d: f64| -> Vec<f64> { ts.iter().map(|t| quad(theta_of(t - d).0).0).collect() };
        let mut best = (f64::INFINITY, 0.0, 0.0, 0.0);
        let period = 1.0 / F_DR;
        let mut d = 0.0;
        while d < period {
            let (a, b, rms, _) = fit_line(&cs(d), &ys);
            if a < 0.0 && rms < best.0 {
                best = (rms, d, a, b);
            }
            d += 50e-9;
        }
        let d0 = best.1;
        let mut d = d0 - 50e-9;
        while d <= d0 + 50e-9 {
            let (a, b, rms, _) = fit_line(&cs(d), &ys);
            if a < 0.0 && rms < best.0 {
                best = (rms, d, a, b);
            }
            d += 0.5e-9;
        }
        let (rms, d_fit, a_fit, b_fit) = best;
        let (_, _, _, max_res) = fit_line(&cs(d_fit), &ys);
        let m = lumped_model(&p, (10e-12, 16e-12), F_DR).expect("valid");
        println!(
            "fit: a_cir = {:.5} V/pF (lumped {:.5}), b_cir = {:.5} V (lumped {:.5}), delay = {:.4} µs (lumped phase {:.4}, group chain_delay {:.4}); residual rms {:.3} mV, max {:.3} mV (ripple_2f {:.3} mV); dissertation −0.3574 V/pF, 6.3945 V",
            a_fit * 1e-12,
            m.a_cir * 1e-12,
            b_fit,
            m.b_cir,
            d_fit * 1e6,
            m.delay * 1e6,
            chain_delay(&p, F_DR) * 1e6,
            rms * 1e3,
            max_res * 1e3,
            m.ripple_2f * 1e3
        );
        assert!((a_fit / m.a_cir - 1.0).abs() < 1e-3);
        assert!((b_fit - m.b_cir).abs() < 1e-3 * m.b_cir.abs());
        let dd = (d_fit - m.delay).rem_euclid(period);
        assert!(dd.min(period - dd) < 2e-9, "delay {d_fit} vs {}", m.delay);
        assert!(max_res < 1.1 * m.ripple_2f + 2e-4);
        assert!((rms / (m.ripple_2f / 2f64.sqrt()) - 1.0).abs() < 0.1);
    }

    /// Step-size independence: h = 0.1, 0.5 and 1 µs, outputs compared at the common instants
    /// t = m·1 µs after 0.3 ms. The only h dependence is the input extrapolation (module doc),
    /// and its effect on y is bounded by
    ///
    /// ```text
    /// e(h) = |a_cir|·max|C_s'·θ̈|·h²/6  +  |lp_gain·b_d|·S²/12,   S = R_f·C_t,max·max|V̈_dr|·h
    /// ```
    ///
    /// The first term: within a step θ_ext − θ = −½θ̈s², the carrier amplitude follows
    /// C_s(θ_ext), and the low-pass (40 kHz ≪ 1/h) averages s²/2 over the step to h²/6
    /// (max|C_s'θ̈| = 2|a_s|·Ω²·θ_a² for the quadratic profile). The second: the held dV_dr/dt
    /// leaves a sawtooth of height S in V_o1 whose harmonics at m/h pass the high-pass; their
    /// square (mean square S²/12) reaches y through b_d, while their products with the carrier
    /// land at |m/h ± f_c| ≥ 500 kHz and are removed. e(1 µs) ≈ 6.8 + 2.4 mV, e ∝ h².
    /// Asserted: max|y_h1 − y_h2| ≤ 1.2·(e(h1) + e(h2)).
    #[test]
    fn step_size_agreement() {
        let p = AmdmParams::default();
        let t_end: f64 = 2e-3;
        let hs: [f64; 3] = [1e-7, 5e-7, 1e-6];
        let n_common = (t_end / 1e-6).round() as usize;
        let mut recs = [
            vec![0.0; n_common + 1],
            vec![0.0; n_common + 1],
            vec![0.0; n_common + 1],
        ];
        for (rec, &h) in recs.iter_mut().zip(hs.iter()) {
            let per = (1e-6 / h).round() as i64;
            let mut i = 0i64;
            run(&p, h, t_end, &theta_of, &quad, |_, nd| {
                i += 1;
                if i % per == 0 {
                    rec[(i / per) as usize] = nd.y;
                }
            });
        }
        let m = lumped_model(&p, (10e-12, 16e-12), F_DR).expect("valid");
        let w = 2.0 * PI * F_M;
        let cth_max = 2.0 * A_S.abs() * w * w * THETA_A * THETA_A;
        let vdd = 30.0 * (2.0 * PI * F_DR).powi(2);
        let e = |h: f64| {
            let s = p.r_f * (B_S + p.c_p) * vdd * h;
            m.a_cir.abs() * cth_max * h * h / 6.0 + (p.lp_gain * p.b_d).abs() * s * s / 12.0
        };
        let start = 300; // 0.3 ms
        for (i1, i2) in [(0, 1), (0, 2), (1, 2)] {
            let diff = recs[i1][start..]
                .iter()
                .zip(&recs[i2][start..])
                .fold(0.0f64, |mx, (a, b)| mx.max((a - b).abs()));
            let bound = e(hs[i1]) + e(hs[i2]);
            println!(
                "h = {:.1} µs vs {:.1} µs: max |Δy| = {:.4} mV, predicted bound e(h1)+e(h2) = {:.4} mV (ratio {:.2})",
                hs[i1] * 1e6,
                hs[i2] * 1e6,
                diff * 1e3,
                bound * 1e3,
                diff / bound
            );
            assert!(diff <= 1.2 * bound, "{diff} > 1.2·{bound}");
        }
    }

    /// Drive feedthrough at y with θ ≡ 0 (C_s = 13 pF constant), with and without the
    /// high-pass, as the amplitudes of the f_dr and 2·f_dr lines over 62 drive periods after
    /// 0.5 ms. Predicted (module doc): without the high-pass the drive current
    /// I = R_f·C_t·30·ω_dr·cos(ω_dr t) reaches y through a_d at f_dr,
    /// |lp_gain·a_d·L_1|·I, and through b_d at 2·f_dr, |lp_gain·b_d·L_2|·I²/2; with the high-pass
    /// the f_dr line is |H_HP(f_dr)| times smaller and the 2·f_dr line |H_HP(f_dr)|² times.
    /// With the high-pass the 2·f_dr line is instead dominated by an artefact of the input
    /// extrapolation: dV_dr/dt is held at dv_k over a step of two internal samples
    /// (h = 0.1 µs at 20 MHz), which leaves ±R_f·C_t·V̈_dr(t)·Δt/2 (Δt = 1/f_internal)
    /// alternating at f_internal/2; the high-pass passes it and the square law folds it to
    /// |lp_gain·b_d·L_2|·(R_f·C_t·30·ω_dr²·Δt/2)²/2 at 2·f_dr (≈ 0.45 µV). Both asserted to 2 %.
    #[test]
    fn drive_feedthrough() {
        let c_const = 13e-12;
        let cap = move |_: f64| (c_const, 0.0);
        let still = |_: f64| (0.0, 0.0);
        let (t0, n_per) = (0.5e-3, 62.0);
        let t1 = t0 + n_per / F_DR;
        for bypass in [false, true] {
            let p = AmdmParams {
                hp_bypass: bypass,
                ..AmdmParams::default()
            };
            let mut ts = Vec::new();
            let mut ys = Vec::new();
            run(&p, 1e-7, t1 + 1e-6, &still, &cap, |t, nd| {
                if t > t0 && t <= t1 + 1e-12 {
                    ts.push(t);
                    ys.push(nd.y);
                }
            });
            let [a1, a2, _] = line_amplitudes(&ts, &ys, F_DR);
            let (hp, lp) = design_filters(&p).expect("valid");
            let g = hp.response(F_DR, p.f_internal).0;
            let i_dr = p.r_f * (c_const + p.c_p) * 30.0 * 2.0 * PI * F_DR;
            let p1 = (p.lp_gain * p.a_d * lp.response(F_DR, p.f_internal).0).abs() * g * i_dr;
            let l2 = (p.lp_gain * p.b_d * lp.response(2.0 * F_DR, p.f_internal).0).abs();
            let hold =
                p.r_f * (c_const + p.c_p) * 30.0 * (2.0 * PI * F_DR).powi(2) / p.f_internal / 2.0;
            let p2 = l2 * ((g * i_dr).powi(2) + hold * hold) / 2.0;
            println!(
                "feedthrough ({}): |y(f_dr)| = {:.4e} V (predicted {:.4e}), |y(2 f_dr)| = {:.4e} V (predicted {:.4e})",
                if bypass { "high-pass bypassed" } else { "with high-pass" },
                a1,
                p1,
                a2,
                p2
            );
            assert!((a1 / p1 - 1.0).abs() < 0.02);
            assert!((a2 / p2 - 1.0).abs() < 0.02);
            if bypass {
                assert!(a1 > 0.5);
            } else {
                assert!(a1 < 1e-4 && a2 < 1e-6);
            }
        }
    }

    /// The ring-down readout of Eq. 108 in both extrapolation orders: V = 23.76 V, no carrier,
    /// θ = 0.06·sin(2π·15.55 kHz·t), h = 0.1 µs, 10 motion periods. The capacitance integrated
    /// from the *sampled* V_o1 (one value per step, trapezoid rule, as the DAQ of the
    /// identification sees it), ∫V_o1 dt/(R_f·V), against C_s(θ(t)) − C_s(θ(h)):
    ///
    /// - order 1: the end-of-step sample lags by h/2 in its ω factor (charge-conserving hold
    ///   included; without it the lag would be h), so the integral drifts at
    ///   −(h/2)·⟨C_s'·θ̈⟩ = (h/2)·a_s·Ω²·θ_a²: −1.84 pF over 10 periods, asserted within 2 %;
    /// - order 2: the drift is below 1e-3 of that (O(h²)), and the shape error stays below
    ///   1e-3 of the 6 pF swing.
    #[test]
    fn ringdown_readout_drift() {
        let v_bias = 23.76;
        let h = 1e-7;
        let n = (10.0 / F_M / h).round() as usize;
        let w = 2.0 * PI * F_M;
        let predicted_order1 = 0.5 * h * A_S * w * w * THETA_A * THETA_A * (n as f64 * h);
        for order in [1usize, 2] {
            let p = AmdmParams {
                v_c0: 0.0,
                input_order: order,
                ..AmdmParams::default()
            };
            let mut chain = AmdmChain::new(&p).expect("valid");
            let (mut integral, mut prev_v, mut sum_v) = (0.0, None, 0.0);
            let (mut max_dev, mut dev_end) = (0.0f64, 0.0);
            for i in 0..n {
                let t = i as f64 * h;
                let (th, om) = theta_of(t);
                let v_o1 = chain.advance(t, h, th, om, v_bias, 0.0, &quad).v_o1;
                if let Some(pv) = prev_v {
                    integral += 0.5 * h * (pv + v_o1);
                }
                prev_v = Some(v_o1);
                sum_v += v_o1;
                let dev = integral / (p.r_f * v_bias)
                    - (quad(theta_of(t + h).0).0 - quad(theta_of(h).0).0);
                max_dev = max_dev.max(dev.abs());
                dev_end = dev;
            }
            println!(
                "input_order {order}: drift over 10 periods {:.4e} pF (order-1 prediction {:.4} pF), max |dev| {:.3e} pF, mean V_o1 {:.3e} mV",
                dev_end * 1e12,
                predicted_order1 * 1e12,
                max_dev * 1e12,
                sum_v / n as f64 * 1e3
            );
            if order == 1 {
                assert!((dev_end / predicted_order1 - 1.0).abs() < 0.02);
            } else {
                assert!(dev_end.abs() < 1e-3 * predicted_order1.abs());
                assert!(max_dev < 1e-3 * 6e-12);
            }
        }
    }

    /// reset() restores the fresh state; a serialized/deserialized chain continues identically
    /// (FMU state save/restore).
    #[test]
    fn reset_and_serde_roundtrip() {
        let p = AmdmParams::default();
        let mut a = AmdmChain::new(&p).expect("valid");
        let step = |c: &mut AmdmChain, i: usize| {
            let t = i as f64 * 1e-7;
            let (th, om) = theta_of(t);
            let (v, dv) = drive(t);
            c.advance(t, 1e-7, th, om, v, dv, &quad)
        };
        let first: Vec<Nodes> = (0..50).map(|i| step(&mut a, i)).collect();
        let bytes = bincode::serialize(&a).expect("serialize");
        let mut b: AmdmChain = bincode::deserialize(&bytes).expect("deserialize");
        assert_eq!(a, b);
        for i in 50..150 {
            assert_eq!(step(&mut a, i), step(&mut b, i));
        }
        a.reset();
        assert_eq!(a.last_sample(), None);
        assert_eq!(a.nodes(), Nodes::default());
        let again: Vec<Nodes> = (0..50).map(|i| step(&mut a, i)).collect();
        assert_eq!(first, again);
    }

    /// A chain read back from bytes is checked against the one its parameters build and the
    /// instance time; each forged part is refused by name.
    #[test]
    fn restored_chain_is_checked() {
        let p = AmdmParams::default();
        let fresh = AmdmChain::new(&p).expect("valid");
        let mut a = fresh.clone();
        fresh.check_restored(&fresh, 0.0).expect("a fresh chain");
        for i in 0..50 {
            let t = i as f64 * 1e-7;
            let (th, om) = theta_of(t);
            let (v, dv) = drive(t);
            a.advance(t, 1e-7, th, om, v, dv, &quad);
        }
        let now = 50.0 * 1e-7;
        a.check_restored(&fresh, now).expect("its own state");
        let refused = |f: &dyn Fn(&mut AmdmChain), t: f64, needle: &str| {
            let mut b = a.clone();
            f(&mut b);
            let e = b.check_restored(&fresh, t).expect_err(needle);
            assert!(e.contains(needle), "{needle}: {e}");
        };
        refused(&|_| {}, 2.0 * now, "grid index");
        refused(&|b| b.k = -(1 << 40), now, "grid index");
        refused(&|b| b.p.f_lp *= 1.0001, now, "parameters");
        refused(&|b| b.lp.coef_mut()[0][1] *= 1.0001, now, "low-pass");
        refused(&|b| b.hp.state_mut()[2][0] = f64::INFINITY, now, "high-pass filter state");
        refused(&|b| b.car = (0.6, 0.9), now, "unit phasor");
        refused(&|b| b.rot.0 += 1e-12, now, "carrier rotation");
        refused(&|b| b.q_end = None, now, "end charge");
        refused(&|b| b.q_end = Some((now + 1e-6, 0.0)), now, "end time");
        refused(&|b| b.nodes.y = f64::NAN, now, "nodes");
        refused(&|b| b.started = false, now, "not at rest");
    }

    /// The carrier recurrence (exact every 64 samples, rotated in between) agrees with the
    /// exact phasor to 1e-13 over long runs.
    #[test]
    fn carrier_phasor_accuracy() {
        let p = AmdmParams::default();
        let mut c = AmdmChain::new(&p).expect("valid");
        let flat = |_: f64| (13e-12, 0.0);
        let mut worst: f64 = 0.0;
        let t_start = 12.345; // far from t = 0: the phase comes from the integer counter
        for i in 0..2000 {
            let t = t_start + i as f64 * 1e-7;
            c.advance(t, 1e-7, 0.0, 0.0, 0.0, 0.0, &flat);
            let (j, _) = c.last_sample().expect("started");
            let (es, ec) = c.carrier_exact(j);
            worst = worst.max((es - c.car.0).abs()).max((ec - c.car.1).abs());
        }
        assert!(worst < 1e-13, "{worst}");
    }

    /// Speed at 20 MHz internal rate (print only): simulated seconds per wall-clock second with
    /// the Gaussian profile of Table 5.2 as the closure and h = 0.1 µs.
    #[test]
    fn speed_report() {
        let p = AmdmParams::default();
        let gauss = |th: f64| {
            let u = th / 0.2;
            let g = 5.71e-12 * (-u * u).exp();
            (g + 9.79e-12, -2.0 * u / 0.2 * g)
        };
        for h in [1e-7f64, 1e-6] {
            let n = (20e-3 / h).round() as usize; // 20 ms simulated = 4e5 internal samples
                                                  // Inputs are prepared outside the timed loop (the harness's sin/cos are not the chain).
            let inputs: Vec<[f64; 5]> = (0..n)
                .map(|i| {
                    let t = i as f64 * h;
                    let (th, om) = theta_of(t);
                    let (v, dv) = drive(t);
                    [t, th, om, v, dv]
                })
                .collect();
            let mut chain = AmdmChain::new(&p).expect("valid");
            let start = std::time::Instant::now();
            let mut acc = 0.0;
            for u in &inputs {
                acc += chain.advance(u[0], h, u[1], u[2], u[3], u[4], &gauss).y;
            }
            let wall = start.elapsed().as_secs_f64();
            let sim = n as f64 * h;
            println!(
                "speed (h = {:.1} µs): {:.3} simulated s per wall s at 20 MHz internal ({:.1} ns per internal sample, checksum {acc:.3})",
                h * 1e6,
                sim / wall,
                wall / (sim * p.f_internal) * 1e9
            );
            assert!(acc.is_finite());
        }
    }
}
