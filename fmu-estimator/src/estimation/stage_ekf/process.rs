//! Stage EKF (case A): process model (Eq. 31–34).
//!
//! ```text
//! θ̈ = −ωn²·θ − 2ζωn·θ̇ + b_c·u,   x = [θ, ω],   ẋ = A·x + B·u,
//! A = [[0, 1], [−ωn², −2ζωn]],   B = [0, b_c]ᵀ
//! ```
//!
//! discretised exactly for an input held over each sample (zero-order hold, [`zoh`]):
//!
//! ```text
//! x_{k+1} = Φ·x_k + Γ·(u_k + w_k),   Φ = e^{A·Ts},   Γ = ∫₀^Ts e^{A·s} ds · B,
//! w_k ~ N(0, Q)  ⇒  Qd = Γ·Q·Γᵀ                      (Eq. 49: process noise on the input)
//! ```
//!
//! `Q` is a variance of the drive voltage per sample \[V²\]; `Qd` has rank one, so the prior
//! covariance stays positive definite through the dynamics (the pair (Φ, Γ) is controllable).
#![allow(non_snake_case)]

use nalgebra::{Matrix2, Matrix3, Vector2};
use serde::{Deserialize, Serialize};

use super::Estimate;
use crate::estimation::symmetrize;

/// Continuous-time tilt mode (Table 3.3 values by default).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageParams {
    /// natural frequency ωn \[rad/s\]
    pub omega_n: f64,
    /// damping ratio ζ \[1\]
    pub zeta: f64,
    /// input gain b_c \[rad/s²/V\]
    pub b_c: f64,
}

impl Default for StageParams {
    /// Table 3.3: ωn = 2π·1714.5 rad/s, ζ = 0.005, b_c = 3782.5 rad/s²/V.
    fn default() -> Self {
        StageParams { omega_n: 2.0 * std::f64::consts::PI * 1714.5, zeta: 0.005, b_c: 3782.5 }
    }
}

impl StageParams {
    /// `A = [[0, 1], [−ωn², −2ζωn]]` (Eq. 32).
    pub fn A(&self) -> Matrix2<f64> {
        let w = self.omega_n;
        Matrix2::new(0.0, 1.0, -w * w, -2.0 * self.zeta * w)
    }

    /// `B = [0, b_c]ᵀ` (Eq. 33).
    pub fn B(&self) -> Vector2<f64> {
        Vector2::new(0.0, self.b_c)
    }

    fn validate(&self) -> Result<(), String> {
        if !(self.omega_n > 0.0 && self.omega_n.is_finite()) {
            return Err(format!("omega_n = {:e} rad/s must be positive and finite", self.omega_n));
        }
        if !(self.zeta >= 0.0 && self.zeta.is_finite()) {
            return Err(format!("zeta = {:e} must be non-negative and finite", self.zeta));
        }
        if !self.b_c.is_finite() {
            return Err(format!("b_c = {:e} rad/s2/V must be finite", self.b_c));
        }
        Ok(())
    }
}

/// Zero-order-hold discretisation `x_{k+1} = Φ·x_k + Γ·u_k`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Zoh {
    pub Phi: Matrix2<f64>,
    pub Gamma: Vector2<f64>,
}

/// Most squarings [`zoh`] accepts (‖A·Ts‖ up to ≈ 2⁶⁰): beyond, Ts is no sample period.
const MAX_SQUARINGS: i32 = 60;

