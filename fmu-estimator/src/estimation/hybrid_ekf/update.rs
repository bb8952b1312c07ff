//! Hybrid EKF of case B, one sample of Table 4.1: measurements (Eq. 71, Table 4.1).
//!
//! ```text
//! y_cap = h_cap(θ)·ω + v,   h_cap(θ) = −R_s·V_bias·dC_s/dθ,   v ~ N(0, R_cap)
//! no detection:  Y = y_cap,          H = [0, h_cap(θ̂⁻)],                  R = R_cap
//! detection:     Y = [θ_th, y_cap],  H = [[1, 0], [0, h_cap(θ̂⁻)]],       R = diag(R_θ,th, R_cap)
//! ```
//!
//! (the pseudo-linear H of Table 4.1: `H·x̂⁻` is the predicted measurement;
//! [`Jacobian::PseudoLinear`], the default). [`Jacobian::Full`] replaces the y_cap row by the
//! Jacobian of h_cap(θ)·ω, `[h_cap′(θ̂⁻)·ω̂⁻, h_cap(θ̂⁻)]` (in both cases, and in every sample the
//! late fusion re-filters), with the same predicted measurement h_cap(θ̂⁻)·ω̂⁻. The two rows are
//! fused as sequential scalar Joseph updates, both linearised at x̂⁻ — algebraically the joint
//! update of Table 4.1 (tested, both forms): the y_cap row's innovation is
//! `y − h_cap(θ̂⁻)·ω̂⁻ − H·(x̂ − x̂⁻)` at the running estimate x̂. [`CrossingFusion::SubSample`] optionally uses the detector's
//! sub-sample fraction: the crossing is at t_c = (k + frac)·Ts, so θ(t_c) ≈ θ_k + ω_k·frac·Ts =
//! θ_th, i.e. the angle row becomes H = \[1, frac·Ts\] (still linear and exact to first order).
//!
//! # One sample
//!
//! Sample k consumes v_k and y_k at t_k: `x̂⁻(t_k) ──update(y_k [, θ_th])──► x̂⁺(t_k)
//! ──predict(v_k)──► x̂⁻(t_{k+1})` (as in case A; Table 4.1 writes the prediction first).
#![allow(non_snake_case)]

use mems_core::fma::{MulAdd, Separate};
use nalgebra::{RowVector2, Vector2};
use serde::{Deserialize, Serialize};

use super::{CombSensorModel, Estimate, ProcessModel};
use crate::estimation::dog::Detection;
use crate::estimation::{check_estimate, scalar_update_joseph, EkfError, Jacobian};

/// Which angle row a detection contributes (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum CrossingFusion {
    /// Table 4.1: θ_k = θ_th at the crossing's sample, H = \[1, 0\].
    #[default]
    AtSample,
    /// θ_k + ω_k·frac·Ts = θ_th with the detector's sub-sample fraction, H = \[1, frac·Ts\].
    SubSample,
}

/// What one measurement update did.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct UpdateInfo {
    /// NIS summed over the fused rows (= νᵀ·S⁻¹·ν of the joint update)
    pub nis: f64,
    /// the y_cap row was fused
    pub fused_y: bool,
    /// a threshold crossing was fused
    pub fused_theta: bool,
    /// y_cap was NaN (skipped)
    pub skipped_nan: bool,
}

/// Which angle a detection is taken to measure (module doc, "The angle a detection measures").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum CrossingModel {
    /// Table 4.1: the detected instant is the instant the angle equals θ_th.
    #[default]
    Threshold,
    /// The detected instant is where the noise-free dy_cap/dt of a free oscillation of the
    /// a-priori amplitude peaks ([`CombSensorModel::detection_angle`]); = θ_th for a symmetric edge.
    PeakSlope,
}

/// Process and measurement model; no state of its own.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThresholdModel {
    pub process: ProcessModel,
    pub sensor: CombSensorModel,
    pub fusion: CrossingFusion,
    #[serde(default)]
    pub crossing: CrossingModel,
    /// the linearisation of the y_cap row (module doc)
    #[serde(default)]
    pub jacobian: Jacobian,
}

