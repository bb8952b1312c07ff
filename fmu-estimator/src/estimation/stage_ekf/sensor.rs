//! Stage EKF (case A): measurement (Eq. 46–47, 50).
//!
//! Per enabled channel c ∈ {1A, 1B, 2A, 2B} (single-axis capacitance of
//! [`crate::sensing::parallel_plate`]):
//!
//! ```text
//! y_c = η_c·∂C_c/∂θ(θ; D_n,c)·ω + v_c,   v_c ~ N(0, R)
//! pseudo-linear (the dissertation's Eq. 50):  H_c = [0, η_c·C′_c(θ̂⁻)]
//! full Jacobian:                              H_c = [η_c·C″_c(θ̂⁻)·ω̂⁻, η_c·C′_c(θ̂⁻)]
//! ```
//!
//! Both linearise at the a-priori estimate x̂⁻ (the pseudo-linear H makes `H·x̂⁻` equal the
//! predicted measurement, so Eq. 52's `y − H·x̂⁻` is the innovation either way).
//!
//! # Update
//!
//! By default the joint update in information form ([`super::information`]); the reference,
//! [`UpdateForm::SequentialJoseph`]: sequential scalar updates, one per enabled channel in the order 1A, 1B, 2A, 2B, all
//! linearised once at x̂⁻: channel i uses the innovation `ν_i = y_i − ŷ_i(x̂⁻) − H_i·(x̂ − x̂⁻)` at
//! the running estimate x̂. With R diagonal this is algebraically the joint update of the stacked
//! measurement (Eq. 51–53) — checked against it in the tests — and the summed scalar NIS equals the
//! joint NIS `νᵀ·S⁻¹·ν`. Each scalar update is in Joseph form
//! ([`crate::estimation::scalar_update_joseph`]). All channels are linearised before the first scalar
//! update, from one evaluation at θ̂⁻ of every channel's C′ (and C″ for the full Jacobian):
//! by default ([`Linearisation::Fitted`]) from the piecewise polynomials of [`FittedBank`],
//! fitted once to the closed form when the sensor is built (≤ 1e-12 relative to
//! [`capacitance_single_d2`] over the stage's admissible angles, tested); as the reference
//! ([`Linearisation::Series`]) from [`SingleAxisBank::eval`] (tan θ shared by the channels, a
//! fixed-degree series per channel; equal to [`capacitance_single_d2`] to ≈ 1e-15, which it
//! falls back to beyond |θ| ≈ 6.8 mrad). A NaN measurement is skipped and counted; ±∞ is an
//! error; after the update the posterior must be finite and positive definite, after the
//! prediction too.
//!
//! The information form of the same joint update is [`super::information`].
#![allow(non_snake_case)]
// `!(x > 0.0)` is the NaN-rejecting comparison on purpose
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{RowVector2, Vector2};
use serde::{Deserialize, Serialize};

use super::information::{information_update, rank_one_update};
use super::{Estimate, CHANNEL_LABELS};
/// Which linearisation of `y = η·C′(θ)·ω` the update uses (SPEC §4.3): `H = [0, η·C′(θ̂⁻)]`
/// (Eq. 50) or `H = [η·C″(θ̂⁻)·ω̂⁻, η·C′(θ̂⁻)]` — the one type of every `g(θ)·ω` readout.
pub use crate::estimation::Jacobian;
use crate::estimation::{check_estimate, scalar_update_joseph, EkfError};
use crate::sensing::parallel_plate::{capacitance_single_d2, Channel, FittedBank, Geometry, Limits, SingleAxisBank};

/// How [`StageSensor::update`] fuses the channels of one sample (all linearised at x̂⁻).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum UpdateForm {
    /// One scalar Joseph-form update per channel (the reference form).
    SequentialJoseph,
    /// The joint update in information form (R diagonal, one linearisation point):
    /// `P⁺ = (P⁻⁻¹ + Σ Hᵢᵀ·Hᵢ/R)⁻¹`, `x̂⁺ = x̂⁻ + P⁺·Σ Hᵢᵀ·νᵢ/R` with νᵢ = yᵢ − ŷᵢ(x̂⁻), both 2×2
    /// inverses analytic; NIS = νᵀ·S⁻¹·ν = Σ νᵢ·(νᵢ − Hᵢ·(x̂⁺ − x̂⁻))/R (the same joint NIS as the
    /// sequential sum). Algebraically equal to [`UpdateForm::SequentialJoseph`]; falls back to
    /// it for a sample whose prior or information matrix is not safely positive definite.
    /// The default (the same estimate to ≈ 1e-12 relative over a record, tested; ≈ half the
    /// cost with four channels).
    #[default]
    Information,
}

