//! Hybrid EKF of case B: the fast path of the common sample ([`ThresholdModel::step`]).
//!
//! Almost every sample of case B is the same computation: the Gaussian comb profile, a finite
//! y_cap, no crossing to fuse. [`ThresholdModel::try_step_hot`] does that sample as one
//! straight-line computation in scalars, on the three entries of the symmetric covariances:
//!
//! ```text
//! u = (θ̂⁻ − θ_th)/θ0,  e = exp(−u²),  h = k_h·u·e  (= h_cap(θ̂⁻), k_h = 2·R_s·V_bias·C0/θ0)
//! H = [h₁, h],  h₁ = 0 (pseudo-linear) or k_h/θ0·(1 − 2u²)·e·ω̂⁻ (full Jacobian)
//! a = P⁻₀₀·h₁ + P⁻₀₁·h,  b = P⁻₀₁·h₁ + P⁻₁₁·h,  S = h₁·a + h·b + R_cap,  ν = y − h·ω̂⁻
//! x̂⁺ = x̂⁻ + (a, b)·ν/S,  P⁺ = P⁻ − (a, b)ᵀ(a, b)/S,  NIS = ν²/S
//! x̂⁻(t_{k+1}) = Φ·x̂⁺ + Γ·a_dr(θ̂⁺, V),  P⁻(t_{k+1}) = G·P⁺·Gᵀ + diag(Q_θ, Q_ω)
//! ```
//!
//! — the same filter as the general step ([`ThresholdModel::step_general`]) in cheaper forms:
//! the covariance update in the simple form P⁻ − K·(P⁻Hᵀ)ᵀ, which is the Joseph form's matrix
//! for the optimal gain; multiplications by 1/θ0 instead of divisions; the exponentials by
//! [`exp_poly`](mems_core::profile::exp_poly) (inlined, within one ulp of libm) instead of libm calls, whose latency sat on
//! the filter's chain of dependent operations and whose calls spilled every live register.
//! So the estimates differ from the general step's in the last digits (tested: relative
//! 1e-12 in x, P and NIS over whole records, both Jacobians, both discretisations, with and
//! without drive).
//!
//! Every check of the general step is folded into one test at the end (one sum of every
//! output, finite exactly when s − s = 0; then S > 0 and both covariances positive definite by
//! Sylvester's criterion), and nothing is committed before it: anything else (a NaN or
//! infinite y_cap, a non-finite drive, an undefined measurement, a covariance that is not
//! positive definite, an a-priori covariance that is not exactly symmetric, another profile, a
//! crossing to fuse) makes the fast path decline, and
//! the general step decides, with its error if there is one.
#![allow(non_snake_case)]

use mems_core::fma::{all_finite, MulAdd};
use mems_core::profile::{exp_poly_with, exp_series_with, CapacitanceProfile, EXP_SERIES_RANGE};
use nalgebra::{Matrix2, Vector2};

use super::{Estimate, ThresholdModel, UpdateInfo};
use crate::estimation::Jacobian;

/// One sample by the fast path: the posterior x̂⁺(t_k), the prior x̂⁻(t_{k+1}), what the update
/// did, and (for [`ThresholdModel::try_step_carried`]) the comb kernel exp(−u²) at the new prior's
/// angle.
#[derive(Clone, Copy, Debug)]
pub(super) struct HotStep {
    pub(super) post: Estimate,
    pub(super) next: Estimate,
    pub(super) info: UpdateInfo,
    pub(super) kernel_next: f64,
}

impl ThresholdModel {
    /// The comb profile's (C0, θ0, θ_th) if it is the Gaussian the fast path evaluates.
    #[inline(always)]
    fn hot_profile(&self) -> Option<(f64, f64, f64)> {
        match self.sensor.profile {
            CapacitanceProfile::Gaussian { c0, theta0, theta_th, .. } => Some((c0, theta0, theta_th)),
            _ => None,
        }
    }