impl ThresholdModel {
    /// The model of Table 4.1: crossing angle θ_th ([`CrossingModel::Threshold`]), pseudo-linear
    /// y_cap row ([`Jacobian::PseudoLinear`]).
    pub fn new(process: ProcessModel, sensor: CombSensorModel, fusion: CrossingFusion) -> Self {
        ThresholdModel { process, sensor, fusion, crossing: CrossingModel::Threshold, jacobian: Jacobian::PseudoLinear }
    }

    /// The same model with another crossing-angle model.
    pub fn with_crossing(mut self, crossing: CrossingModel) -> Self {
        self.crossing = crossing;
        self
    }

    /// The same model with another linearisation of the y_cap row.
    pub fn with_jacobian(mut self, jacobian: Jacobian) -> Self {
        self.jacobian = jacobian;
        self
    }

    /// The angle a detection at the a-priori state `x` measures \[rad\].
    #[inline]
    pub fn crossing_angle(&self, x: &Vector2<f64>) -> f64 {
        match self.crossing {
            CrossingModel::Threshold => self.sensor.theta_th(),
            CrossingModel::PeakSlope => {
                let wn = self.process.params().omega_n;
                let a2 = x[0] * x[0] + (x[1] / wn) * (x[1] / wn);
                self.sensor.detection_angle(a2.sqrt())
            }
        }
    }

    /// Table 4.1 steps 2–4 at one sample: `crossing = Some(frac)` if a threshold crossing is
    /// fused here (at `index + frac`). Returns the posterior, checked finite and positive definite.
    /// The rare crossing fusion is out of line (`fuse_crossing`).
    #[inline]
    pub fn update(&self, prior: &Estimate, y: f64, crossing: Option<f64>) -> Result<(Estimate, UpdateInfo), EkfError> {
        if y.is_infinite() {
            return Err(EkfError::InfiniteMeasurement { what: "y_cap", value: y });
        }
        let x0 = prior.x;
        let mut est = *prior;
        let mut info = UpdateInfo::default();
        if let Some(frac) = crossing {
            let (e, nis) = self.fuse_crossing(prior, frac)?;
            est = e;
            info.nis += nis;
            info.fused_theta = true;
        }
        if y.is_nan() {
            info.skipped_nan = true;
        } else {
            let Some((y_pred, H)) = self.sensor.y_cap_row(&x0, self.jacobian) else {
                return Err(EkfError::OutsideMeasurementDomain { what: "y_cap", value: x0[0] });
            };
            // innovation of the row linearised at x̂⁻, evaluated at the running estimate
            let nu = y - y_pred - (H * (est.x - x0))[(0, 0)];
            let (e, nis) = scalar_update_joseph(&est, &H, nu, self.sensor.R_cap, "y_cap")?;
            est = e;
            info.nis += nis;
            info.fused_y = true;
        }
        if info.fused_y || info.fused_theta {
            check_estimate(&est, "the measurement update")?;
        }
        Ok((est, info))
    }

    /// The crossing's angle measurement fused into the prior (Table 4.1 step 3): the posterior
    /// and its NIS.
    #[cold]
    #[inline(never)]
    fn fuse_crossing(&self, prior: &Estimate, frac: f64) -> Result<(Estimate, f64), EkfError> {
        let x0 = prior.x;
        let H = match self.fusion {
            CrossingFusion::AtSample => RowVector2::new(1.0, 0.0),
            CrossingFusion::SubSample => RowVector2::new(1.0, frac * self.process.Ts),
        };
        let nu = self.crossing_angle(&x0) - (H * x0)[(0, 0)];
        scalar_update_joseph(prior, &H, nu, self.sensor.R_theta_th, "threshold crossing")
    }

    /// One sample: update at t_k, then predict to t_{k+1} with the drive `v` held. Returns
    /// (x̂⁺(t_k), x̂⁻(t_{k+1}), what the update did). The common sample (Gaussian profile, finite
    /// y_cap, no crossing) goes by the fast path (`hot`: the same filter, its estimates
    /// within 1e-12 relative of [`step_general`](Self::step_general)'s); every other sample, and
    /// any sample the fast path declines, by the general step.
    #[inline(always)]
    pub fn step(
        &self,
        prior: &Estimate,
        v: f64,
        y: f64,
        crossing: Option<f64>,
    ) -> Result<(Estimate, Estimate, UpdateInfo), EkfError> {
        if crossing.is_none() {
            if let Some(r) = self.try_step_hot::<Separate>(prior, v, y) {
                return Ok(r);
            }
        }
        self.step_declined(*prior, v, y, crossing)
    }

