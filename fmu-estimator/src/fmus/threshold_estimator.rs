//! `ThresholdEstimator` — the case B motion estimator (SPEC §3.5, §5; dissertation §4.3, Table 4.1):
//! the causal derivative-of-Gaussian crossing detector of [`crate::estimation::dog`] and the hybrid
//! EKF of [`crate::estimation::hybrid_ekf`] as a sampled FMU.
//!
//! - process (Eq. 66–70): θ̈ = −ωn²·θ − 2ζωn·θ̇ + ½·dC_dr/dθ·V²/J with the Gaussian drive
//!   capacitance `C_dr = Cdr0·exp(−(θ/theta0_dr)²)`; `discretisation = 1` forward Euler (Eq. 70,
//!   SPEC §7), `2` the exact exponential of the linear part; process noise `diag(Q_theta, Q_omega)`
//!   per sample;
//! - measurement (Eq. 71): `y_cap = h_cap(θ)·ω`, `h_cap = −R_s·V_bias·dC_s/dθ` with the comb profile
//!   of CombSensor (`profile = 1` Gaussian `C0, theta0, Cb, theta_th`; `2` logistic gain
//!   `N_g, N_theta`), variance `R_cap`;
//! - detector: DOG of width `dog_width` and σ `dog_sigma` \[samples\] on y_cap, non-maximum
//!   suppression (look-behind `dog_look_behind`, 0 = ⌊w/2⌋), floor `dog_min_response` \[V per
//!   sample\]; each crossing is known ⌊w/2⌋ samples late and fused *at its crossing sample* by
//!   re-filtering the stored history (Table 4.1 with `Y = [θ_c, y_cap]`, variance `R_theta_th`);
//! - `crossing_fusion = 1` the angle row at the crossing's sample (Table 4.1), `2` with the
//!   detector's sub-sample fraction (H = \[1, frac·Ts\]); `crossing_model = 1` the crossing angle
//!   is θ_th (Table 4.1), `2` the angle of steepest rise of the noise-free y_cap at the a-priori
//!   amplitude (the detector's bias computed from the model; `hybrid_ekf` module doc);
//! - `jacobian = 1` Table 4.1's pseudo-linear y_cap row H = \[0, h_cap(θ̂⁻)\], `2` the full
//!   Jacobian of h_cap(θ)·ω, H = \[h_cap′(θ̂⁻)·ω̂⁻, h_cap(θ̂⁻)\] with h_cap′ = −R_s·V_bias·d²C_s/dθ²
//!   (in every update, the re-filtered samples of a late fusion included);
//! - `hybrid = false`: the same detector runs (its detections are counted and reported) but
//!   nothing is fused — the plain EKF baseline on the same data;
//! - the common sample (Gaussian profile, finite y_cap, no crossing) goes by a fast path
//!   (`estimation::hybrid_ekf` `hot`: the same filter within 1e-12 relative of Table 4.1 as
//!   written), compiled for AVX2 + FMA where the processor has them.
//!
//! # Timing
//!
//! A communication step from t to t + h must be n = h/Ts samples (relative tolerance 1e-9; the
//! FMI layer refuses anything else). Sample k (t_k = t + k·Ts) consumes `v_drive` and `y_cap` as
//! set at the start of the step. The outputs after the step are the a-priori estimate at t + h
//! (every measurement up to t + h − Ts, and every crossing known by then). Before the first step
//! they are `theta_init`, `omega_init`, `P_theta_init`, `P_omega_init`. Use h = Ts in a coupled
//! simulation.
//!
//! `threshold_event` is true after a step in which the detector reported a crossing (fused if
//! `hybrid`), `threshold_count` counts the reported crossings, `threshold_time` \[s\] is the
//! sub-sample instant of the last one (start time + (index + frac)·Ts; −1 before the first),
//! `threshold_angle` \[rad\] the angle it was fused as (θ_th, or the peak-slope angle), and
//! `dog_response` \[V per sample\] the latest DOG response (at sample `delay` before the
//! newest input; 0 until the kernel has filled).
//!
//! A numerical failure of the filter (loss of positive definiteness, non-finite state) at any
//! sample refuses the step with fmi2Error naming the sample; nothing changes (the one rule of
//! `fmus::estimator::run_samples`), so the importer can go on or restore a saved state.
//!
//! Defaults: Table 4.2 and SPEC §3.5 (`Ts`, `omega_n`, `zeta`, `R_s`, `V_bias`, `theta_th`,
//! `dog_width`, `dog_sigma`); J, Cdr0, theta0_dr the SPEC §5.1 feasible point; C0, theta0, Cb the
//! CombSensor defaults; `R_cap` = 0.0435² V² (Table 4.2's σ_n); `dog_min_response` ≈ 5 standard
//! deviations of the DOG response to that noise at σ = 15; `R_theta_th` (1 mrad)², `Q_theta` 0,
//! `Q_omega` 1e-3 (rad/s)²; `jacobian` 1 (SPEC §3.5: Table 4.1's form). The case B identification (python/memscosim/case_b/ident.py) supplies
//! the values of its plant.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use serde::{Deserialize, Serialize};

