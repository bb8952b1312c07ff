//! Hybrid EKF of case B, the comb sensor as the filter models it: the y_cap row and the angle a detection measures ([`CrossingModel`](super::CrossingModel)).
//!
//! The y_cap row (Eq. 71), `y_cap = h_cap(θ)·ω` with `h_cap = −R_s·V_bias·dC_s/dθ`, is
//! linearised at x̂⁻ ([`CombSensorModel::y_cap_row`]) either as Table 4.1's pseudo-linear
//! `H = [0, h_cap(θ̂⁻)]` or as its full Jacobian `H = [h_cap′(θ̂⁻)·ω̂⁻, h_cap(θ̂⁻)]`,
//! `h_cap′ = −R_s·V_bias·d²C_s/dθ²` (the profile's curvature); both predict h_cap(θ̂⁻)·ω̂⁻. The
//! pseudo-linear row ignores how the gain changes with the angle error: negligible where h_cap
//! is nearly constant over the spread of θ̂, not near a sharp maximum of C_s (small θ0) with a
//! large P_θ (the tests measure it).
//!
//! Table 4.1 takes the detected instant to be the instant θ = θ_th ([`CrossingModel::Threshold`](super::CrossingModel::Threshold)).
//! The DOG detector finds the steepest rise of y_cap, which lies at θ_th only for a symmetric
//! edge (module doc of [`crate::estimation::dog`]): along a free oscillation of amplitude A,
//! θ̇² = ωn²·(A² − θ²) and θ̈ = −ωn²·θ, so
//!
//! ```text
//! ẏ = h′(θ)·θ̇² + h(θ)·θ̈ = ωn²·[h′(θ)·(A² − θ²) − h(θ)·θ]      (the same in both directions)
//! ```
//!
//! whose maximum near θ_th is the root of F(θ) = h″·(A² − θ²) − 3θ·h′ − h — for the Gaussian
//! profile and θ_th ≠ 0 it is θ_th − 3θ_th/(4 + 6A²/θ0²) to first order (−0.63 mrad at A = 0.15
//! rad, θ0 = 0.1 rad; −2.6 mrad at 0.02 rad). [`CrossingModel::PeakSlope`](super::CrossingModel::PeakSlope) fuses that angle,
//! computed from the estimator's own sensor model at the a-priori amplitude
//! A = √(θ̂⁻² + (ω̂⁻/ωn)²) (a model-based correction of the bias, not a fitted constant; the
//! residual — the smoothing of the kernel, the drive-free assumption — is what R_θ,th from
//! detection-error statistics then contains). The angle row is still H = \[1, 0\] (or
//! \[1, frac·Ts\]): the amplitude dependence of the predicted angle is weak and is not
//! linearised.
//!
//! A NaN y_cap is missing: its row is skipped (a detection in that sample is still fused) and
//! counted. A non-finite drive or an infinite y_cap is an error value.
#![allow(non_snake_case)]

use serde::{Deserialize, Serialize};

use mems_core::profile::CapacitanceProfile;
use nalgebra::{RowVector2, Vector2};

use crate::estimation::Jacobian;

/// The comb sensor as the estimator models it (SPEC §3.5: same names as CombSensor).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CombSensorModel {
    pub profile: CapacitanceProfile,
    /// feedback resistance R_s \[Ω\]
    pub R_s: f64,
    /// electrode bias V_bias \[V\]
    pub V_bias: f64,
    /// variance of the y_cap noise \[V²\]
    pub R_cap: f64,
    /// variance of the threshold-angle measurement \[rad²\]
    pub R_theta_th: f64,
}

impl CombSensorModel {
    pub fn new(
        profile: CapacitanceProfile,
        R_s: f64,
        V_bias: f64,
        R_cap: f64,
        R_theta_th: f64,
    ) -> Result<Self, String> {
        profile.validate()?;
        if !profile.theta_th().is_finite() {
            return Err(format!(
                "the comb sensor needs a profile with a threshold angle (Gaussian or logistic), not {profile:?}"
            ));
        }
        if !((R_s * V_bias).is_finite() && R_s * V_bias != 0.0) {
            return Err(format!("R_s = {R_s:e} ohm and V_bias = {V_bias:e} V must be finite and non-zero"));
        }
        for (name, r) in [("R_cap", R_cap), ("R_theta_th", R_theta_th)] {
            if !(r > 0.0 && r.is_finite()) {
                return Err(format!("{name} = {r:e} must be positive and finite"));
            }
        }
        Ok(CombSensorModel { profile, R_s, V_bias, R_cap, R_theta_th })
    }

