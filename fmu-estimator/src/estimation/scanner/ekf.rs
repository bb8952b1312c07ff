//! Scanner EKF/UKF of case C: eKF (Algorithm 1).
//!
//! One step j: `x⁻ = g(x̂_{j−1}, V_{j−1})`, `P⁻ = G·P·Gᵀ + Q`; then the scalar update with
//! `H` above in Joseph form ([`crate::estimation::scalar_update_joseph`]).
#![allow(non_snake_case)]

use nalgebra::Vector2;

use super::model::check_measurement;
use super::{Estimate, ScannerModel, UpdateInfo};
use crate::estimation::{check_estimate, scalar_update_joseph, symmetrize, EkfError};

impl ScannerModel {
    /// EKF prediction over one sample with the drive V at its start (Algorithm 1, step 1).
    #[inline]
    pub fn ekf_predict(&self, est: &Estimate, v: f64) -> Estimate {
        let (x, G) = self.transition_linearized(&est.x, v);
        Estimate { x, P: symmetrize(&(G * est.P * G.transpose() + self.Q)) }
    }

    /// EKF update of the prior with y (Algorithm 1, steps 2–3), Joseph form. NaN y: the prior,
    /// `skipped_nan`.
    #[inline]
    pub fn ekf_update(&self, prior: &Estimate, y: f64) -> Result<(Estimate, UpdateInfo), EkfError> {
        let mut info = UpdateInfo::default();
        if y.is_nan() {
            info.skipped_nan = true;
            return Ok((*prior, info));
        }
        let (yhat, H) = self.measure_linearized(&prior.x);
        let (post, nis) = scalar_update_joseph(prior, &H, y - yhat, self.params.R, "y_cap")?;
        check_estimate(&post, "the EKF update")?;
        info.nis = nis;
        info.fused = true;
        Ok((post, info))
    }

    /// One EKF step from the posterior at t_{j−1}: predict with V_{j−1}, update with y (the
    /// measurement that reflects t_j).
    #[inline]
    pub fn ekf_step(&self, post: &Estimate, v: f64, y: f64) -> Result<(Estimate, UpdateInfo), EkfError> {
        let mut xi = Vector2::zeros();
        self.ekf_step_xi(post, v, y, &mut xi)
    }

    /// [`ekf_step`](Self::ekf_step) that also writes the prior mean g(x⁺, V) into `xi`.
    #[inline(always)]
    pub(super) fn ekf_step_xi(
        &self,
        post: &Estimate,
        v: f64,
        y: f64,
        xi: &mut Vector2<f64>,
    ) -> Result<(Estimate, UpdateInfo), EkfError> {
        let (est, info, _) = self.ekf_step_from_kernel(post, self.gauss(post.x[0]), v, y, xi)?;
        Ok((est, info))
    }

    /// [`ekf_step_xi`](Self::ekf_step_xi) given the kernel `e` = exp(−(θ/θ0)²) at the
    /// posterior's angle θ = post.x\[0\] (the streaming filter carries it from sample to sample
    /// instead of calling `exp`). Also returns an anchor (θ_a, e_a): the kernel e_a at an angle
    /// θ_a near the new posterior's (the measured angle c·x⁻, whose kernel the update computes
    /// anyway), from which the next sample's kernel is moved by
    /// [`CentredGaussian::kernel_moved`](mems_core::profile::CentredGaussian::kernel_moved).
    /// With e = `gauss(θ)` the estimate is bit for bit `ekf_step_xi`'s.
    #[inline(always)]
    pub(super) fn ekf_step_from_kernel(
        &self,
        post: &Estimate,
        e: f64,
        v: f64,
        y: f64,
        xi: &mut Vector2<f64>,
    ) -> Result<(Estimate, UpdateInfo, (f64, f64)), EkfError> {
        check_measurement(y)?;
        // = ekf_predict then ekf_update, sharing exp(−(θ/θ0)²) between them
        let th = post.x[0];
        let (x, G) = self.transition_linearized_with(&post.x, v, e);
        *xi = x;
        let prior = Estimate { x, P: symmetrize(&(G * post.P * G.transpose() + self.Q)) };
        let mut info = UpdateInfo::default();
        if y.is_nan() {
            check_estimate(&prior, "the EKF prediction")?;
            info.skipped_nan = true;
            return Ok((prior, info, (th, e)));
        }
        // (with a measurement, a bad prior shows as S ≤ 0 or in the posterior's check)
        let thb = (self.c_delay * x)[(0, 0)];
        let m = &self.measurement;
        // the term a·e·z and the kernel e·z at θ_b, moved from θ's (one series: inlined, the
        // two share it)
        let (eb, ez) = (m.term_moved(e, th, thb), m.kernel_moved(e, th, thb));
        let H = self.c_delay * m.slope_of_term(thb, eb);
        let (post, nis) = scalar_update_joseph(&prior, &H, y - (eb + m.base), self.params.R, "y_cap")?;
        check_estimate(&post, "the EKF update")?;
        info.nis = nis;
        info.fused = true;
        Ok((post, info, (thb, ez)))
    }
}
