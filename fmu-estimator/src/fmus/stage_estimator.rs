//! `StageEstimator` — the case A motion estimator (SPEC §3.4, §4.1–4.3; dissertation §3.4.4,
//! Eq. 48–53, Fig. 3.8): the EKF of [`crate::estimation::stage_ekf`] as a sampled FMU.
//!
//! - process: θ̈ = −ωn²·θ − 2ζωn·θ̇ + b_c·u, discretised exactly (ZOH) at `Ts`; process noise of
//!   variance `Q` \[V²\] on the drive input, `Qd = Γ·Q·Γᵀ` (Eq. 49);
//! - measurement per enabled channel (`use_<ch>`): `y_<ch> = eta_<ch>·∂C/∂θ(θ; D_n_<ch>)·ω`,
//!   single-axis capacitance of the electrode geometry `W, S_A, S_B, D_W, eps_r`, noise variance
//!   `R` per channel; `jacobian = 1` the dissertation's H = [0, h(θ̂⁻)], `2` the full Jacobian;
//!   `update_form = 2` (default) the joint update in information form, `1` sequential Joseph
//!   updates (the same estimate to ≈ 1e-12); C′ (C″) from the table fitted at initialisation
//!   ([`crate::sensing::parallel_plate::FittedBank`]);
//! - outputs `theta`, `omega`, their variances `P_theta`, `P_omega`, and `nis`, the normalised
//!   innovation squared of the last update summed over the fused channels (χ² with as many
//!   degrees of freedom as channels for a consistent filter).
//!
//! # Timing
//!
//! A communication step from t to t + h must be n = h/Ts samples (relative tolerance 1e-9;
//! anything else is refused by the FMI layer with fmi2Error). Sample k (t_k = t + k·Ts,
//! k = 0 … n−1) consumes the inputs as set at the start of the step (SPEC §3): it updates the
//! a-priori estimate at t_k with `y_*`, then predicts over one sample with `u_drive` held. After
//! the n-th sample the estimate is the a-priori x̂⁻(t + h) = E[x(t + h) | y(t₀) … y(t + h − Ts)],
//! and that is what the outputs show: they describe time t + h. Before the first step they are
//! the initial a-priori estimate `theta_init`, `omega_init`, `P_theta_init`, `P_omega_init` of the
//! start time, and `nis` is 0. Use h = Ts in a coupled simulation: with n > 1 the same
//! measurement is fused n times.
//!
//! A sample that fails (a-priori angle outside the sensor model, loss of positive
//! definiteness, a non-finite result) refuses the whole step: the estimate stays at t and the
//! message names the sample and the reason.
//!
//! The defaults of `Q` (1e-2 V², σ_u = 0.1 V) and `R` (1e-8 V², σ_y = 0.1 mV) are a plausible
//! operating point for the Table 3.3 stage; the case A identification (SPEC §4.6) supplies the
//! identified values. `P_theta_init` = (3 mrad)² and `P_omega_init` = (30 rad/s)² cover the
//! ±2 mrad / ±21 rad/s motion of the 1.2 V, 1700 Hz calibration drive from a start at rest.
// `!(x > 0.0)` is the NaN-rejecting comparison on purpose
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use serde::{Deserialize, Serialize};

use super::estimator::{estimate_rows, estimator_fmu, initial_state_rows, run_samples, Estimate, InitialState};
use crate::estimation::stage_ekf::{Jacobian, StageEkf, StageModel, StageParams, StageSensor, UpdateForm};
use crate::sensing::parallel_plate::{capacitance_single_d2, Channel, Geometry};
use fmu_export::vars::{boolean, int_param, real_input, real_output, real_param, Causality, Var, Variability};
use fmu_export::{Context, DefaultExperiment, Model, StateInfo};

const CH: [&str; 4] = ["1A", "1B", "2A", "2B"];

/// The parameters, with the documented start values (the variable table takes its start
/// values from this `Default`, so they are written once).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageEstimatorParams {
    pub Ts: f64,
    pub omega_n: f64,
    pub zeta: f64,
    pub b_c: f64,
    pub use_ch: [bool; 4],
    pub D_n: [f64; 4],
    pub eta: [f64; 4],
    pub geometry: Geometry,
    pub Q: f64,
    pub R: f64,
    pub jacobian: i32,
    pub update_form: i32,
    pub initial: InitialState,
}

