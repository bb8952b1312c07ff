//! Hybrid EKF of case B: process model (Eq. 66–70).
//!
//! ```text
//! J·θ̈ + b·θ̇ + k·θ = τ(θ, V) = ½·dC_dr/dθ·V²,    C_dr(θ) = Cdr0·exp(−(θ/θ0_dr)²)
//! θ̈ = −ωn²·θ − 2ζωn·θ̇ + a(θ, V),    a = τ/J = −θ·Cdr0·e^{−(θ/θ0_dr)²}·V² / (J·θ0_dr²)
//! ```
//!
//! discretised per sample, with the drive acceleration a evaluated at the posterior angle and the
//! drive voltage of the sample held over it, in one of two ways ([`Discretisation`]):
//!
//! ```text
//! x_{k+1} = Φ·x_k + Γ·a(θ_k, V_k) + w_k,    G = ∂x_{k+1}/∂x_k = Φ + Γ·[∂a/∂θ, 0]
//! ForwardEuler (Eq. 70, the default, SPEC §7):  Φ = [[1, Ts], [−ωn²·Ts, 1 − 2ζωn·Ts]],  Γ = [0, Ts]ᵀ
//! ExactLinear:  Φ = e^{A·Ts},  Γ = ∫₀^Ts e^{A·s} ds·[0, 1]ᵀ   (A = [[0, 1], [−ωn², −2ζωn]])
//! ```
//!
//! w_k ~ N(0, diag(Q_θ, Q_ω)) per sample. Forward Euler is what the dissertation wrote; note that
//! its transition has det Φ = 1 − 2ζωn·Ts + ωn²·Ts², i.e. a numerical *anti*-damping of ωn²·Ts/2
//! (15.4 /s at ωn = 2π·624.6, Ts = 2 µs) against the physical ζωn = 25.9 /s: free decay in the
//! model is 2.5× slower than in the device. `ExactLinear` (via [`crate::estimation::stage_ekf::zoh`], the
//! same Van Loan exponential as case A) is exact for the free oscillation after the power cut-off
//! at the same cost per step. The tests quantify both.
#![allow(non_snake_case)]

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use super::Estimate;
use crate::estimation::stage_ekf::{zoh, StageParams};
use mems_core::profile::GaussianTerm;

/// The scanner's tilt mode and its electrostatic drive (SPEC §3.5, §5.1). SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerProcessParams {
    /// natural frequency ωn \[rad/s\] (2π·624.6 identified)
    pub omega_n: f64,
    /// damping ratio ζ (0.0066 identified)
    pub zeta: f64,
    /// moment of inertia J \[kg·m²\]
    pub J: f64,
    /// peak drive capacitance Cdr0 \[F\]
    pub cdr0: f64,
    /// angular width of the drive capacitance θ0_dr \[rad\]
    pub theta0_dr: f64,
}

impl ScannerProcessParams {
    fn validate(&self) -> Result<(), String> {
        if !(self.omega_n > 0.0 && self.omega_n.is_finite()) {
            return Err(format!("omega_n = {:e} rad/s must be positive and finite", self.omega_n));
        }
        if !(self.zeta >= 0.0 && self.zeta.is_finite()) {
            return Err(format!("zeta = {:e} must be non-negative and finite", self.zeta));
        }
        if !(self.J > 0.0 && self.J.is_finite()) {
            return Err(format!("J = {:e} kg.m2 must be positive and finite", self.J));
        }
        if !self.cdr0.is_finite() {
            return Err(format!("Cdr0 = {:e} F must be finite", self.cdr0));
        }
        if !(self.theta0_dr > 0.0 && self.theta0_dr.is_finite()) {
            return Err(format!("theta0_dr = {:e} rad must be positive and finite", self.theta0_dr));
        }
        Ok(())
    }

    /// The drive capacitance C_dr(θ) = Cdr0·exp(−(θ/θ0_dr)²) (Eq. 67).
    #[inline]
    pub fn drive_capacitance(&self) -> GaussianTerm {
        GaussianTerm { amplitude: self.cdr0, center: 0.0, width: self.theta0_dr }
    }