/// Exact ZOH discretisation for any ωn > 0, ζ ≥ 0, Ts > 0:
/// `exp([[A, B], [0, 0]]·Ts) = [[Φ, Γ], [0, 1]]` (Van Loan), evaluated by scaling and squaring
/// of a Taylor series on a balanced problem.
///
/// Balancing: in the coordinates z = [ωn·θ, ω] and with the input scaled by b_c/ωn the
/// generator is `ωn·Ts·[[0, 1, 0], [−1, −2ζ, 1], [0, 0, 0]]`, whose entries are all O(ωn·Ts)
/// (the raw A mixes 1 and ωn² ≈ 1e8). It is divided by 2ˢ until its 1-norm is ≤ ½, summed
/// by Taylor terms until the next term is below 1e-17 of the sum (≤ 16 terms), and squared s
/// times. At the default Ts (ωn·Ts = 0.017) s = 0 and 7 terms suffice. The tests compare it with
/// [`zoh_closed_form`] and with a high-order numerical integration of ẋ = A·x + B·u.
pub fn zoh(p: &StageParams, Ts: f64) -> Result<Zoh, String> {
    p.validate()?;
    if !(Ts > 0.0 && Ts.is_finite()) {
        return Err(format!("Ts = {Ts:e} s must be positive and finite"));
    }
    let wn = p.omega_n;
    let a = wn * Ts;
    let mut M = Matrix3::zeros();
    M[(0, 1)] = a;
    M[(1, 0)] = -a;
    M[(1, 1)] = -2.0 * p.zeta * a;
    M[(1, 2)] = a;
    let norm1 = (0..3).map(|j| M.column(j).abs().sum()).fold(0.0, f64::max);
    let s = if norm1 > 0.5 { (norm1 / 0.5).log2().ceil() as i32 } else { 0 };
    if s > MAX_SQUARINGS {
        return Err(format!("omega_n*Ts = {a:e} is too large for a sample period"));
    }
    let Ms = M * 0.5f64.powi(s);
    let mut E = Matrix3::identity();
    let mut T = Matrix3::identity();
    for k in 1..=30 {
        T = T * Ms / k as f64;
        E += T;
        if T.abs().max() <= 1e-17 * E.abs().max() {
            break;
        }
    }
    for _ in 0..s {
        E = E * E;
    }
    // back to x = [θ, ω] and to the unscaled input: Φ = S⁻¹·Φ̃·S with S = diag(ωn, 1),
    // Γ = S⁻¹·Γ̃·(b_c/ωn)
    let g = p.b_c / wn;
    let zoh = Zoh {
        Phi: Matrix2::new(E[(0, 0)], E[(0, 1)] / wn, E[(1, 0)] * wn, E[(1, 1)]),
        Gamma: Vector2::new(E[(0, 2)] * g / wn, E[(1, 2)] * g),
    };
    if zoh.Phi.iter().chain(zoh.Gamma.iter()).all(|v| v.is_finite()) {
        Ok(zoh)
    } else {
        Err(format!("the discretisation at omega_n = {wn:e}, zeta = {:e}, Ts = {Ts:e} is not finite", p.zeta))
    }
}

/// Closed form of the ZOH discretisation for the underdamped case 0 ≤ ζ < 1 (None otherwise):
/// with σ = ζωn, ωd = ωn·√(1 − ζ²), e = e^{−σTs}, c = cos ωdTs, s = sin ωdTs,
///
/// ```text
/// Φ = e·[[c + σ·s/ωd, s/ωd], [−ωn²·s/ωd, c − σ·s/ωd]],
/// Γ = b_c·[(1 − Φ₁₁)/ωn², Φ₁₂]ᵀ,   1 − Φ₁₁ = (1 − e) + 2e·sin²(ωdTs/2) − e·σ·s/ωd.
/// ```
///
/// An independent cross-check of [`zoh`] (the term 1 − Φ₁₁ still loses ≈ log10(σ/(ωn²Ts))
/// digits for tiny Ts, which is why the series is the production path).
pub fn zoh_closed_form(p: &StageParams, Ts: f64) -> Option<Zoh> {
    if p.validate().is_err() || !(p.zeta < 1.0) || !(Ts > 0.0) {
        return None;
    }
    let wn = p.omega_n;
    let sigma = p.zeta * wn;
    let wd = wn * (1.0 - p.zeta * p.zeta).sqrt();
    let e = (-sigma * Ts).exp();
    let (s, c) = (wd * Ts).sin_cos();
    let sw = s / wd;
    let one_minus_phi11 = -(-sigma * Ts).exp_m1() + 2.0 * e * (0.5 * wd * Ts).sin().powi(2) - e * sigma * sw;
    Some(Zoh {
        Phi: Matrix2::new(e * (c + sigma * sw), e * sw, -wn * wn * e * sw, e * (c - sigma * sw)),
        Gamma: Vector2::new(p.b_c * one_minus_phi11 / (wn * wn), p.b_c * e * sw),
    })
}

/// The discrete process model: ZOH transition and the process noise entering through the input.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageModel {
    pub params: StageParams,
    /// sample period \[s\]
    pub Ts: f64,
    pub zoh: Zoh,
    /// variance of the input noise w_k \[V²\]
    pub Q: f64,
    /// `Qd = Γ·Q·Γᵀ`
    pub Qd: Matrix2<f64>,
}

impl StageModel {
    pub fn new(params: StageParams, Ts: f64, Q: f64) -> Result<Self, String> {
        if !(Q >= 0.0 && Q.is_finite()) {
            return Err(format!("Q = {Q:e} V2 must be non-negative and finite"));
        }
        let zoh = zoh(&params, Ts)?;
        let Qd = zoh.Gamma * zoh.Gamma.transpose() * Q;
        Ok(StageModel { params, Ts, zoh, Q, Qd })
    }

    /// `x⁻ = Φ·x + Γ·u`, `P⁻ = Φ·P·Φᵀ + Qd` (Eq. 48–49) over one sample with u held.
    #[inline]
    pub fn predict(&self, est: &Estimate, u: f64) -> Estimate {
        let Phi = &self.zoh.Phi;
        Estimate { x: Phi * est.x + self.zoh.Gamma * u, P: symmetrize(&(Phi * est.P * Phi.transpose() + self.Qd)) }
    }
}