impl Default for StageEstimatorParams {
    /// Table 3.3 (ωn, ζ, b_c, D_n, η), Table A.2 (the geometry), SPEC §3.4 (Ts); `Q`, `R` and
    /// the a-priori state are our defaults (module doc).
    fn default() -> Self {
        StageEstimatorParams {
            Ts: 1.0 / 625e3,
            omega_n: StageParams::default().omega_n,
            zeta: 0.005,
            b_c: 3782.5,
            use_ch: [true; 4],
            D_n: [19.2e-6; 4],
            eta: [-2.40752e7; 4],
            geometry: Geometry::default(),
            Q: 1e-2,
            R: 1e-8,
            jacobian: 1,
            update_form: 2,
            initial: InitialState { theta: 0.0, omega: 0.0, P_theta: 9e-6, P_omega: 900.0 },
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StageEstimator {
    // inputs
    u_drive: f64,
    y: [f64; 4],
    p: StageEstimatorParams,
    // derived at initialisation
    ekf: Option<StageEkf>,
    // state: the a-priori estimate at the current communication point
    est: Estimate,
    nis: f64,
    /// NaN samples skipped so far. The FMI layer refuses non-finite inputs, so through FMI this
    /// stays 0; it is kept with the state so that the core's count is never dropped.
    nan_skipped: u64,
}

estimator_fmu!(StageEstimator, p.initial, est);

impl StageEstimator {
    /// Checks the parameters; messages name the variable and its value.
    fn validate(&self) -> Result<(), String> {
        if !(self.p.Ts > 0.0) {
            return Err(format!("Ts = {:e} s must be positive", self.p.Ts));
        }
        if !(self.p.omega_n > 0.0) {
            return Err(format!("omega_n = {:e} rad/s must be positive", self.p.omega_n));
        }
        if !self.p.use_ch.iter().any(|&u| u) {
            return Err("no channel enabled: set at least one of use_1A, use_1B, use_2A, use_2B to true".to_owned());
        }
        let g = &self.p.geometry;
        for (name, v) in [("W", g.W), ("S_A", g.S_A), ("S_B", g.S_B), ("D_W", g.D_W), ("eps_r", g.eps_r)] {
            if !(v > 0.0) {
                return Err(format!("{name} = {v:e} must be positive"));
            }
        }
        let inner = g.S_A + g.D_W + g.S_B;
        if 2.0 * inner > g.W {
            return Err(format!(
                "geometry does not fit: S_A + D_W + S_B = {inner:e} m on each side exceeds W/2 = {:e} m",
                g.W / 2.0
            ));
        }
        for (i, ch) in Channel::ALL.into_iter().enumerate() {
            if !self.p.use_ch[i] {
                continue;
            }
            if !(self.p.D_n[i] > 0.0) {
                return Err(format!("D_n_{} = {:e} m must be positive", CH[i], self.p.D_n[i]));
            }
            if self.p.eta[i] == 0.0 {
                return Err(format!(
                    "eta_{0} = 0 V.s/F: a channel without gain carries no information (disable it with use_{0} = false)",
                    CH[i]
                ));
            }
            let lim = g.limits(ch);
            let (_, c1, _) = capacitance_single_d2(&lim, self.p.D_n[i], g.eps_r, self.p.initial.theta);
            if !c1.is_finite() {
                return Err(format!(
                    "theta_init = {:e} rad closes the gap of channel {} (D_n_{} = {:e} m): outside the sensor model",
                    self.p.initial.theta, CH[i], CH[i], self.p.D_n[i]
                ));
            }
        }
        if !(self.p.R > 0.0) {
            return Err(format!(
                "R = {:e} V2 must be positive (the measurement noise variance of each channel)",
                self.p.R
            ));
        }
        self.p.initial.validate()
    }
}

macro_rules! channel_vars {
    ($v:ident, $d:ident, $i:literal, $label:literal) => {
        $v.push(boolean(
            concat!("use_", $label),
            Causality::Parameter,
            Variability::Fixed,
            $d.use_ch[$i],
            concat!("fuse channel ", $label, " in the measurement update"),
            |m: &M| m.p.use_ch[$i],
            |m, x| m.p.use_ch[$i] = x,
        ));
        $v.push(
            real_param(
                concat!("D_n_", $label),
                $d.D_n[$i],
                "m",
                concat!("neutral gap of channel ", $label, " (Table 3.3)"),
                |m: &M| m.p.D_n[$i],
                |m, x| m.p.D_n[$i] = x,
            )
            .bounds(Some(0.0), None),
        );
        $v.push(real_param(
            concat!("eta_", $label),
            $d.eta[$i],
            "V.s/F",
            concat!("effective readout gain of channel ", $label, " (Table 3.3)"),
            |m: &M| m.p.eta[$i],
            |m, x| m.p.eta[$i] = x,
        ));
    };
}

type M = StageEstimator;

fn vars() -> Vec<Var<M>> {
    let d = StageEstimatorParams::default();
    let mut v: Vec<Var<M>> = vec![
        real_input("u_drive", 0.0, "V", "drive voltage, held over each sample (zero-order hold)", |m: &M| m.u_drive, |m, x| m.u_drive = x),
        real_input("y_1A", 0.0, "V", "sensing voltage of channel 1A", |m: &M| m.y[0], |m, x| m.y[0] = x),
        real_input("y_1B", 0.0, "V", "sensing voltage of channel 1B", |m: &M| m.y[1], |m, x| m.y[1] = x),
        real_input("y_2A", 0.0, "V", "sensing voltage of channel 2A", |m: &M| m.y[2], |m, x| m.y[2] = x),
        real_input("y_2B", 0.0, "V", "sensing voltage of channel 2B", |m: &M| m.y[3], |m, x| m.y[3] = x),
        real_param("Ts", d.Ts, "s", "sample period; a communication step must be a positive integer multiple of it; at least 1e-10 s (10 GHz), so that the samples of a step stay bounded by its length", |m: &M| m.p.Ts, |m, x| m.p.Ts = x)
            .bounds(Some(1e-10), None),
        real_param("omega_n", d.omega_n, "rad/s", "natural frequency of the tilt mode (Table 3.3)", |m: &M| m.p.omega_n, |m, x| m.p.omega_n = x)
            .bounds(Some(0.0), None),
        real_param("zeta", d.zeta, "1", "damping ratio of the tilt mode (Table 3.3)", |m: &M| m.p.zeta, |m, x| m.p.zeta = x).bounds(Some(0.0), None),
        real_param("b_c", d.b_c, "rad/(s2.V)", "input gain of the tilt mode (Table 3.3)", |m: &M| m.p.b_c, |m, x| m.p.b_c = x),
    ];
    channel_vars!(v, d, 0, "1A");
    channel_vars!(v, d, 1, "1B");
    channel_vars!(v, d, 2, "2A");
    channel_vars!(v, d, 3, "2B");
    v.extend([
        real_param("W", d.geometry.W, "m", "total width across the rotors (Table A.2)", |m: &M| m.p.geometry.W, |m, x| m.p.geometry.W = x).bounds(Some(0.0), None),
        real_param("S_A", d.geometry.S_A, "m", "width of the outer (large) stator electrodes (Table A.2)", |m: &M| m.p.geometry.S_A, |m, x| m.p.geometry.S_A = x).bounds(Some(0.0), None),
        real_param("S_B", d.geometry.S_B, "m", "width of the inner (small) stator electrodes (Table A.2)", |m: &M| m.p.geometry.S_B, |m, x| m.p.geometry.S_B = x).bounds(Some(0.0), None),
        real_param("D_W", d.geometry.D_W, "m", "distance between inner and outer stator (Table A.2)", |m: &M| m.p.geometry.D_W, |m, x| m.p.geometry.D_W = x).bounds(Some(0.0), None),
        real_param("eps_r", d.geometry.eps_r, "1", "relative permittivity of the gap", |m: &M| m.p.geometry.eps_r, |m, x| m.p.geometry.eps_r = x).bounds(Some(0.0), None),
        real_param("Q", d.Q, "V2", "process noise variance on the drive input per sample (Eq. 49: Qd = Gamma*Q*Gamma')", |m: &M| m.p.Q, |m, x| m.p.Q = x)
            .bounds(Some(0.0), None),
        real_param("R", d.R, "V2", "measurement noise variance of each channel", |m: &M| m.p.R, |m, x| m.p.R = x).bounds(Some(0.0), None),
        int_param("jacobian", d.jacobian, Some(1), Some(2), "measurement Jacobian: 1 pseudo-linear H = [0, h(theta)] (Eq. 50), 2 full", |m: &M| m.p.jacobian, |m, x| m.p.jacobian = x),
        int_param("update_form", d.update_form, Some(1), Some(2), "measurement update: 1 sequential scalar Joseph updates, 2 the joint update in information form (default; the same estimate to rounding, faster with several channels)", |m: &M| m.p.update_form, |m, x| m.p.update_form = x),
    ]);
    v.extend(initial_state_rows(d.initial));
    v.extend(estimate_rows("estimated tilt angle at t + h (a priori: all measurements up to t + h - Ts)"));
    v.extend([real_output(
        "nis",
        "1",
        "normalised innovation squared of the last update, summed over the fused channels",
        |m: &M| m.nis,
    )]);
    v
}

impl Model for StageEstimator {
    const MODEL_IDENTIFIER: &'static str = "StageEstimator";
    const DESCRIPTION: &'static str =
        "Case A motion estimator: EKF of the micro-stage tilt (exact ZOH linear 2nd-order model, state-dependent capacitive measurement gain, 1 to 4 channels, pseudo-linear or full Jacobian, information or Joseph form)";
    const DOCUMENTATION: &'static str = include_str!("stage_estimator.md");
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> =
        Some(DefaultExperiment { start_time: 0.0, stop_time: 0.01, step_size: 1.6e-6 });

    fmu_export::variable_table!(StageEstimator, vars);
    fmu_export::array_table!(StageEstimator, crate::fmus::estimator::estimate_arrays::<StageEstimator>);

    fn new(_ctx: &Context) -> Result<Self, String> {
        let p = StageEstimatorParams::default();
        Ok(StageEstimator {
            u_drive: 0.0,
            y: [0.0; 4],
            p,
            ekf: None,
            est: p.initial.estimate(),
            nis: 0.0,
            nan_skipped: 0,
        })
    }

    fn initialize(&mut self) -> Result<(), String> {
        self.validate()?;
        let params = StageParams { omega_n: self.p.omega_n, zeta: self.p.zeta, b_c: self.p.b_c };
        let model = StageModel::new(params, self.p.Ts, self.p.Q)?;
        let jacobian = if self.p.jacobian == 2 { Jacobian::Full } else { Jacobian::PseudoLinear };
        let form = if self.p.update_form == 2 { UpdateForm::Information } else { UpdateForm::SequentialJoseph };
        let sensor = StageSensor::new(&self.p.geometry, self.p.use_ch, self.p.D_n, self.p.eta, self.p.R, jacobian)?
            .with_update_form(form);
        self.ekf = Some(StageEkf::new(model, sensor));
        self.est = self.p.initial.estimate();
        self.nis = 0.0;
        self.nan_skipped = 0;
        Ok(())
    }

    fn sample_time(&self) -> Option<f64> {
        Some(self.p.Ts)
    }

    fn do_step(&mut self, t: f64, h: f64, n_samples: u64) -> Result<(), String> {
        let ekf = self.ekf.as_ref().ok_or("the estimator is not initialised")?;
        // the EKF step is pure: a failed sample changes nothing (estimator::run_samples' rule)
        let (u, y, ts) = (self.u_drive, self.y, self.p.Ts);
        let mut backup = None;
        let mut out = (self.nis, self.nan_skipped);
        run_samples(&mut self.est, &mut backup, &mut out, n_samples, |est, out, k| {
            let (next, info) = ekf.step(est, u, &y).map_err(|e| {
                format!(
                    "EKF sample {} of {n_samples} at t = {:?} s (step from t = {t:?} s, h = {h:?} s): {e}; the step is refused, the estimate stays at t = {t:?} s",
                    k + 1,
                    t + k as f64 * ts
                )
            })?;
            *est = next;
            *out = (info.nis, out.1 + info.skipped_nan as u64);
            Ok(())
        })?;
        (self.nis, self.nan_skipped) = out;
        Ok(())
    }

    /// The EKF (discretised model, channel bank) is bit for bit the one the parameters give;
    /// the estimate finite with a symmetric non-negative covariance; the NIS finite and
    /// non-negative; no more NaN samples skipped than samples taken since the start.
    fn accept_state(&mut self, fresh: &Self, info: &StateInfo) -> Result<(), String> {
        use mems_core::state_check::{ensure, finite, same_bits};
        ensure(self.ekf.is_some(), || "a state saved after initialisation holds no EKF".into())?;
        same_bits("the EKF (discretised model and channel bank)", &self.ekf, &fresh.ekf)?;
        self.est.check_restored("the estimate")?;
        finite("nis", self.nis)?;
        ensure(self.nis >= 0.0, || format!("nis = {:e} is negative", self.nis))?;
        let samples = ((info.time - info.start) / self.p.Ts).round() + 1.0;
        ensure((self.nan_skipped as f64) <= samples, || {
            format!("{} NaN samples skipped in {samples} samples", self.nan_skipped)
        })
    }
}

#[cfg(test)]
#[path = "tests/stage_estimator.rs"]
mod tests;