use super::estimator::{
    estimate_rows, estimator_fmu, initial_state_rows, run_samples, Estimate, InitialState, SampledCore,
};
use crate::estimation::dog::{DogConfig, DogDesign};
use crate::estimation::hybrid_ekf::{
    CombSensorModel, CrossingFusion, CrossingModel, Discretisation, HybridEkf, Jacobian, ProcessModel,
    ScannerProcessParams, ThresholdModel,
};
use fmu_export::vars::{bool_output, bool_param, int_output, int_param, real_input, real_output, real_param, Var};
use fmu_export::{Context, DefaultExperiment, Model, StateInfo};
use mems_core::profile::CapacitanceProfile;
use mems_core::state_check::{ensure, finite, same_time};

/// The parameters, with the documented start values (module doc; the variable table takes its
/// start values from this `Default`, so they are written once).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThresholdEstimatorParams {
    pub Ts: f64,
    pub omega_n: f64,
    pub zeta: f64,
    pub J: f64,
    pub cdr0: f64,
    pub theta0_dr: f64,
    pub profile: i32,
    pub c0: f64,
    pub theta0: f64,
    pub cb: f64,
    pub theta_th: f64,
    pub n_g: f64,
    pub n_theta: f64,
    pub r_s: f64,
    pub v_bias: f64,
    pub R_cap: f64,
    pub R_theta_th: f64,
    pub Q_theta: f64,
    pub Q_omega: f64,
    pub dog_width: i32,
    pub dog_sigma: f64,
    pub dog_min_response: f64,
    pub dog_look_behind: i32,
    pub hybrid: bool,
    pub discretisation: i32,
    pub crossing_fusion: i32,
    pub crossing_model: i32,
    pub jacobian: i32,
    pub initial: InitialState,
}