    /// Drive acceleration a = τ/J = dC_dr/dθ·V²/(2J) \[rad/s²\] and ∂a/∂θ \[1/s²\] at (θ, V):
    /// with u = θ/θ0_dr, e = Cdr0·e^{−u²}: dC_dr/dθ = −2u·e/θ0_dr, d²C_dr/dθ² = (4u² − 2)·e/θ0_dr².
    #[inline]
    pub fn drive_acceleration(&self, theta: f64, v: f64) -> (f64, f64) {
        if v == 0.0 {
            return (0.0, 0.0);
        }
        let (_, c1, c2) = self.drive_capacitance().eval2(theta);
        let k = v * v / (2.0 * self.J);
        (k * c1, k * c2)
    }
}

/// How the tilt dynamics are discretised per sample (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Discretisation {
    /// Eq. 70 literally (explicit Euler), as SPEC §7 prescribes for case B.
    #[default]
    ForwardEuler,
    /// Exact exponential of the linear part; drive acceleration held over the sample.
    ExactLinear,
}

/// The discrete process model `x_{k+1} = Φ·x_k + Γ·a(θ_k, V_k) + w_k`. The parameters that Φ
/// and Γ are computed from are fixed at construction; the process noise may be retuned (≥ 0).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProcessModel {
    pub(super) params: ScannerProcessParams,
    pub(super) Ts: f64,
    pub(super) scheme: Discretisation,
    /// process noise variance of θ per sample \[rad²\] (≥ 0)
    pub Q_theta: f64,
    /// process noise variance of ω per sample \[(rad/s)²\] (≥ 0)
    pub Q_omega: f64,
    pub(super) Phi: Matrix2<f64>,
    pub(super) Gamma: Vector2<f64>,
}

impl ProcessModel {
    pub fn new(
        params: ScannerProcessParams,
        Ts: f64,
        Q_theta: f64,
        Q_omega: f64,
        scheme: Discretisation,
    ) -> Result<Self, String> {
        params.validate()?;
        if !(Ts > 0.0 && Ts.is_finite()) {
            return Err(format!("Ts = {Ts:e} s must be positive and finite"));
        }
        for (name, q) in [("Q_theta", Q_theta), ("Q_omega", Q_omega)] {
            if !(q >= 0.0 && q.is_finite()) {
                return Err(format!("{name} = {q:e} must be non-negative and finite"));
            }
        }
        let (w, z) = (params.omega_n, params.zeta);
        let (Phi, Gamma) = match scheme {
            Discretisation::ForwardEuler => {
                (Matrix2::new(1.0, Ts, -w * w * Ts, 1.0 - 2.0 * z * w * Ts), Vector2::new(0.0, Ts))
            }
            Discretisation::ExactLinear => {
                let d = zoh(&StageParams { omega_n: w, zeta: z, b_c: 1.0 }, Ts)?;
                (d.Phi, d.Gamma)
            }
        };
        Ok(ProcessModel { params, Ts, Q_theta, Q_omega, scheme, Phi, Gamma })
    }

    pub fn params(&self) -> &ScannerProcessParams {
        &self.params
    }
    /// Sample period \[s\].
    pub fn Ts(&self) -> f64 {
        self.Ts
    }
    pub fn scheme(&self) -> Discretisation {
        self.scheme
    }
    /// Φ of the linear part.
    pub fn Phi(&self) -> &Matrix2<f64> {
        &self.Phi
    }
    /// Γ (response to a unit acceleration held over the sample).
    pub fn Gamma(&self) -> &Vector2<f64> {
        &self.Gamma
    }

    /// `g(x, V)` and its Jacobian `G = ∂g/∂x`.
    #[inline]
    pub fn transition(&self, x: &Vector2<f64>, v: f64) -> (Vector2<f64>, Matrix2<f64>) {
        let (a, da) = self.params.drive_acceleration(x[0], v);
        let g = self.Phi * x + self.Gamma * a;
        let mut G = self.Phi;
        G[(0, 0)] += self.Gamma[0] * da;
        G[(1, 0)] += self.Gamma[1] * da;
        (g, G)
    }

    /// `x⁻ = g(x̂⁺, V)`, `P⁻ = G·P⁺·Gᵀ + diag(Q_θ, Q_ω)` (Table 4.1 step 1).
    #[inline]
    pub fn predict(&self, est: &Estimate, v: f64) -> Estimate {
        let (x, G) = self.transition(&est.x, v);
        let mut P = G * est.P * G.transpose();
        P[(0, 0)] += self.Q_theta;
        P[(1, 1)] += self.Q_omega;
        let off = 0.5 * (P[(0, 1)] + P[(1, 0)]);
        P[(0, 1)] = off;
        P[(1, 0)] = off;
        Estimate { x, P }
    }
}
