//! Estimation cores: discrete (extended) Kalman filters with static sizes. Pure math: no FMI
//! types; the FMUs in [`crate::fmus`] map their variables onto these.
//!
//! Conventions (after strawlab/adskalman-rs):
//! - the process model, the observation model and the filter are separate values; the filter
//!   holds no hidden state: a [`StateAndCovariance`] goes in, a new one comes out;
//! - covariance updates are in Joseph form, `P⁺ = (I − K·H)·P⁻·(I − K·H)ᵀ + K·R·Kᵀ`, which keeps
//!   `P⁺` symmetric positive semi-definite for any gain, not only the optimal one;
//! - a NaN measurement is missing (skipped and counted); a non-finite result or a covariance that
//!   is no longer positive definite is an [`EkfError`] value, never a panic;
//! - static sizes (nalgebra `SMatrix`/`SVector`): nothing is allocated per step.
//!
//! - [`stage_ekf`]: case A, the micro-stage tilt EKF (SPEC §4.1–4.3).
//! - [`dog`]: case B, the derivative-of-Gaussian threshold-crossing detector (offline and causal
//!   O(1) streaming forms, non-maximum suppression, Canny's timing variance; SPEC §5.3).
//! - [`hybrid_ekf`]: case B, the hybrid EKF of Table 4.1 with late crossings fused at their
//!   instant by re-filtering (SPEC §5.1–5.4).
//! - [`scanner`]: case C, EKF and UKF of the shared-electrode scanner (SPEC §6.1–6.4).
//! - [`period_metrics`]: case C per-period amplitude and phase, for estimates and truth (SPEC §6.4).
#![allow(non_snake_case)]

use std::fmt;

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

pub mod dog;
pub mod hybrid_ekf;
pub mod period_metrics;
pub mod scanner;
pub mod stage_ekf;

/// A Gaussian estimate: mean `x` and covariance `P` (units of the state, squared).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateAndCovariance<const N: usize> {
    pub x: SVector<f64, N>,
    pub P: SMatrix<f64, N, N>,
}

impl<const N: usize> StateAndCovariance<N> {
    pub fn new(x: SVector<f64, N>, P: SMatrix<f64, N, N>) -> Self {
        StateAndCovariance { x, P }
    }

    /// An estimate read back from untrusted bytes (an FMU state) is one a filter can hold:
    /// every entry finite, variances non-negative, `P` symmetric to rounding (1e-9 of its
    /// diagonal). Positive definiteness is the filters' own check at their next step.
    pub fn check_restored(&self, what: &str) -> Result<(), String> {
        mems_core::state_check::all_finite(&format!("{what}.x"), self.x.iter())?;
        mems_core::state_check::all_finite(&format!("{what}.P"), self.P.iter())?;
        for i in 0..N {
            if self.P[(i, i)] < 0.0 {
                return Err(format!("{what}: variance P[{i}][{i}] = {:e} is negative", self.P[(i, i)]));
            }
            for j in 0..i {
                let tol = 1e-9 * (self.P[(i, i)] + self.P[(j, j)]);
                if (self.P[(i, j)] - self.P[(j, i)]).abs() > tol {
                    return Err(format!(
                        "{what}: P is not symmetric (P[{i}][{j}] = {:e}, P[{j}][{i}] = {:e})",
                        self.P[(i, j)],
                        self.P[(j, i)]
                    ));
                }
            }
        }
        Ok(())
    }

    /// Normalised estimation error squared `eᵀ·P⁻¹·e`, `e = truth − x` (NEES; χ² with N degrees
    /// of freedom for a consistent filter). NaN if `P` is not invertible.
    pub fn nees(&self, truth: &SVector<f64, N>) -> f64 {
        let e = truth - self.x;
        match self.P.cholesky() {
            Some(c) => {
                let z = c.l().solve_lower_triangular(&e).unwrap_or_else(|| SVector::repeat(f64::NAN));
                z.norm_squared()
            }
            None => f64::NAN,
        }
    }
}

/// A two-state estimate: angle \[rad\] and angular velocity \[rad/s\] with their covariance.
pub type Estimate = StateAndCovariance<2>;

/// Which linearisation of a measurement `y = g(θ)·ω` — a state-dependent gain times the
/// angular velocity, the capacitive readout of cases A (`g = η·C′`) and B (`g = h_cap`) — an
/// update uses. Both linearise at the a-priori estimate x̂⁻ and predict `ŷ = g(θ̂⁻)·ω̂⁻` (the
/// pseudo-linear row makes `H·x̂⁻` that prediction, so `y − H·x̂⁻` is the innovation either way).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Jacobian {
    /// `H = [0, g(θ̂⁻)]`: the dissertation's form (Eq. 50 in case A, Table 4.1 in case B).
    #[default]
    PseudoLinear,
    /// `H = [g′(θ̂⁻)·ω̂⁻, g(θ̂⁻)]`: the Jacobian of g(θ)·ω.
    Full,
}