/// Where [`StageSensor::update`] takes the channels' C′ (and C″) at θ̂⁻ from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Linearisation {
    /// The piecewise polynomials of [`FittedBank`], fitted to the closed form when the sensor
    /// is built (the default; ≤ 1e-12 relative to the closed form, tested).
    #[default]
    Fitted,
    /// The fixed-degree series of [`SingleAxisBank`] (the reference; ≈ 1e-15).
    Series,
}

/// One sensing channel: its electrode limits, gap and readout gain.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelModel {
    pub limits: Limits,
    /// neutral gap D_n \[m\]
    pub D_n: f64,
    /// effective readout gain η \[V·s/F\]
    pub eta: f64,
}

/// The measurement model of 1 to 4 channels (in the order of [`Channel::ALL`]).
///
/// Serialised without its fitted table (derived data, ≈ 30–60 KB): deserialising rebuilds it
/// from the channels, so a restored sensor is the one [`StageSensor::new`] gives.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "SensorRepr")]
pub struct StageSensor {
    /// `None`: channel not used.
    pub channels: [Option<ChannelModel>; 4],
    /// relative permittivity of the gap
    pub eps_r: f64,
    /// measurement noise variance of each channel \[V²\]
    pub R: f64,
    pub jacobian: Jacobian,
    /// how the channels of a sample are fused ([`UpdateForm::SequentialJoseph`] unless set by
    /// [`StageSensor::with_update_form`])
    pub update_form: UpdateForm,
    /// where C′, C″ come from ([`Linearisation::Fitted`] unless set by
    /// [`StageSensor::with_linearisation`])
    pub linearisation: Linearisation,
    /// C, C′, C″ of the enabled channels together (built by [`StageSensor::new`] from
    /// `channels` and `eps_r`, which are therefore not to be changed afterwards).
    pub(super) bank: SingleAxisBank,
    /// C′ (and C″ for the full Jacobian) fitted once ([`FittedBank`]; rebuilt, not serialised)
    #[serde(skip_serializing)]
    pub(super) fitted: FittedBank,
}

/// What [`StageSensor`] serialises: everything but the fitted table.
#[derive(Deserialize)]
struct SensorRepr {
    channels: [Option<ChannelModel>; 4],
    eps_r: f64,
    R: f64,
    jacobian: Jacobian,
    update_form: UpdateForm,
    linearisation: Linearisation,
    bank: SingleAxisBank,
}

impl From<SensorRepr> for StageSensor {
    fn from(r: SensorRepr) -> Self {
        let fitted = fitted_bank(&r.channels, r.eps_r, r.jacobian);
        StageSensor {
            channels: r.channels,
            eps_r: r.eps_r,
            R: r.R,
            jacobian: r.jacobian,
            update_form: r.update_form,
            linearisation: r.linearisation,
            bank: r.bank,
            fitted,
        }
    }
}

/// The fitted table of `channels` (C″ too for the full Jacobian).
fn fitted_bank(channels: &[Option<ChannelModel>; 4], eps_r: f64, jacobian: Jacobian) -> FittedBank {
    FittedBank::new(channels.map(|c| c.map(|c| (c.limits, c.D_n))), eps_r, jacobian == Jacobian::Full)
}

/// What one update did.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct UpdateInfo {
    /// normalised innovation squared of the update, summed over the fused channels
    /// (= νᵀ·S⁻¹·ν of the joint update; χ² with `fused` degrees of freedom); 0 if none fused
    pub nis: f64,
    /// channels fused
    pub fused: u8,
    /// enabled channels whose measurement was NaN (skipped)
    pub skipped_nan: u8,
}

