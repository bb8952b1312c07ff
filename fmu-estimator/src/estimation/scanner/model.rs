//! Scanner EKF/UKF of case C: process model (Eq. 80–84).
//!
//! ```text
//! J·θ̈ + b·θ̇ + k·θ = ½·C′(θ)·V²,   x = [θ, ω]
//! C(θ) = C0·exp(−(θ/θ0)²) + Cb,   C′(θ) = −(2θ/θ0²)·C0·exp(−(θ/θ0)²)        (105)
//! ```
//!
//! discretised by first-order (explicit) Euler at Ts, Eq. 82 with its typo fixed (the dump's
//! "Ts·k²/J²" is Ts·k/J):
//!
//! ```text
//! θ_{k+1} = θ_k + Ts·ω_k
//! ω_{k+1} = −(Ts·k/J)·θ_k + (1 − Ts·b/J)·ω_k + (Ts/(2J))·C′(θ_k)·V_k²          (82)
//! G_k = ∂g/∂x = [[1, Ts], [−Ts·k/J + (Ts/(2J))·C″(θ_k)·V_k², 1 − Ts·b/J]]
//! Q   = Q_θ·[[Ts⁴/4, Ts³/2], [Ts³/2, Ts²]]                                       (84)
//! ```
//!
//! Eq. 82 subscripts C′ with k and V with k while θ is at k − 1; a first-order Taylor step
//! evaluates the derivative at the start of the interval, so both are read at the start
//! (C′(θ_k), V_k above). `Q_θ` is the variance of an angular acceleration held over one
//! sample [rad²/s⁴] (the piecewise-constant white-acceleration model that Eq. 84's matrix is;
//! Table 5.2's "Q_a = 10¹¹").
//!
//! Explicit Euler on this lightly damped oscillator is slightly *unstable* at Ts = 1e-7 s:
//! det G = 1 − Ts·b/J + Ts²·k/J = 1 + 4.4e-5, so the model's free oscillation grows by
//! ≈ 2.2e-5 per sample (1.4 % per motion period) where the physical one decays by 2.6e-5 per
//! sample (1.6 % per period). The filters live with that model error through Q and the
//! measurements (it is the dissertation's model). What it costs, measured in the tests on a
//! steady θ = 0.0625·sin(π·f_dr·t + ψ) at 10 MHz with R = 1.92e-4 V² and the 17.58 µs delay:
//! with Table 5.2's Q_θ = 1e11 the filters trust the growing model and lag (phase bias ≈ −22°,
//! amplitude +1.2°, EKF mean NIS ≈ 17); the smallest decade with a consistent EKF (mean NIS
//! ≤ 1.05 on a training record) is Q_θ = 1e14, where both filters track (θ RMSE 9.3e-4 rad,
//! amplitude RMSE 0.038°, phase RMSE 1.03° with a −0.98° lag bias). [`Euler::SemiImplicit`]
//! (θ advanced with the new ω: det G = 1 − Ts·b/J, no spurious growth) is offered beside it;
//! Eq. 82 stays the default.
//!
//! EKF and UKF give the same numbers to ≈ 1e-3 of their errors on such data: the sigma points
//! sit at ±γ·σ_θ ≈ ±1e-4 rad against θ0 = 0.2 rad, where C and C′ are linear to ≈ 1e-7, so the
//! unscented and the first-order linearisations coincide; the errors are model mismatch and
//! noise, common to both. The UKF's advantage of Table 5.3 needs a regime with σ_θ comparable to
//! θ0 (or an EKF that linearises badly); it does not come from this model at this operating point.
#![allow(non_snake_case)]

use nalgebra::{Matrix2, RowVector2, Vector2};
use serde::{Deserialize, Serialize};

use super::{Estimate, Euler, FilterKind, ScannerFilterParams, UkfWeights};
use crate::estimation::EkfError;
use mems_core::profile::CentredGaussian;