    /// h_cap(θ) = −R_s·V_bias·dC_s/dθ \[V·s/rad\] (Eq. 71).
    #[inline]
    pub fn h_cap(&self, theta: f64) -> f64 {
        -self.R_s * self.V_bias * self.profile.eval(theta).1
    }

    /// h_cap′(θ) = −R_s·V_bias·d²C_s/dθ² \[V·s/rad²\]: ∂y_cap/∂θ = h_cap′(θ)·ω.
    #[inline]
    pub fn h_cap_slope(&self, theta: f64) -> f64 {
        -self.R_s * self.V_bias * self.profile.eval2(theta).2
    }

    /// The y_cap row linearised at the a-priori state `x` = (θ̂⁻, ω̂⁻): the predicted
    /// measurement h_cap(θ̂⁻)·ω̂⁻ and its row H, `[0, h_cap(θ̂⁻)]` (Table 4.1, [`Jacobian::PseudoLinear`])
    /// or the full Jacobian `[h_cap′(θ̂⁻)·ω̂⁻, h_cap(θ̂⁻)]` ([`Jacobian::Full`]; one profile
    /// evaluation gives both). `None` where h_cap (or, for the full form, h_cap′) is not finite.
    #[inline]
    pub fn y_cap_row(&self, x: &Vector2<f64>, jacobian: Jacobian) -> Option<(f64, RowVector2<f64>)> {
        match jacobian {
            Jacobian::PseudoLinear => {
                let h = self.h_cap(x[0]);
                h.is_finite().then(|| (h * x[1], RowVector2::new(0.0, h)))
            }
            Jacobian::Full => {
                let (_, c1, c2) = self.profile.eval2(x[0]);
                let (h, dh) = (-self.R_s * self.V_bias * c1, -self.R_s * self.V_bias * c2);
                (h.is_finite() && dh.is_finite()).then(|| (h * x[1], RowVector2::new(dh * x[1], h)))
            }
        }
    }

    /// The threshold angle θ_th \[rad\] (the value of the angle measurement).
    pub fn theta_th(&self) -> f64 {
        self.profile.theta_th()
    }

    /// The angle at which the noise-free y_cap of a free oscillation of amplitude `amp` has its
    /// steepest rise (module doc): the root near θ_th of
    /// `F(θ) = h″(θ)·(A² − θ²) − 3θ·h′(θ) − h(θ)` (the derivative of ẏ/ωn² = h′·(A² − θ²) − h·θ),
    /// by the secant method from θ_th and 0.75·θ_th (h″ by a central difference of h′ with
    /// δ = 1e-7 rad). Returns θ_th if A ≤ 2|θ_th|, if the iteration does not converge to a point
    /// within A/2 of θ_th, or if anything is not finite. O(1), no allocation.
    pub fn detection_angle(&self, amp: f64) -> f64 {
        let th = self.theta_th();
        if !(amp.is_finite() && amp > 2.0 * th.abs()) {
            return th;
        }
        let k = -self.R_s * self.V_bias;
        let a2 = amp * amp;
        let d = 1e-7;
        let F = |t: f64| {
            let (_, c1, c2) = self.profile.eval2(t);
            let h2 = k * (self.profile.eval2(t + d).2 - self.profile.eval2(t - d).2) / (2.0 * d);
            h2 * (a2 - t * t) - 3.0 * t * k * c2 - k * c1
        };
        let (mut t0, mut t1) = (th, if th != 0.0 { 0.75 * th } else { 1e-6 });
        let (mut f0, mut f1) = (F(t0), F(t1));
        for _ in 0..30 {
            if f1 == f0 || !(f0.is_finite() && f1.is_finite()) {
                break;
            }
            let t2 = t1 - f1 * (t1 - t0) / (f1 - f0);
            t0 = t1;
            f0 = f1;
            t1 = t2;
            f1 = F(t1);
            if (t1 - t0).abs() <= 1e-13 + 1e-10 * t1.abs() {
                break;
            }
        }
        if t1.is_finite() && (t1 - th).abs() < 0.5 * amp {
            t1
        } else {
            th
        }
    }
}