impl StageSensor {
    /// A sensor with the channels `use_ch` of `geometry`, each with its (D_n, η).
    pub fn new(
        geometry: &Geometry,
        use_ch: [bool; 4],
        D_n: [f64; 4],
        eta: [f64; 4],
        R: f64,
        jacobian: Jacobian,
    ) -> Result<Self, String> {
        let mut channels = [None; 4];
        for (i, ch) in Channel::ALL.into_iter().enumerate() {
            if !use_ch[i] {
                continue;
            }
            if !(D_n[i] > 0.0 && D_n[i].is_finite()) {
                return Err(format!("D_n of {} = {:e} m must be positive", CHANNEL_LABELS[i], D_n[i]));
            }
            if !(eta[i] != 0.0 && eta[i].is_finite()) {
                return Err(format!("eta of {} = {:e} V.s/F must be finite and non-zero", CHANNEL_LABELS[i], eta[i]));
            }
            channels[i] = Some(ChannelModel { limits: geometry.limits(ch), D_n: D_n[i], eta: eta[i] });
        }
        if channels.iter().all(Option::is_none) {
            return Err("no channel enabled".to_owned());
        }
        if !(R > 0.0 && R.is_finite()) {
            return Err(format!("R = {R:e} V2 must be positive and finite"));
        }
        if !(geometry.eps_r > 0.0 && geometry.eps_r.is_finite()) {
            return Err(format!("eps_r = {:e} must be positive", geometry.eps_r));
        }
        let bank = SingleAxisBank::new(channels.map(|c| c.map(|c| (c.limits, c.D_n))), geometry.eps_r);
        let fitted = fitted_bank(&channels, geometry.eps_r, jacobian);
        Ok(StageSensor {
            channels,
            eps_r: geometry.eps_r,
            R,
            jacobian,
            update_form: UpdateForm::default(),
            linearisation: Linearisation::default(),
            bank,
            fitted,
        })
    }

    /// The same sensor with the update form `form`.
    pub fn with_update_form(&self, form: UpdateForm) -> Self {
        StageSensor { update_form: form, ..self.clone() }
    }

    /// The same sensor with the linearisation `lin`.
    pub fn with_linearisation(&self, lin: Linearisation) -> Self {
        StageSensor { linearisation: lin, ..self.clone() }
    }

    /// The fitted C′, C″ evaluator ([`Linearisation::Fitted`]).
    pub fn fitted(&self) -> &FittedBank {
        &self.fitted
    }

    /// Number of enabled channels.
    pub fn n_channels(&self) -> usize {
        self.channels.iter().filter(|c| c.is_some()).count()
    }

    /// The multi-channel capacitance evaluator the update uses.
    pub fn bank(&self) -> &SingleAxisBank {
        &self.bank
    }

    /// Predicted measurement `η·C′(θ)·ω` of every channel at `x` (NaN for a disabled channel or
    /// outside the sensor model's domain).
    pub fn predict_observation(&self, x: &Vector2<f64>) -> [f64; 4] {
        let mut y = [f64::NAN; 4];
        let cap = self.bank.eval(x[0]);
        for (i, c) in self.channels.iter().enumerate() {
            if let Some(c) = c {
                y[i] = c.eta * cap[i].1 * x[1];
            }
        }
        y
    }

    /// Predicted measurement and Jacobian row of channel `c` at `x` (None outside the domain).
    /// (Evaluates the channel alone by [`capacitance_single_d2`]; [`StageSensor::update`] takes
    /// C′, C″ of all channels at once from the [`SingleAxisBank`], equal to ≈ 1e-15 relative.)
    pub fn linearize(&self, c: &ChannelModel, x: &Vector2<f64>) -> Option<(f64, RowVector2<f64>)> {
        let (_, c1, c2) = capacitance_single_d2(&c.limits, c.D_n, self.eps_r, x[0]);
        self.linearize_with(c, c1, c2, x)
    }

    /// Predicted measurement and Jacobian row of channel `c` from its C′, C″ at `x[0]`.
    #[inline(always)]
    pub(super) fn linearize_with(
        &self,
        c: &ChannelModel,
        c1: f64,
        c2: f64,
        x: &Vector2<f64>,
    ) -> Option<(f64, RowVector2<f64>)> {
        if !(c1.is_finite() && c2.is_finite()) {
            return None;
        }
        let h = c.eta * c1;
        let H = match self.jacobian {
            Jacobian::PseudoLinear => RowVector2::new(0.0, h),
            Jacobian::Full => RowVector2::new(c.eta * c2 * x[1], h),
        };
        Some((h * x[1], H))
    }

    /// (C′, C″) of every channel at `theta` as the update takes them ([`Linearisation`]); with
    /// the fitted table and the pseudo-linear Jacobian C″ is not needed and is 0.
    #[inline(always)]
    pub fn derivatives(&self, theta: f64) -> [(f64, f64); 4] {
        match (self.linearisation, self.jacobian) {
            (Linearisation::Fitted, Jacobian::PseudoLinear) => self.fitted.eval_d1(theta).map(|c1| (c1, 0.0)),
            (Linearisation::Fitted, Jacobian::Full) => self.fitted.eval_d12(theta),
            (Linearisation::Series, _) => self.bank.eval(theta).map(|(_, c1, c2)| (c1, c2)),
        }
    }