/// What one filter step did.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct UpdateInfo {
    /// normalised innovation squared ν²/S of the update (0 if none)
    pub nis: f64,
    /// the measurement was fused
    pub fused: bool,
    /// the measurement was NaN (predict only)
    pub skipped_nan: bool,
    /// UKF: P needed symmetrising and jitter for its Cholesky factor
    pub cholesky_repair: bool,
    /// UKF: the posterior covariance was recomputed in Joseph form
    pub joseph_repair: bool,
    /// UKF: the sample was done by the EKF step
    pub ekf_fallback: bool,
}

/// The discrete process and measurement models with their precomputed constants. No state:
/// estimates go in, new estimates come out.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerModel {
    pub params: ScannerFilterParams,
    /// −Ts·k/J, 1 − Ts·b/J, Ts/(2J)
    pub(super) a21: f64,
    pub(super) a22: f64,
    pub(super) Ts_over_2J: f64,
    /// The measurement's profile ŷ(θ) = a_cir·C(θ) + b_cir: 1/θ0², a_cir·C0, a_cir·Cb + b_cir
    /// ([`capacitance`](Self::capacitance) is C itself).
    pub(super) measurement: CentredGaussian,
    /// process noise covariance (Eq. 84)
    pub Q: Matrix2<f64>,
    /// integer lag D and sub-sample rest f of the delay, d = (D + f)·Ts
    pub lag: usize,
    pub frac: f64,
    /// θ(t − f·Ts) ≈ c·x
    pub c_delay: RowVector2<f64>,
    pub weights: UkfWeights,
}

/// NaN is missing (fine), ±∞ is a fault upstream.
#[inline]
pub(super) fn check_measurement(y: f64) -> Result<(), EkfError> {
    if y.is_infinite() {
        Err(EkfError::InfiniteMeasurement { what: "y_cap", value: y })
    } else {
        Ok(())
    }
}

impl ScannerModel {
    pub fn new(params: ScannerFilterParams) -> Result<Self, String> {
        params.validate()?;
        let p = &params;
        let Ts = p.Ts;
        let (T2, T3, T4) = (Ts * Ts, Ts * Ts * Ts, Ts * Ts * Ts * Ts);
        let Q = Matrix2::new(T4 / 4.0, T3 / 2.0, T3 / 2.0, T2) * p.Q_theta;
        // d = (D + f)·Ts; a delay within 1e-9 of a whole number of samples is that number
        let ratio = p.delay / Ts;
        let nearest = ratio.round();
        let (lag, frac) = if (ratio - nearest).abs() <= 1e-9 * ratio.max(1.0) {
            (nearest as usize, 0.0)
        } else {
            (ratio.floor() as usize, ratio - ratio.floor())
        };
        let d = frac * Ts;
        let c_delay = RowVector2::new(1.0 - 0.5 * d * d * p.k / p.J, -d + 0.5 * d * d * p.b / p.J);
        let weights = UkfWeights::merwe(p.ukf_alpha, p.ukf_beta, p.ukf_kappa)
            .ok_or_else(|| format!("invalid UKF weights alpha {}, kappa {}", p.ukf_alpha, p.ukf_kappa))?;
        Ok(ScannerModel {
            params,
            a21: -Ts * p.k / p.J,
            a22: 1.0 - Ts * p.b / p.J,
            Ts_over_2J: Ts / (2.0 * p.J),
            measurement: CentredGaussian::new(p.C0, p.theta0, p.Cb).scaled(p.a_cir, p.b_cir),
            Q,
            lag,
            frac,
            c_delay,
            weights,
        })
    }

    /// The rate that advances θ: ω_k (explicit, Eq. 82) or ω_{k+1} (semi-implicit).
    #[inline]
    pub(super) fn theta_rate(&self, om: f64, om1: f64) -> f64 {
        match self.params.euler {
            Euler::Explicit => om,
            Euler::SemiImplicit => om1,
        }
    }

    /// The capacitance profile C(θ) = C0·exp(−(θ/θ0)²) + Cb of Eq. 105, with the 1/θ0² of the
    /// measurement's.
    #[inline(always)]
    pub fn capacitance_profile(&self) -> CentredGaussian {
        CentredGaussian { inv_w2: self.measurement.inv_w2, amplitude: self.params.C0, base: self.params.Cb }
    }