    /// The comb kernel exp(−u²), u = (θ − θ_th)/θ0, at the angle of `prior` (the one a
    /// [`try_step_carried`](Self::try_step_carried) sequence starts from), if the fast path
    /// applies to this profile.
    #[inline(always)]
    pub(super) fn hot_kernel<A: MulAdd>(&self, prior: &Estimate) -> Option<f64> {
        let (_, theta0, theta_th) = self.hot_profile()?;
        let u = (prior.x[0] - theta_th) * (1.0 / theta0);
        Some(exp_poly_with::<A>(-(u * u)))
    }

    /// The sample without a crossing by the fast path (module doc), or `None` if it declines.
    #[inline(always)]
    pub(super) fn try_step_hot<A: MulAdd>(
        &self,
        prior: &Estimate,
        v: f64,
        y: f64,
    ) -> Option<(Estimate, Estimate, UpdateInfo)> {
        let kernel = self.hot_kernel::<A>(prior)?;
        let s = match self.jacobian {
            Jacobian::PseudoLinear => self.step_hot::<A, false, false>(prior, kernel, v, y),
            Jacobian::Full => self.step_hot::<A, true, false>(prior, kernel, v, y),
        }?;
        Some((s.post, s.next, s.info))
    }

    /// [`try_step_hot`](Self::try_step_hot) from a prior whose kernel the previous step computed
    /// (`kernel`), which computes the kernel at its own new prior: a sequence of samples (the
    /// late fusion's re-filtering) then has no exponential of a sample's result on its chain of
    /// dependent operations. Without drive the new prior's angle is θ̂⁻ₙ = d + c·ν/S with
    /// d = (Φ·x̂⁻)₀ known before the update, so its kernel is
    ///
    /// ```text
    /// exp(−(α + β)²) = exp(−α²)·exp(−(2α + β)·β),   α = (d − θ_th)/θ0,  β = (c/θ0)·ν/S
    /// ```
    ///
    /// — the first factor off the chain, the second by [`exp_series_with`] while its exponent is
    /// within [`EXP_SERIES_RANGE`] (the update's correction is small), else (and with drive) the
    /// kernel at the new prior by [`exp_poly_with`]. Within a few ulp of the kernel at the new
    /// prior's angle either way (tested).
    #[inline(always)]
    pub(super) fn try_step_carried<A: MulAdd>(&self, prior: &Estimate, kernel: f64, v: f64, y: f64) -> Option<HotStep> {
        match self.jacobian {
            Jacobian::PseudoLinear => self.step_hot::<A, false, true>(prior, kernel, v, y),
            Jacobian::Full => self.step_hot::<A, true, true>(prior, kernel, v, y),
        }
    }