    /// The measurement update at one sample: `y` in the order 1A, 1B, 2A, 2B (entries of
    /// disabled channels are ignored, NaN entries of enabled channels are skipped and counted).
    /// Returns the posterior, checked finite and positive definite.
    #[inline]
    pub fn update(&self, prior: &Estimate, y: &[f64; 4]) -> Result<(Estimate, UpdateInfo), EkfError> {
        if self.update_form == UpdateForm::Information
            && self.linearisation == Linearisation::Fitted
            && self.jacobian == Jacobian::PseudoLinear
        {
            if let Some((est, nis, fused)) = self.update_pseudo_fitted(prior, y) {
                check_estimate(&est, "the measurement update")?;
                return Ok((est, UpdateInfo { nis, fused, skipped_nan: 0 }));
            }
        }
        self.update_general(prior, y)
    }

    /// The default configuration's sample (information form, fitted table, pseudo-linear
    /// Jacobian) without the general path's per-channel branches: C′ of the packed lanes, the
    /// gains and innovations scattered to their slots, [`rank_one_update`] — the same function,
    /// on the same numbers, as [`StageSensor::update_general`] calls, so the result is bit for
    /// bit that path's (tested). Returns the posterior (not yet checked), the NIS and the
    /// channels fused; None (the general path decides) if a measurement is NaN or infinite, a
    /// gain is not finite, or the rank-one form declines.
    #[inline(always)]
    pub(super) fn update_pseudo_fitted(&self, prior: &Estimate, y: &[f64; 4]) -> Option<(Estimate, f64, u8)> {
        let c1 = self.fitted.eval_d1(prior.x[0]);
        let om = prior.x[1];
        let (mut h, mut nu) = ([0.0; 4], [0.0; 4]);
        let mut ok = true;
        let mut fused = 0u8;
        for i in 0..4 {
            let Some(c) = &self.channels[i] else { continue };
            let hi = c.eta * c1[i];
            let yi = y[i];
            ok &= hi.is_finite() & yi.is_finite();
            h[i] = hi;
            nu[i] = yi - hi * om;
            fused += 1;
        }
        if !ok {
            return None;
        }
        let (est, nis) = rank_one_update(prior, &h, &nu, self.R)?;
        Some((est, nis, fused))
    }

    /// [`StageSensor::update`] by the general path: every linearisation, update form and
    /// Jacobian, NaN channels skipped, faults reported.
    #[inline(never)]
    pub fn update_general(&self, prior: &Estimate, y: &[f64; 4]) -> Result<(Estimate, UpdateInfo), EkfError> {
        let x0 = prior.x;
        let mut info = UpdateInfo::default();
        // all linearisations first: they depend on x̂⁻ only (one evaluation of every channel's
        // C′, C″), not on each other's covariance update
        let mut fuse = [false; 4];
        let cap = self.derivatives(x0[0]);
        let mut yhat = [0.0; 4];
        let mut H = [RowVector2::zeros(); 4];
        for i in 0..4 {
            let Some(c) = &self.channels[i] else { continue };
            let yi = y[i];
            if yi.is_nan() {
                info.skipped_nan += 1;
                continue;
            }
            if !yi.is_finite() {
                return Err(EkfError::InfiniteMeasurement { what: CHANNEL_LABELS[i], value: yi });
            }
            (yhat[i], H[i]) = self
                .linearize_with(c, cap[i].0, cap[i].1, &x0)
                .ok_or(EkfError::OutsideMeasurementDomain { what: CHANNEL_LABELS[i], value: x0[0] })?;
            fuse[i] = true;
        }
        if self.update_form == UpdateForm::Information && info.fused_candidates(&fuse) > 0 {
            if let Some((est, nis)) = information_update(prior, &fuse, &yhat, &H, y, self.R) {
                info.nis = nis;
                info.fused = info.fused_candidates(&fuse);
                check_estimate(&est, "the measurement update")?;
                return Ok((est, info));
            }
        }
        let mut est = *prior;
        for i in 0..4 {
            if !fuse[i] {
                continue;
            }
            let nu = y[i] - yhat[i] - (H[i] * (est.x - x0))[(0, 0)];
            let (next, nis) = scalar_update_joseph(&est, &H[i], nu, self.R, CHANNEL_LABELS[i])?;
            est = next;
            info.nis += nis;
            info.fused += 1;
        }
        if info.fused > 0 {
            check_estimate(&est, "the measurement update")?;
        }
        Ok((est, info))
    }
}

impl UpdateInfo {
    #[inline(always)]
    fn fused_candidates(&self, fuse: &[bool; 4]) -> u8 {
        fuse.iter().map(|&f| f as u8).sum()
    }
}