    /// exp(−(θ/θ0)²)
    #[inline]
    pub(super) fn gauss(&self, theta: f64) -> f64 {
        self.measurement.kernel(theta)
    }

    /// C(θ) \[F\] (Eq. 105).
    #[inline]
    pub fn capacitance(&self, theta: f64) -> f64 {
        self.capacitance_profile().value(theta)
    }

    /// C′(θ) [F/rad].
    #[inline]
    pub fn dcapacitance(&self, theta: f64) -> f64 {
        self.capacitance_profile().slope(theta)
    }

    /// C″(θ) [F/rad²].
    #[inline]
    pub fn d2capacitance(&self, theta: f64) -> f64 {
        self.capacitance_profile().curvature(theta)
    }

    /// One Euler step g(x, V) (Eq. 82).
    #[inline]
    pub fn transition(&self, x: &Vector2<f64>, v: f64) -> Vector2<f64> {
        let (th, om) = (x[0], x[1]);
        let torque = self.Ts_over_2J * v * v * self.dcapacitance(th);
        let om1 = self.a21 * th + self.a22 * om + torque;
        Vector2::new(th + self.params.Ts * self.theta_rate(om, om1), om1)
    }

    /// g(x, V) and its Jacobian G.
    #[inline]
    pub fn transition_linearized(&self, x: &Vector2<f64>, v: f64) -> (Vector2<f64>, Matrix2<f64>) {
        self.transition_linearized_with(x, v, self.gauss(x[0]))
    }

    /// The same, given e = exp(−(θ/θ0)²) at x. Always inlined: called out of line, its
    /// result came back through memory, stored piecewise and reloaded by 16-byte loads that
    /// miss the store forwarding, on the dependency chains of the filter step and of the
    /// present slide.
    #[inline(always)]
    pub(super) fn transition_linearized_with(&self, x: &Vector2<f64>, v: f64, e: f64) -> (Vector2<f64>, Matrix2<f64>) {
        let (th, om) = (x[0], x[1]);
        let v2 = self.Ts_over_2J * v * v;
        let (c1, c2) = self.capacitance_profile().slope_curvature_from_kernel(th, e);
        let Ts = self.params.Ts;
        let om1 = self.a21 * th + self.a22 * om + v2 * c1;
        let g21 = self.a21 + v2 * c2;
        (Vector2::new(th + Ts * self.theta_rate(om, om1), om1), self.jacobian_of(g21))
    }

    /// The Jacobian G of an Euler step whose ∂ω⁺/∂θ is `g21` (the rest of G is constant:
    /// explicit [[1, Ts], [g21, a]], semi-implicit [[1 + Ts·g21, Ts·a], [g21, a]], a = 1 − Ts·b/J).
    #[inline(always)]
    pub(super) fn jacobian_of(&self, g21: f64) -> Matrix2<f64> {
        let Ts = self.params.Ts;
        match self.params.euler {
            Euler::Explicit => Matrix2::new(1.0, Ts, g21, self.a22),
            Euler::SemiImplicit => Matrix2::new(1.0 + Ts * g21, Ts * self.a22, g21, self.a22),
        }
    }

    /// Predicted measurement ŷ = a_cir·C(c·x) + b_cir of the state x at the filter's time.
    #[inline]
    pub fn measure(&self, x: &Vector2<f64>) -> f64 {
        let thb = (self.c_delay * x)[(0, 0)];
        self.measurement.value(thb)
    }

    /// ŷ and its Jacobian row H = a_cir·C′(c·x)·c.
    #[inline]
    pub fn measure_linearized(&self, x: &Vector2<f64>) -> (f64, RowVector2<f64>) {
        let thb = (self.c_delay * x)[(0, 0)];
        let (yhat, dh) = self.measurement.value_and_slope(thb);
        (yhat, self.c_delay * dh)
    }

    /// One step of the filter `kind`.
    #[inline]
    pub fn step(&self, kind: FilterKind, post: &Estimate, v: f64, y: f64) -> Result<(Estimate, UpdateInfo), EkfError> {
        match kind {
            FilterKind::Ekf => self.ekf_step(post, v, y),
            FilterKind::Ukf => self.ukf_step(post, v, y),
        }
    }
}