impl Default for ThresholdEstimatorParams {
    fn default() -> Self {
        ThresholdEstimatorParams {
            Ts: 2e-6,
            omega_n: 2.0 * std::f64::consts::PI * 624.6,
            zeta: 0.0066,
            J: 1e-12,
            cdr0: 30e-12,
            theta0_dr: 0.2,
            profile: 1,
            c0: 1e-12,
            theta0: 0.05,
            cb: 5e-12,
            theta_th: 0.0037,
            n_g: 3.4e-3,
            n_theta: 200.0,
            r_s: 10e6,
            v_bias: 10.0,
            R_cap: 0.0435 * 0.0435,
            R_theta_th: 1e-6,
            Q_theta: 0.0,
            Q_omega: 1e-3,
            dog_width: 400,
            dog_sigma: 15.0,
            dog_min_response: 1.4e-3,
            dog_look_behind: 0,
            hybrid: true,
            discretisation: 1,
            crossing_fusion: 1,
            crossing_model: 1,
            jacobian: 1,
            initial: InitialState { theta: 0.0, omega: 0.0, P_theta: 1e-6, P_omega: 1.0 },
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ThresholdEstimator {
    // inputs
    v_drive: f64,
    y_cap: f64,
    p: ThresholdEstimatorParams,
    // derived at initialisation: the filter and its state
    filter: Option<HybridEkf>,
    /// the filter as it was before a step of several samples (estimator::run_samples; made at
    /// the first such step, not part of a state)
    #[serde(skip)]
    backup: Option<HybridEkf>,
    start_time: Option<f64>,
    // outputs
    est: Estimate,
    event: bool,
    count: i32,
    last_time: f64,
    last_angle: f64,
    response: f64,
}

/// What a step changes besides the filter (restored with it when a sample fails).
#[derive(Clone, Copy)]
struct StepOut {
    start_time: Option<f64>,
    est: Estimate,
    event: bool,
    count: i32,
    last_time: f64,
    last_angle: f64,
}

impl SampledCore for HybridEkf {
    fn copy_from(&mut self, src: &Self) {
        HybridEkf::copy_from(self, src);
    }
}

estimator_fmu!(ThresholdEstimator, p.initial, est);

impl ThresholdEstimator {
    fn shape(&self) -> CapacitanceProfile {
        if self.p.profile == 1 {
            CapacitanceProfile::Gaussian {
                c0: self.p.c0,
                theta0: self.p.theta0,
                cb: self.p.cb,
                theta_th: self.p.theta_th,
            }
        } else {
            CapacitanceProfile::Logistic {
                n_g: self.p.n_g,
                n_theta: self.p.n_theta,
                theta_th: self.p.theta_th,
                c0: self.p.c0,
                cb: self.p.cb,
                r_s: self.p.r_s,
                v_bias: self.p.v_bias,
            }
        }
    }

    /// Builds the filter from the parameters; messages name the variable and its value.
    fn build(&self) -> Result<HybridEkf, String> {
        if !(self.p.Ts > 0.0) {
            return Err(format!("Ts = {:e} s must be positive", self.p.Ts));
        }
        self.p.initial.validate()?;
        if self.p.profile == 1 && !(self.p.theta0 > 0.0) {
            return Err(format!("theta0 = {:e} rad must be positive (profile = 1, Gaussian)", self.p.theta0));
        }
        if self.p.profile == 2 && !(self.p.n_g * self.p.n_theta > 0.0) {
            return Err(format!(
                "N_g = {:e} V.s/rad and N_theta = {:e} /rad must have a positive product (profile = 2: the capacitance maximum at theta_th)",
                self.p.n_g, self.p.n_theta
            ));
        }
        if self.p.profile == 1 && !(self.p.c0 > 0.0) {
            return Err(format!(
                "C0 = {:e} F must be positive (profile = 1: the capacitance maximum at theta_th)",
                self.p.c0
            ));
        }
        let params = ScannerProcessParams {
            omega_n: self.p.omega_n,
            zeta: self.p.zeta,
            J: self.p.J,
            cdr0: self.p.cdr0,
            theta0_dr: self.p.theta0_dr,
        };
        let scheme =
            if self.p.discretisation == 2 { Discretisation::ExactLinear } else { Discretisation::ForwardEuler };
        let process = ProcessModel::new(params, self.p.Ts, self.p.Q_theta, self.p.Q_omega, scheme)?;
        let sensor = CombSensorModel::new(self.shape(), self.p.r_s, self.p.v_bias, self.p.R_cap, self.p.R_theta_th)?;
        let fusion = if self.p.crossing_fusion == 2 { CrossingFusion::SubSample } else { CrossingFusion::AtSample };
        let crossing = if self.p.crossing_model == 2 { CrossingModel::PeakSlope } else { CrossingModel::Threshold };
        let jacobian = if self.p.jacobian == 2 { Jacobian::Full } else { Jacobian::PseudoLinear };
        let model = ThresholdModel::new(process, sensor, fusion).with_crossing(crossing).with_jacobian(jacobian);
        let cfg = DogConfig {
            look_behind: (self.p.dog_look_behind > 0).then_some(self.p.dog_look_behind as usize),
            ..DogConfig::new(self.p.dog_width.max(0) as usize, self.p.dog_sigma, self.p.dog_min_response)
        };
        let design = DogDesign::new(&cfg)?;
        HybridEkf::new(model, design, self.p.initial.estimate(), self.p.hybrid)
    }
}

type M = ThresholdEstimator;

fn vars() -> Vec<Var<M>> {
    let d = ThresholdEstimatorParams::default();
    let mut v = vec![
        real_input("v_drive", 0.0, "V", "drive voltage, held over each sample", |m: &M| m.v_drive, |m, x| m.v_drive = x),
        real_input("y_cap", 0.0, "V", "comb sensing voltage (transimpedance output)", |m: &M| m.y_cap, |m, x| m.y_cap = x),
        real_param("Ts", d.Ts, "s", "sample period (500 kHz, Table 4.2); a communication step must be a positive integer multiple of it; at least 1e-10 s (10 GHz), so that the samples of a step stay bounded by its length", |m: &M| m.p.Ts, |m, x| m.p.Ts = x)
            .bounds(Some(1e-10), None),
        real_param("omega_n", d.omega_n, "rad/s", "natural frequency of the tilt mode (identified from the ring-down, section 4.4.2)", |m: &M| m.p.omega_n, |m, x| m.p.omega_n = x)
            .bounds(Some(0.0), None),
        real_param("zeta", d.zeta, "1", "damping ratio of the tilt mode (section 4.4.2)", |m: &M| m.p.zeta, |m, x| m.p.zeta = x).bounds(Some(0.0), None),
        real_param("J", d.J, "kg.m2", "moment of inertia (drive torque / J; SPEC 5.1 feasible point)", |m: &M| m.p.J, |m, x| m.p.J = x).bounds(Some(0.0), None),
        real_param("Cdr0", d.cdr0, "F", "peak of the Gaussian drive capacitance Cdr0*exp(-(theta/theta0_dr)^2) (Eq. 67)", |m: &M| m.p.cdr0, |m, x| m.p.cdr0 = x),
        real_param("theta0_dr", d.theta0_dr, "rad", "angular width of the drive capacitance", |m: &M| m.p.theta0_dr, |m, x| m.p.theta0_dr = x)
            .bounds(Some(1e-9), None),
        int_param("profile", d.profile, Some(1), Some(2), "sensing capacitance profile: 1 Gaussian, 2 logistic gain (Eq. 74-75), as CombSensor", |m: &M| m.p.profile, |m, x| m.p.profile = x),
        real_param("C0", d.c0, "F", "peak sensing capacitance above Cb (Gaussian amplitude; logistic: C(theta_th) = C0 + Cb)", |m: &M| m.p.c0, |m, x| m.p.c0 = x),
        real_param("theta0", d.theta0, "rad", "Gaussian width of the sensing capacitance", |m: &M| m.p.theta0, |m, x| m.p.theta0 = x).bounds(Some(1e-9), None),
        real_param("Cb", d.cb, "F", "sensing capacitance bias", |m: &M| m.p.cb, |m, x| m.p.cb = x),
        real_param("theta_th", d.theta_th, "rad", "threshold angle: maximum of the sensing capacitance (section 4.4.2)", |m: &M| m.p.theta_th, |m, x| m.p.theta_th = x),
        real_param("N_g", d.n_g, "V.s/rad", "logistic gain normalisation (profile = 2)", |m: &M| m.p.n_g, |m, x| m.p.n_g = x),
        real_param("N_theta", d.n_theta, "1/rad", "logistic angle normalisation (profile = 2)", |m: &M| m.p.n_theta, |m, x| m.p.n_theta = x),
        real_param("R_s", d.r_s, "Ohm", "transimpedance feedback resistance (Table 4.2)", |m: &M| m.p.r_s, |m, x| m.p.r_s = x).bounds(Some(0.0), None),
        real_param("V_bias", d.v_bias, "V", "sensing bias voltage (Table 4.2)", |m: &M| m.p.v_bias, |m, x| m.p.v_bias = x),
        real_param("R_cap", d.R_cap, "V2", "variance of the y_cap noise (Table 4.2: sigma_n = 0.0435 V)", |m: &M| m.p.R_cap, |m, x| m.p.R_cap = x)
            .bounds(Some(0.0), None),
        real_param("R_theta_th", d.R_theta_th, "rad2", "variance of the angle at a detected crossing (from detection-error statistics)", |m: &M| m.p.R_theta_th, |m, x| m.p.R_theta_th = x)
            .bounds(Some(0.0), None),
        real_param("Q_theta", d.Q_theta, "rad2", "process noise variance of the angle per sample", |m: &M| m.p.Q_theta, |m, x| m.p.Q_theta = x).bounds(Some(0.0), None),
        real_param("Q_omega", d.Q_omega, "rad2/s2", "process noise variance of the angular velocity per sample", |m: &M| m.p.Q_omega, |m, x| m.p.Q_omega = x)
            .bounds(Some(0.0), None),
        int_param("dog_width", d.dog_width, Some(4), Some(8192), "DOG filter width w [samples] (Table 4.2); detections are known w/2 samples late", |m: &M| m.p.dog_width, |m, x| m.p.dog_width = x),
        real_param("dog_sigma", d.dog_sigma, "1", "standard deviation of the DOG filter [samples] (Table 4.2)", |m: &M| m.p.dog_sigma, |m, x| m.p.dog_sigma = x)
            .bounds(Some(0.5), None),
        real_param("dog_min_response", d.dog_min_response, "V", "detection floor on the DOG response [V per sample]: local maxima at or below it are not crossings", |m: &M| m.p.dog_min_response, |m, x| m.p.dog_min_response = x),
        int_param("dog_look_behind", d.dog_look_behind, Some(0), Some(8192), "non-maximum suppression look-behind and refractory time [samples]; 0: dog_width/2", |m: &M| m.p.dog_look_behind, |m, x| m.p.dog_look_behind = x),
        bool_param("hybrid", d.hybrid, "fuse the detected threshold crossings (false: the plain EKF on the same data)", |m: &M| m.p.hybrid, |m, x| m.p.hybrid = x),
        int_param("discretisation", d.discretisation, Some(1), Some(2), "process discretisation: 1 forward Euler (Eq. 70), 2 exact exponential of the linear part", |m: &M| m.p.discretisation, |m, x| m.p.discretisation = x),
        int_param("crossing_fusion", d.crossing_fusion, Some(1), Some(2), "angle row of a crossing: 1 at its sample (Table 4.1), 2 with the sub-sample fraction (H = [1, frac*Ts])", |m: &M| m.p.crossing_fusion, |m, x| m.p.crossing_fusion = x),
        int_param("crossing_model", d.crossing_model, Some(1), Some(2), "angle a crossing measures: 1 theta_th (Table 4.1), 2 the angle of steepest rise of the noise-free y_cap at the a-priori amplitude", |m: &M| m.p.crossing_model, |m, x| m.p.crossing_model = x),
        int_param("jacobian", d.jacobian, Some(1), Some(2), "linearisation of the y_cap row: 1 pseudo-linear H = [0, h_cap(theta)] (Table 4.1), 2 the full Jacobian of h_cap(theta)*omega, H = [h_cap'(theta)*omega, h_cap(theta)]", |m: &M| m.p.jacobian, |m, x| m.p.jacobian = x),
    ];
    v.extend(initial_state_rows(d.initial));
    v.extend(estimate_rows("estimated tilt angle at t + h (a priori: all measurements up to t + h - Ts)"));
    v.extend([
        bool_output(
            "threshold_event",
            "the detector reported a crossing in the last step (fused if hybrid)",
            |m: &M| m.event,
        ),
        int_output("threshold_count", "crossings reported by the detector so far", |m: &M| m.count),
        real_output(
            "threshold_time",
            "s",
            "sub-sample instant of the last reported crossing (-1 before the first)",
            |m: &M| m.last_time,
        ),
        real_output(
            "threshold_angle",
            "rad",
            "angle the last crossing was fused as (theta_th or the peak-slope angle)",
            |m: &M| m.last_angle,
        ),
        real_output(
            "dog_response",
            "V",
            "latest DOG response [V per sample] (0 until the kernel has filled)",
            |m: &M| m.response,
        ),
    ]);
    v
}

impl Model for ThresholdEstimator {
    const MODEL_IDENTIFIER: &'static str = "ThresholdEstimator";
    const DESCRIPTION: &'static str =
        "Case B motion estimator: causal derivative-of-Gaussian threshold-crossing detector and hybrid EKF (Table 4.1) with late crossings fused at their instant";
    const DOCUMENTATION: &'static str = include_str!("threshold_estimator.md");
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> =
        Some(DefaultExperiment { start_time: 0.0, stop_time: 0.01, step_size: 2e-6 });

    fmu_export::variable_table!(ThresholdEstimator, vars);
    fmu_export::array_table!(ThresholdEstimator, crate::fmus::estimator::estimate_arrays::<ThresholdEstimator>);

    fn new(_ctx: &Context) -> Result<Self, String> {
        let p = ThresholdEstimatorParams::default();
        Ok(ThresholdEstimator {
            v_drive: 0.0,
            y_cap: 0.0,
            p,
            filter: None,
            backup: None,
            start_time: None,
            est: p.initial.estimate(),
            event: false,
            count: 0,
            last_time: -1.0,
            last_angle: 0.0,
            response: 0.0,
        })
    }

    fn initialize(&mut self) -> Result<(), String> {
        let f = self.build()?;
        self.filter = Some(f);
        self.est = self.p.initial.estimate();
        self.start_time = None;
        self.event = false;
        self.count = 0;
        self.last_time = -1.0;
        self.last_angle = 0.0;
        self.response = 0.0;
        Ok(())
    }

    fn sample_time(&self) -> Option<f64> {
        Some(self.p.Ts)
    }

    fn do_step(&mut self, t: f64, h: f64, n_samples: u64) -> Result<(), String> {
        let f = self.filter.as_mut().ok_or("the estimator is not initialised")?;
        let ts = self.p.Ts;
        let (v, y) = (self.v_drive, self.y_cap);
        let mut out = StepOut {
            start_time: self.start_time,
            est: self.est,
            event: false,
            count: self.count,
            last_time: self.last_time,
            last_angle: self.last_angle,
        };
        run_samples(f, &mut self.backup, &mut out, n_samples, |f, out, k| {
            let t0 = *out.start_time.get_or_insert(t - f.counters().samples as f64 * ts);
            let o = f.step(v, y).map_err(|e| {
                format!(
                    "hybrid EKF sample {} of {n_samples} at t = {:?} s (step from t = {t:?} s, h = {h:?} s): {e}; the step is refused, the estimate stays at t = {t:?} s",
                    k + 1,
                    t + k as f64 * ts
                )
            })?;
            out.est = *f.prior();
            if let Some(d) = o.detection {
                out.event = true;
                out.count = out.count.saturating_add(1);
                out.last_time = t0 + d.time_index() * ts;
                let at = f.history_prior(d.index).map(|e| e.x).unwrap_or(o.posterior.x);
                out.last_angle = f.model().crossing_angle(&at);
            }
            Ok(())
        })?;
        (self.start_time, self.est, self.event, self.count, self.last_time, self.last_angle) =
            (out.start_time, out.est, out.event, out.count, out.last_time, out.last_angle);
        self.response = f.detector().response().unwrap_or(0.0);
        Ok(())
    }

    /// The filter as [`HybridEkf::check_restored`] requires (against the one the parameters
    /// give); the time it has run from `start_time` (which is the experiment's start, set at
    /// the first step) consistent with the instance time: `samples·Ts` after the start to the
    /// rounding of the communication steps (a failed step changes nothing); no missing samples
    /// (the inputs are always finite); the outputs those of the filter: the estimate its prior,
    /// the count its detections, the time and angle of the last one where they are known, the
    /// DOG response the detector's.
    fn accept_state(&mut self, fresh: &Self, info: &StateInfo) -> Result<(), String> {
        let (Some(f), Some(f0)) = (&self.filter, &fresh.filter) else {
            return Err("filter = None: a state saved after initialisation holds the filter".into());
        };
        f.check_restored(f0).map_err(|e| format!("filter: {e}"))?;
        let (c, det) = (f.counters(), f.detector());
        let ts = self.p.Ts;
        // time: the layer's clock is start + Σh with |h − n·Ts| ≤ 1e-9·h per step
        let scale = 2.0 * (info.time - info.start).abs() + info.start.abs() + ts;
        let t0 = match self.start_time {
            None => {
                ensure(c.samples == 0 && det.samples() == 0, || {
                    format!("start_time = None (no step yet) but the filter has consumed {} samples", c.samples)
                })?;
                ensure(info.time == info.start, || {
                    format!(
                        "start_time = None (no step yet), but the instance time {:?} s is not the start {:?} s",
                        info.time, info.start
                    )
                })?;
                info.start
            }
            Some(t0) => {
                // the time of the first step: exactly the experiment's start (its clock was at
                // start + 0·0 then)
                ensure(t0 == info.start, || {
                    format!("start_time = {t0:?} s is not the experiment's start {:?} s", info.start)
                })?;
                let t = t0 + c.samples as f64 * ts;
                same_time("start_time + samples*Ts", t, info.time, scale)
                    .map_err(|e| format!("{e} (samples = {}, Ts = {ts:e} s)", c.samples))?;
                t0
            }
        };
        ensure(c.missing_y == 0 && det.missing() == 0, || {
            format!("filter: {} missing (NaN) samples, but the inputs of this FMU are always finite", det.missing())
        })?;
        // outputs (finite even in a state saved in the Error state: this FMU never has a
        // non-finite output)
        finite("threshold_time", self.last_time)?;
        finite("threshold_angle", self.last_angle)?;
        finite("dog_response", self.response)?;
        ensure(self.est == *f.prior(), || {
            format!(
                "theta, omega, P_theta, P_omega ({:?}, {:?}) are not the filter's prior estimate",
                self.est.x, self.est.P
            )
        })?;
        let count = c.detections.min(i32::MAX as u64) as i32;
        ensure(self.count == count, || {
            format!("threshold_count = {} is not the filter's {} detections", self.count, c.detections)
        })?;
        if count == 0 {
            ensure(self.last_time == -1.0 && self.last_angle == 0.0 && !self.event, || {
                format!("threshold_time = {:?}, threshold_angle = {:?}, threshold_event = {} before the first detection (must be -1, 0, false)", self.last_time, self.last_angle, self.event)
            })?;
        } else if let Some(j) = f.last_reported_crossing() {
            // t0 + (j + frac)·Ts with |frac| ≤ ½ (and the rounding of j + frac as f64)
            let at = t0 + j as f64 * ts;
            let tol = ts * (0.5 + 1e-12 * j as f64) + 1e-12 * at.abs();
            ensure((self.last_time - at).abs() <= tol, || {
                format!(
                    "threshold_time = {:?} s is not within half a sample of the last crossing (sample {j}, {at:?} s)",
                    self.last_time
                )
            })?;
            // the angle at the crossing's a-priori estimate, while the history still holds it
            // (then it held it when the crossing was reported, and nothing has rewritten it)
            let want = match f.model().crossing {
                CrossingModel::Threshold => Some(f.model().sensor.theta_th()),
                CrossingModel::PeakSlope => f.history_prior(j).map(|e| f.model().crossing_angle(&e.x)),
            };
            if let Some(a) = want {
                ensure(self.last_angle == a, || {
                    format!(
                        "threshold_angle = {:?} is not the angle {a:?} of the last crossing (sample {j})",
                        self.last_angle
                    )
                })?;
            }
        } else if f.model().crossing == CrossingModel::Threshold {
            let th = f.model().sensor.theta_th();
            ensure(self.last_angle == th, || {
                format!("threshold_angle = {:?} is not theta_th = {th:?} (crossing_model = 1)", self.last_angle)
            })?;
        }
        let r = det.response().unwrap_or(0.0);
        ensure(self.response == r, || {
            format!("dog_response = {:e} is not the detector's latest response {r:e}", self.response)
        })
    }
}

#[cfg(test)]
#[path = "tests/threshold_estimator.rs"]
mod tests;