    /// [`step`](Self::step) with the fast path's multiply-adds of `A` (`reference`: every sample
    /// by the general step), always inlined, the general step too: the hybrid filter's sample
    /// (`HybridEkf::step`'s own, after any re-filtering) calls it. Which form keeps the filter
    /// fastest depends on the caller, by measurement: there this one (92 ns per sample against
    /// 115 with the general step out of line, threshold bench, w 400 with fusion); in a loop of
    /// steps — a bare loop over [`step`](Self::step), the late fusion's re-filtering — the
    /// general step out of line on a copy ([`step_declined`](Self::step_declined)), where the
    /// loop's estimate otherwise lives in memory, stored piecewise by one step and reloaded in
    /// 16-byte halves by the next, which misses the store forwarding (the bench's bare step,
    /// 66 → 45 ns).
    #[inline(always)]
    pub(crate) fn step_inlined<A: MulAdd>(
        &self,
        prior: &Estimate,
        v: f64,
        y: f64,
        crossing: Option<f64>,
        reference: bool,
    ) -> Result<(Estimate, Estimate, UpdateInfo), EkfError> {
        if crossing.is_none() && !reference {
            if let Some(r) = self.try_step_hot::<A>(prior, v, y) {
                return Ok(r);
            }
        }
        if !v.is_finite() {
            return Err(EkfError::InfiniteMeasurement { what: "v_drive", value: v });
        }
        let (post, info) = self.update(prior, y, crossing)?;
        let next = self.process.predict(&post, v);
        check_estimate(&next, "the prediction")?;
        Ok((post, next, info))
    }

    /// [`step_general`](Self::step_general) of a copy, out of line: the sample the fast path of
    /// [`step`](Self::step) or of the re-filtering does not do ([`step_inlined`](Self::step_inlined)
    /// says why a copy).
    #[cold]
    #[inline(never)]
    pub(super) fn step_declined(
        &self,
        prior: Estimate,
        v: f64,
        y: f64,
        crossing: Option<f64>,
    ) -> Result<(Estimate, Estimate, UpdateInfo), EkfError> {
        self.step_general(&prior, v, y, crossing)
    }

    /// [`step`](Self::step) without the fast path: Table 4.1 as written (the Joseph form, libm's
    /// exponentials), the reference the fast path is tested against.
    #[inline]
    pub fn step_general(
        &self,
        prior: &Estimate,
        v: f64,
        y: f64,
        crossing: Option<f64>,
    ) -> Result<(Estimate, Estimate, UpdateInfo), EkfError> {
        if !v.is_finite() {
            return Err(EkfError::InfiniteMeasurement { what: "v_drive", value: v });
        }
        let (post, info) = self.update(prior, y, crossing)?;
        let next = self.process.predict(&post, v);
        check_estimate(&next, "the prediction")?;
        Ok((post, next, info))
    }
}

/// The reference: the filter run over a whole record, told every crossing (sorted by index) at
/// its sample in advance. Element k is (x̂⁺(t_k), x̂⁻(t_{k+1})).
pub fn filter_offline(
    model: &ThresholdModel,
    init: &Estimate,
    v: &[f64],
    y: &[f64],
    crossings: &[Detection],
) -> Result<Vec<(Estimate, Estimate)>, EkfError> {
    let n = v.len().min(y.len());
    let mut out = Vec::with_capacity(n);
    let mut est = *init;
    let mut next_c = 0;
    for k in 0..n {
        while next_c < crossings.len() && crossings[next_c].index < k as u64 {
            next_c += 1; // a crossing before the record (or a duplicate) is ignored
        }
        let fix = if next_c < crossings.len() && crossings[next_c].index == k as u64 {
            next_c += 1;
            Some(crossings[next_c - 1].frac)
        } else {
            None
        };
        let (post, next, _) = model.step(&est, v[k], y[k], fix)?;
        out.push((post, next));
        est = next;
    }
    Ok(out)
}