    #[inline(always)]
    fn step_hot<A: MulAdd, const FULL: bool, const CARRY: bool>(
        &self,
        prior: &Estimate,
        e: f64,
        v: f64,
        y: f64,
    ) -> Option<HotStep> {
        let (c0, theta0, theta_th) = self.hot_profile()?;
        // constants of the model (the re-filtering loop computes them once)
        let inv0 = 1.0 / theta0;
        let kh = 2.0 * (self.sensor.R_s * self.sensor.V_bias) * c0 * inv0;
        let (th, om) = (prior.x[0], prior.x[1]);
        let (p00, p01, p11) = (prior.P[(0, 0)], prior.P[(0, 1)], prior.P[(1, 1)]);
        // update (Table 4.1 steps 2–4); e = exp(−u²)
        let u = (th - theta_th) * inv0;
        let h = (kh * u) * e;
        let (a, b, S) = if FULL {
            let h1 = ((kh * inv0) * A::ma(-2.0 * u, u, 1.0) * e) * om;
            let (a, b) = (A::ma(p00, h1, p01 * h), A::ma(p01, h1, p11 * h));
            (a, b, A::ma(h1, a, A::ma(h, b, self.sensor.R_cap)))
        } else {
            let (a, b) = (p01 * h, p11 * h);
            (a, b, A::ma(h, b, self.sensor.R_cap))
        };
        let nu = A::ma(-h, om, y);
        let q = nu / S;
        let inv_s = 1.0 / S;
        let (t1, w1) = (A::ma(a, q, th), A::ma(b, q, om));
        let (ka, kb) = (a * inv_s, b * inv_s);
        let (q00, q01, q11) = (A::ma(-ka, a, p00), A::ma(-ka, b, p01), A::ma(-kb, b, p11));
        let nis = nu * q;
        // prediction (Table 4.1 step 1)
        let pm = &self.process;
        let (Phi, Gm) = (&pm.Phi, &pm.Gamma);
        let (mut g00, g01, mut g10, g11) = (Phi[(0, 0)], Phi[(0, 1)], Phi[(1, 0)], Phi[(1, 1)]);
        // without drive x̂⁻(t_{k+1}) = Φ·x̂⁻ + (Φ·(a, b))·ν/S: one multiply-add after the division
        // on the chain from one sample's angle to the next (Φ·x̂⁺ needed three)
        let (d0, cg) = (A::ma(g00, th, g01 * om), A::ma(g00, a, g01 * b));
        let (mut t2, mut w2) = (A::ma(cg, q, d0), A::ma(A::ma(g10, a, g11 * b), q, A::ma(g10, th, g11 * om)));
        let mut kernel_next = f64::NAN;
        if CARRY && v == 0.0 {
            // the kernel at t2 = d0 + cg·q (try_step_carried)
            let (alpha, cq) = ((d0 - theta_th) * inv0, cg * inv0);
            let beta = cq * q;
            let x = -(A::ma(cq, q, 2.0 * alpha) * beta);
            kernel_next = if x.abs() <= EXP_SERIES_RANGE {
                exp_poly_with::<A>(-(alpha * alpha)) * exp_series_with::<A>(x)
            } else {
                let un = (t2 - theta_th) * inv0;
                exp_poly_with::<A>(-(un * un))
            };
        }
        if v != 0.0 {
            let d = &pm.params;
            let inv_dr = 1.0 / d.theta0_dr;
            let kv = v * v / (2.0 * d.J) * d.cdr0;
            let ud = t1 * inv_dr;
            let ed = exp_poly_with::<A>(-(ud * ud));
            let acc = (kv * (-2.0 * inv_dr)) * ud * ed;
            let da = (kv * (inv_dr * inv_dr)) * A::ma(4.0 * ud, ud, -2.0) * ed;
            // the drive is evaluated at the posterior angle: Φ·x̂⁺ + Γ·a_dr
            t2 = A::ma(Gm[0], acc, A::ma(g00, t1, g01 * w1));
            w2 = A::ma(Gm[1], acc, A::ma(g10, t1, g11 * w1));
            g00 = A::ma(Gm[0], da, g00);
            g10 = A::ma(Gm[1], da, g10);
            if CARRY {
                let un = (t2 - theta_th) * inv0;
                kernel_next = exp_poly_with::<A>(-(un * un));
            }
        }
        let (m00, m01) = (A::ma(g00, q00, g01 * q01), A::ma(g00, q01, g01 * q11));
        let (m10, m11) = (A::ma(g10, q00, g11 * q01), A::ma(g10, q01, g11 * q11));
        let r00 = A::ma(m00, g00, A::ma(m01, g01, pm.Q_theta));
        let r01 = A::ma(m00, g10, m01 * g11);
        let r11 = A::ma(m10, g10, A::ma(m11, g11, pm.Q_omega));
        // every check of the general step at once (module doc)
        // (a NaN carried kernel: the next step's outputs are NaN, and it declines)
        let ok = all_finite([t1, w1, q00, q01, q11, t2, w2, r00, r01, r11, S, nis])
            && S > 0.0
            && prior.P[(1, 0)] == p01
            && q00 > 0.0
            && A::ma(q00, q11, -(q01 * q01)) > 0.0
            && r00 > 0.0
            && A::ma(r00, r11, -(r01 * r01)) > 0.0;
        if !ok {
            return None;
        }
        let post = Estimate { x: Vector2::new(t1, w1), P: Matrix2::new(q00, q01, q01, q11) };
        let next = Estimate { x: Vector2::new(t2, w2), P: Matrix2::new(r00, r01, r01, r11) };
        let info = UpdateInfo { nis, fused_y: true, fused_theta: false, skipped_nan: false };
        Some(HotStep { post, next, info, kernel_next })
    }
}