/// The a-priori state at the start time: the rows `theta_init`, `omega_init`, `P_theta_init`,
/// `P_omega_init` (uncorrelated).
/// The a-priori state of a two-state estimator at its first sample (uncorrelated), as the FMUs
/// take it: `theta_init`, `omega_init`, `P_theta_init`, `P_omega_init`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InitialState {
    pub theta: f64,
    pub omega: f64,
    pub P_theta: f64,
    pub P_omega: f64,
}

impl InitialState {
    pub fn estimate(&self) -> Estimate {
        Estimate::new(Vector2::new(self.theta, self.omega), Matrix2::new(self.P_theta, 0.0, 0.0, self.P_omega))
    }

    /// Both variances positive; the message names the variable and its value.
    pub fn validate(&self) -> Result<(), String> {
        use mems_core::state_check::ensure;
        ensure(self.P_theta > 0.0, || format!("P_theta_init = {:e} rad2 must be positive", self.P_theta))?;
        ensure(self.P_omega > 0.0, || format!("P_omega_init = {:e} rad2/s2 must be positive", self.P_omega))
    }
}

/// Why a filter step failed. The step that returns it has changed nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EkfError {
    /// The innovation variance `S = H·P·Hᵀ + R` of a scalar update (measurement `what`) is not a
    /// positive finite number.
    InnovationVariance { what: &'static str, S: f64 },
    /// A state or covariance entry is not finite after `after`.
    NonFinite { after: &'static str },
    /// The covariance is no longer positive definite after `after` (its smallest diagonal
    /// entry and, for N ≤ 2, its determinant, for the message; NaN for larger N).
    NotPositiveDefinite { after: &'static str, min_diag: f64, det: f64 },
    /// The measurement model `what` is undefined at the linearisation point (`value`, e.g. an
    /// angle at which the capacitor plates would touch).
    OutsideMeasurementDomain { what: &'static str, value: f64 },
    /// A measurement is ±∞ (NaN is a missing sample and is skipped; infinity is a fault upstream).
    InfiniteMeasurement { what: &'static str, value: f64 },
}

impl fmt::Display for EkfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EkfError::InnovationVariance { what, S } => {
                write!(f, "innovation variance S = H*P*H' + R = {S:e} of {what} is not positive and finite")
            }
            EkfError::NonFinite { after } => write!(f, "state or covariance not finite after {after}"),
            EkfError::NotPositiveDefinite { after, min_diag, det } => write!(
                f,
                "covariance lost positive definiteness after {after} (smallest variance {min_diag:e}, determinant {det:e})"
            ),
            EkfError::OutsideMeasurementDomain { what, value } => {
                write!(f, "the measurement model of {what} is undefined at the a-priori angle {value:e} rad (plates touch)")
            }
            EkfError::InfiniteMeasurement { what, value } => write!(f, "measurement {what} = {value} is not finite"),
        }
    }
}

impl std::error::Error for EkfError {}

/// Replaces `P` by `(P + Pᵀ)/2` (removes the rounding asymmetry of the products).
#[inline]
pub fn symmetrize<const N: usize>(P: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (P + P.transpose()) * 0.5
}

/// `Ok` if every entry of `est` is finite and `P` is positive definite (2×2: Sylvester's
/// criterion `P₀₀ > 0, det P > 0`; larger: a Cholesky factorisation exists).
///
/// Up to 2×2 the test is always inlined and the error built out of line: called out of line
/// on every filter step, it made the caller spill and reload every live register around the
/// call (no callee-saved floating-point registers in the x86-64 SysV ABI).
#[inline(always)]
pub fn check_estimate<const N: usize>(est: &StateAndCovariance<N>, after: &'static str) -> Result<(), EkfError> {
    if N > 2 {
        return check_estimate_general(est, after);
    }
    let P = &est.P;
    let finite = est.x.iter().all(|v| v.is_finite()) && P.iter().all(|v| v.is_finite());
    let det = if N == 1 { P[(0, 0)] } else { P[(0, 0)] * P[(1, 1)] - P[(0, 1)] * P[(1, 0)] };
    if finite && P[(0, 0)] > 0.0 && det > 0.0 {
        Ok(())
    } else {
        check_estimate_general(est, after)
    }
}

/// [`check_estimate`] in full (any size; the error with its details).
#[cold]
#[inline(never)]
fn check_estimate_general<const N: usize>(est: &StateAndCovariance<N>, after: &'static str) -> Result<(), EkfError> {
    if !(est.x.iter().all(|v| v.is_finite()) && est.P.iter().all(|v| v.is_finite())) {
        return Err(EkfError::NonFinite { after });
    }
    let P = &est.P;
    let det = match N {
        1 => P[(0, 0)],
        2 => P[(0, 0)] * P[(1, 1)] - P[(0, 1)] * P[(1, 0)],
        _ => f64::NAN, // not needed: the Cholesky factorisation decides
    };
    let pd = if N <= 2 { P[(0, 0)] > 0.0 && det > 0.0 } else { P.cholesky().is_some() };
    if pd {
        Ok(())
    } else {
        Err(EkfError::NotPositiveDefinite { after, min_diag: P.diagonal().min(), det })
    }
}

/// Fuses one scalar measurement with the linearised model `y ≈ ŷ + H·(x − x̄)`, given its
/// innovation `nu` `= y − ŷ − H·(x − x̄)` at the current estimate `x` and its noise variance `R`:
///
/// ```text
/// S = H·P·Hᵀ + R,   K = P·Hᵀ / S,   x⁺ = x + K·ν,
/// P⁺ = (I − K·H)·P·(I − K·H)ᵀ + K·R·Kᵀ   (Joseph form),   NIS = ν² / S.
/// ```
///
/// Returns the new estimate and the NIS. Positive definiteness of `P⁺` is the caller's check
/// (once after all scalar updates of a sample is enough; see [`check_estimate`]).
#[inline(always)]
pub fn scalar_update_joseph<const N: usize>(
    est: &StateAndCovariance<N>,
    H: &SMatrix<f64, 1, N>,
    nu: f64,
    R: f64,
    what: &'static str,
) -> Result<(StateAndCovariance<N>, f64), EkfError> {
    let PHt: SVector<f64, N> = est.P * H.transpose();
    let S = (H * PHt)[(0, 0)] + R;
    if !(S > 0.0 && S.is_finite()) {
        return Err(EkfError::InnovationVariance { what, S });
    }
    let K = PHt / S;
    let x = est.x + K * nu;
    let A = SMatrix::<f64, N, N>::identity() - K * H;
    let P = A * est.P * A.transpose() + K * K.transpose() * R;
    Ok((StateAndCovariance { x, P: symmetrize(&P) }, nu * nu / S))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, RowVector2, Vector2};

    #[test]
    fn scalar_update_matches_textbook_form_and_is_joseph_stable() {
        let est = StateAndCovariance::new(Vector2::new(0.3, -1.0), Matrix2::new(2.0, 0.3, 0.3, 0.5));
        let H = RowVector2::new(0.7, -1.3);
        let (R, nu) = (0.2, 0.4);
        let (u, nis) = scalar_update_joseph(&est, &H, nu, R, "test").expect("valid update");
        // textbook: S, K, P⁺ = (I − K H) P⁻ (equal to the Joseph form for the optimal gain)
        let S = (H * est.P * H.transpose())[(0, 0)] + R;
        let K = est.P * H.transpose() / S;
        let P_ref = (Matrix2::identity() - K * H) * est.P;
        assert!((u.P - P_ref).abs().max() < 1e-14, "{} vs {}", u.P, P_ref);
        assert!((u.x - (est.x + K * nu)).abs().max() < 1e-15);
        assert!((nis - nu * nu / S).abs() < 1e-15);
        assert_eq!(u.P, u.P.transpose());
        check_estimate(&u, "test").expect("positive definite");
    }

    #[test]
    fn errors_are_values() {
        let est = StateAndCovariance::new(Vector2::zeros(), Matrix2::new(1.0, 0.0, 0.0, -1.0));
        let H = RowVector2::new(0.0, 1.0);
        // S = −1 + 0.5 < 0
        let e = scalar_update_joseph(&est, &H, 1.0, 0.5, "ch").expect_err("must fail");
        assert!(matches!(e, EkfError::InnovationVariance { what: "ch", .. }), "{e}");
        assert!(matches!(
            check_estimate(&est, "x").expect_err("must fail"),
            EkfError::NotPositiveDefinite { after: "x", .. }
        ));
        let bad = StateAndCovariance::new(Vector2::new(f64::NAN, 0.0), Matrix2::identity());
        assert!(matches!(check_estimate(&bad, "x").expect_err("must fail"), EkfError::NonFinite { .. }));
        // nees of a 2-D standard normal error e = (1, 2), P = I: 5
        let ok = StateAndCovariance::new(Vector2::zeros(), Matrix2::identity());
        assert!((ok.nees(&Vector2::new(1.0, 2.0)) - 5.0).abs() < 1e-15);
        assert!(est.nees(&Vector2::new(1.0, 2.0)).is_nan());
    }
}
