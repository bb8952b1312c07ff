//! `ScannerEstimator` — the case C motion estimator (SPEC §3.6, §6.1–6.4, §6.6; dissertation
//! §5.3.2–5.3.4, Algorithms 1 and 2, Table 5.2): the EKF and UKF of
//! [`crate::estimation::scanner`] on the AMDM signal, selected by `filter`, as one sampled FMU,
//! with the per-period amplitude and phase of [`crate::estimation::period_metrics`].
//!
//! - process (Eq. 80–84): `J·θ̈ + b·θ̇ + k·θ = ½·C′(θ)·V²`, first-order Euler at `Ts` (`euler = 1`,
//!   Eq. 82; `2` semi-implicit), `Q = Q_theta·[[Ts⁴/4, Ts³/2], [Ts³/2, Ts²]]`;
//! - measurement (Eq. 104–107): `y_cap = a_cir·C(θ(t − delay)) + b_cir + v`, `v ~ N(0, R)`,
//!   `C(θ) = C0·exp(−(θ/θ0)²) + Cb`; the delay is handled exactly by filtering on the delayed
//!   time line (scanner.rs module docs);
//! - UKF: scaled sigma points `ukf_alpha`, `ukf_beta`, `ukf_kappa`, guarded covariance (Cholesky
//!   repair, Joseph re-computation, EKF fallback; counted in `cholesky_repairs`, `joseph_repairs`,
//!   `ekf_fallbacks`).
//!
//! # Timing
//!
//! A communication step from t to t + h must be n = h/Ts samples (the layer refuses anything
//! else). Each sample consumes `v_drive` and `y_cap` as set at the start of the step (use
//! h = Ts in a coupled simulation). After the step:
//! - `theta`, `omega`, `P_theta`, `P_omega` are the estimate at t + h: the filter's posterior on
//!   the delayed time line (t + h − Ts − lag·Ts, lag = ⌊delay/Ts⌋) propagated with the stored
//!   drive over the last lag + 1 samples, maintained per sample at O(1) (`present`: a first-order
//!   slide of that propagation, recomputed exactly every 4·(lag + 1) samples; within 4e-3 σ of
//!   the exact `predict_ahead`, which costs 2.6 µs at lag 175); the common sample by a fast path
//!   (`estimation::scanner` `hot`), compiled for AVX2 + FMA where the processor has them;
//! - `theta_delayed`, `omega_delayed` are that posterior itself and `t_delayed` its time;
//! - `amplitude_deg`, `phase_deg` describe the last complete motion period of the estimate
//!   (half peak-to-peak; phase from the prior drive peak to the angle peak, 360° per motion
//!   period, SPEC §6.4), computed causally on the delayed time line; `period_count` counts the
//!   periods and `period_t_peak` is the time of the last one's angle peak. Until the first
//!   period is complete all four are 0; `phase_deg` is −1 for a period without a prior drive
//!   peak;
//! - with `score_reference = true`, the same period computation runs on the input `theta_ref`
//!   (a reference angle, e.g. the simulated PSD or the plant's truth, sampled with the drive at
//!   the sample instants) and fills `ref_amplitude_deg`, `ref_phase_deg`, `ref_period_count`,
//!   `ref_period_t_peak`: estimate and reference are then scored with literally the same code.
//!   The estimator never uses `theta_ref` otherwise.
//!
//! A sample that fails (the EKF, or the UKF and its EKF fallback, losing positive definiteness)
//! refuses the whole step: everything is rolled back to t (a copy kept without allocation) and
//! the message names the sample, the time and the reason.
//!
//! # Defaults and sign
//!
//! Start values are Table 5.2 (J, k, b, C0, θ0, Cb, a_cir, b_cir, Q_θ = 1e11, R) with the UKF
//! (`filter = 2`), α = 1, β = 2, κ = 0 (non-negative weights), no delay. Case C's identification
//! (python/memscosim/case_c/ident.py) supplies the values of the simulated plant. The sign of θ is
//! not observable (SPEC §6.6): the estimate takes the sign of `theta_init`/`omega_init`, which
//! must not both be 0 (a fixed point of both filters; refused); initialise from the reference
//! at the start of the record.
#![allow(non_snake_case)]
// `!(x > 0.0)` is the NaN-rejecting comparison on purpose
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use serde::{Deserialize, Serialize};

use super::estimator::{estimate_rows, estimator_fmu, initial_state_rows, run_samples, SampledCore};
use crate::estimation::period_metrics::{Period, PeriodMetrics, PeriodMetricsConfig};
use crate::estimation::scanner::{
    same_bits, same_encoding, Estimate, Euler, FilterKind, ScannerFilter as Core, ScannerFilterParams,
};
use fmu_export::vars::{bool_param, int_output, int_param, real_input, real_output, real_param, Var};
use fmu_export::{Context, DefaultExperiment, Model, StateInfo};
use mems_core::state_check::{ensure, same_time};

/// What the outputs show of one stream of periods.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
struct PeriodOut {
    amplitude_deg: f64,
    phase_deg: f64,
    count: i32,
    t_peak: f64,
}

impl PeriodOut {
    fn record(&mut self, p: &Period) {
        self.amplitude_deg = p.amplitude_deg();
        self.phase_deg = if p.phase_deg.is_finite() { p.phase_deg } else { -1.0 };
        self.count = self.count.saturating_add(1);
        self.t_peak = p.t_peak;
    }

    /// What the outputs show after the periods of `m` (none: the defaults).
    fn of(m: Option<&PeriodMetrics>) -> PeriodOut {
        let mut o = PeriodOut::default();
        if let Some((m, p)) = m.and_then(|m| m.last().map(|p| (m, p))) {
            o.record(p);
            o.count = i32::try_from(m.count()).unwrap_or(i32::MAX);
        }
        o
    }

    /// Equal bit for bit.
    fn same_bits(&self, o: &PeriodOut) -> bool {
        let b = |p: &PeriodOut| (p.amplitude_deg.to_bits(), p.phase_deg.to_bits(), p.count, p.t_peak.to_bits());
        b(self) == b(o)
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScannerEstimator {
    // inputs
    v_drive: f64,
    y_cap: f64,
    theta_ref: f64,
    // parameters (the core's, with the FMU's Integer codes)
    p: ScannerFilterParams,
    filter: i32,
    euler: i32,
    score_reference: bool,
    // derived at initialisation
    core: Option<Core>,
    reference: Option<PeriodMetrics>,
    /// both as they were before a step of several samples (estimator::run_samples; made at
    /// the first such step, not part of a state)
    #[serde(skip)]
    backup: Option<Cores>,
    /// samples consumed (the reference's time line)
    n: u64,
    t_start: f64,
    // outputs
    present: Estimate,
    delayed: Estimate,
    t_delayed: f64,
    nis: f64,
    est_periods: PeriodOut,
    ref_periods: PeriodOut,
}

type M = ScannerEstimator;

/// The estimator and the reference's metrics: what a step advances, as one
/// [`SampledCore`] (each sample of the estimator is transactional: it computes, then commits).
#[derive(Clone, Debug)]
struct Cores {
    filter: Core,
    reference: Option<PeriodMetrics>,
}

impl SampledCore for Cores {
    fn copy_from(&mut self, src: &Self) {
        self.filter.copy_from(&src.filter);
        match (&mut self.reference, &src.reference) {
            (Some(a), Some(b)) => a.copy_from(b),
            (a, b) => a.clone_from(b),
        }
    }
}

estimator_fmu!(ScannerEstimator, p.initial, present);

fn guard_count(m: &M, f: fn(&crate::estimation::scanner::FilterStats) -> u64) -> i32 {
    m.core.as_ref().map_or(0, |c| i32::try_from(f(c.stats())).unwrap_or(i32::MAX))
}

fn vars() -> Vec<Var<M>> {
    let d = ScannerFilterParams::default();
    let mut v = vec![
        real_input("v_drive", 0.0, "V", "drive voltage on the shared electrodes (without the carrier), held over each sample", |m: &M| m.v_drive, |m, x| m.v_drive = x),
        real_input("y_cap", 0.0, "V", "AMDM circuit output", |m: &M| m.y_cap, |m, x| m.y_cap = x),
        real_input("theta_ref", 0.0, "rad", "reference angle for scoring (score_reference); never used by the filters", |m: &M| m.theta_ref, |m, x| m.theta_ref = x),
        real_param("Ts", d.Ts, "s", "sample period; a communication step must be a positive integer multiple of it; at least 1e-10 s (10 GHz), so that the samples of a step stay bounded by its length", |m: &M| m.p.Ts, |m, x| m.p.Ts = x)
            .bounds(Some(1e-10), None),
        real_param("J", d.J, "kg.m2", "moment of inertia (Table 5.2)", |m: &M| m.p.J, |m, x| m.p.J = x).bounds(Some(0.0), None),
        real_param("k", d.k, "N.m/rad", "torsional stiffness (Table 5.2)", |m: &M| m.p.k, |m, x| m.p.k = x).bounds(Some(0.0), None),
        real_param("b", d.b, "N.m.s/rad", "viscous damping (Table 5.2)", |m: &M| m.p.b, |m, x| m.p.b = x).bounds(Some(0.0), None),
        real_param("C0", d.C0, "F", "Gaussian capacitance amplitude (Table 5.2)", |m: &M| m.p.C0, |m, x| m.p.C0 = x).bounds(Some(0.0), None),
        real_param("theta0", d.theta0, "rad", "Gaussian capacitance width (Table 5.2)", |m: &M| m.p.theta0, |m, x| m.p.theta0 = x).bounds(Some(0.0), None),
        real_param("Cb", d.Cb, "F", "capacitance bias (parasitic, Table 5.2)", |m: &M| m.p.Cb, |m, x| m.p.Cb = x).bounds(Some(0.0), None),
        real_param("a_cir", d.a_cir, "V/F", "lumped circuit gain, y = a_cir*C + b_cir (Table 5.2: -0.3574 V/pF)", |m: &M| m.p.a_cir, |m, x| m.p.a_cir = x),
        real_param("b_cir", d.b_cir, "V", "lumped circuit offset (Table 5.2)", |m: &M| m.p.b_cir, |m, x| m.p.b_cir = x),
        real_param("Q_theta", d.Q_theta, "rad2/s4", "process noise: variance of the angular acceleration per sample (Eq. 84; Table 5.2's Q_a)", |m: &M| m.p.Q_theta, |m, x| m.p.Q_theta = x)
            .bounds(Some(0.0), None),
        real_param("R", d.R, "V2", "measurement noise variance (Table 5.2)", |m: &M| m.p.R, |m, x| m.p.R = x).bounds(Some(0.0), None),
        int_param("filter", d.filter.code(), Some(1), Some(2), "1 EKF (Algorithm 1), 2 UKF (Algorithm 2)", |m: &M| m.filter, |m, x| m.filter = x),
        int_param("euler", 1, Some(1), Some(2), "process discretisation: 1 explicit Euler (Eq. 82), 2 semi-implicit Euler", |m: &M| m.euler, |m, x| m.euler = x),
        real_param("ukf_alpha", d.ukf_alpha, "1", "sigma-point spread alpha (> 0)", |m: &M| m.p.ukf_alpha, |m, x| m.p.ukf_alpha = x).bounds(Some(0.0), None),
        real_param("ukf_beta", d.ukf_beta, "1", "prior-knowledge weight beta (2: Gaussian)", |m: &M| m.p.ukf_beta, |m, x| m.p.ukf_beta = x),
        real_param("ukf_kappa", d.ukf_kappa, "1", "secondary scaling kappa (alpha^2*(2 + kappa) > 0)", |m: &M| m.p.ukf_kappa, |m, x| m.p.ukf_kappa = x),
        real_param("delay", d.delay, "s", "calibrated circuit delay: y_cap at t reflects theta(t - delay)", |m: &M| m.p.delay, |m, x| m.p.delay = x)
            .bounds(Some(0.0), None),
    ];
    v.extend(initial_state_rows(d.initial));
    v.extend([bool_param(
        "score_reference",
        false,
        "run the period metrics on theta_ref too (ref_* outputs)",
        |m: &M| m.score_reference,
        |m, x| m.score_reference = x,
    )]);
    v.extend(estimate_rows("estimated angle at t + h (delayed posterior predicted over the delay)"));
    v.extend([
        real_output("amplitude_deg", "deg", "half peak-to-peak angle of the last complete motion period (0 before the first)", |m: &M| m.est_periods.amplitude_deg),
        real_output("phase_deg", "deg", "phase from the prior drive peak to the angle peak of the last complete period, 360 deg per motion period (SPEC 6.4; -1 without a drive peak, 0 before the first period)", |m: &M| m.est_periods.phase_deg),
        int_output("period_count", "motion periods of the estimate completed so far", |m: &M| m.est_periods.count),
        real_output("period_t_peak", "s", "time of the angle peak of the last complete period", |m: &M| m.est_periods.t_peak),
        real_output("theta_delayed", "rad", "filter posterior of the angle at t_delayed", |m: &M| m.delayed.x[0]),
        real_output("omega_delayed", "rad/s", "filter posterior of the angular velocity at t_delayed", |m: &M| m.delayed.x[1]),
        real_output("t_delayed", "s", "time of the posterior: t + h - Ts - floor(delay/Ts)*Ts (the start time before the first update)", |m: &M| m.t_delayed),
        real_output("nis", "1", "normalised innovation squared of the last update", |m: &M| m.nis),
        real_output("ref_amplitude_deg", "deg", "amplitude_deg computed on theta_ref (score_reference)", |m: &M| m.ref_periods.amplitude_deg),
        real_output("ref_phase_deg", "deg", "phase_deg computed on theta_ref (score_reference)", |m: &M| m.ref_periods.phase_deg),
        int_output("ref_period_count", "motion periods of theta_ref completed so far", |m: &M| m.ref_periods.count),
        real_output("ref_period_t_peak", "s", "time of the angle peak of the last complete period of theta_ref", |m: &M| m.ref_periods.t_peak),
        int_output("cholesky_repairs", "UKF samples whose covariance needed symmetrising and jitter", |m: &M| guard_count(m, |s| s.cholesky_repairs)),
        int_output("joseph_repairs", "UKF samples whose posterior was recomputed in Joseph form", |m: &M| guard_count(m, |s| s.joseph_repairs)),
        int_output("ekf_fallbacks", "UKF samples done by the EKF step", |m: &M| guard_count(m, |s| s.ekf_fallbacks)),
    ]);
    v
}

impl ScannerEstimator {
    fn reset_outputs(&mut self) {
        self.present = self.p.initial_estimate();
        self.delayed = self.present;
        self.t_delayed = self.t_start;
        self.nis = 0.0;
        self.est_periods = PeriodOut::default();
        self.ref_periods = PeriodOut::default();
        self.n = 0;
    }
}

impl Model for ScannerEstimator {
    const MODEL_IDENTIFIER: &'static str = "ScannerEstimator";
    const DESCRIPTION: &'static str =
        "Case C motion estimator: EKF or UKF of the shared-electrode scanner (Euler parametric-resonance model, lumped AMDM measurement with calibrated delay, guarded covariance) with causal per-period amplitude and phase";
    const DOCUMENTATION: &'static str = include_str!("scanner_estimator.md");
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> =
        Some(DefaultExperiment { start_time: 0.0, stop_time: 1e-3, step_size: 1e-7 });

    fmu_export::variable_table!(ScannerEstimator, vars);
    fmu_export::array_table!(ScannerEstimator, crate::fmus::estimator::estimate_arrays::<ScannerEstimator>);

    fn new(ctx: &Context) -> Result<Self, String> {
        let _ = ctx;
        let p = ScannerFilterParams::default();
        let mut m = ScannerEstimator {
            v_drive: 0.0,
            y_cap: 0.0,
            theta_ref: 0.0,
            p,
            filter: p.filter.code(),
            euler: 1,
            score_reference: false,
            core: None,
            reference: None,
            backup: None,
            n: 0,
            t_start: 0.0,
            present: p.initial_estimate(),
            delayed: p.initial_estimate(),
            t_delayed: 0.0,
            nis: 0.0,
            est_periods: PeriodOut::default(),
            ref_periods: PeriodOut::default(),
        };
        m.reset_outputs();
        Ok(m)
    }

    fn initialize(&mut self) -> Result<(), String> {
        self.p.filter = FilterKind::from_code(self.filter)?;
        self.p.euler = Euler::from_code(self.euler)?;
        if !(self.p.Ts > 0.0) {
            return Err(format!("Ts = {:e} s must be positive", self.p.Ts));
        }
        // the start time is the layer's: outputs before the first step describe it; the FMI
        // layer re-anchors time at t0, which the first do_step reports — sample 0 is at t0
        self.core = Some(Core::new(self.p, 0.0)?);
        self.backup = None;
        self.reference = if self.score_reference {
            Some(PeriodMetrics::new(PeriodMetricsConfig::for_sampling(self.p.Ts))?)
        } else {
            None
        };
        self.t_start = 0.0;
        self.reset_outputs();
        Ok(())
    }

    fn sample_time(&self) -> Option<f64> {
        Some(self.p.Ts)
    }

    /// A state saved after initialisation (see [`Model::accept_state`]): the parameters and
    /// the cores as `fresh`'s ([`Core::check_restored`], [`PeriodMetrics::check_restored`]),
    /// the sample count and start time consistent with the instance time, and the outputs
    /// what the cores give.
    fn accept_state(&mut self, fresh: &Self, info: &StateInfo) -> Result<(), String> {
        let outputs_finite = !info.error;
        same_encoding("the parameters", &self.p, &fresh.p)?;
        let Some(fc) = fresh.core.as_ref() else { return Err("the rebuilt model has no estimator".into()) };
        let Some(core) = self.core.as_ref() else {
            return Err("a state saved after initialisation holds no estimator".into());
        };
        core.check_restored(fc, outputs_finite).map_err(|e| format!("estimator: {e}"))?;
        // the sample clock and the instance time
        let (n, Ts, t0) = (self.n, self.p.Ts, self.t_start);
        ensure(n == core.samples(), || format!("n = {n} samples, but the estimator consumed {}", core.samples()))?;
        ensure(t0.to_bits() == core.t_start().to_bits(), || {
            format!("t_start = {t0:?} s, but the estimator's is {:?} s", core.t_start())
        })?;
        if n == 0 {
            same_time("the instance time before the first sample", info.time, info.start, Ts)?;
            if t0.to_bits() != fresh.t_start.to_bits() {
                same_time("t_start", t0, info.start, Ts)?;
            }
        } else {
            same_time("t_start", t0, info.start, Ts)?;
            same_time("t_start + n*Ts", t0 + n as f64 * Ts, info.time, Ts)
                .map_err(|e| format!("{e} (n = {n}, Ts = {Ts:e} s)"))?;
        }
        // the reference's metrics, fed with every sample
        let time_of = |i: u64| t0 + i as f64 * Ts;
        ensure(self.reference.is_some() == self.score_reference, || {
            format!("reference metrics {:?} with score_reference = {}", self.reference.is_some(), self.score_reference)
        })?;
        if let (Some(r), Some(fr)) = (&self.reference, &fresh.reference) {
            r.check_restored(fr, n, &time_of).map_err(|e| format!("reference metrics: {e}"))?;
        }
        // the outputs are what the cores give
        ensure(same_bits(&self.present, core.present()), || {
            format!("present = {:?} is not the estimator's present estimate {:?}", self.present, core.present())
        })?;
        let (td, d) = core.delayed_estimate().unwrap_or((fresh.t_delayed, &fresh.delayed));
        ensure(self.t_delayed.to_bits() == td.to_bits() && same_bits(&self.delayed, d), || {
            format!(
                "delayed = {:?} at t_delayed = {:?} s is not the estimator's posterior {d:?} at {td:?} s",
                self.delayed, self.t_delayed
            )
        })?;
        ensure(!(self.nis < 0.0) && (core.stats().updates > 0 || self.nis == 0.0), || {
            format!("nis = {:e} after {} updates", self.nis, core.stats().updates)
        })?;
        let (e, r) = (PeriodOut::of(Some(core.metrics())), PeriodOut::of(self.reference.as_ref()));
        ensure(self.est_periods.same_bits(&e), || {
            format!("the period outputs {:?} are not the estimator's last period {e:?}", self.est_periods)
        })?;
        ensure(self.ref_periods.same_bits(&r), || {
            format!("the reference period outputs {:?} are not the reference's last period {r:?}", self.ref_periods)
        })?;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, n_samples: u64) -> Result<(), String> {
        let filter = self.core.take().ok_or("the estimator is not initialised")?;
        let mut cores = Cores { filter, reference: self.reference.take() };
        let t_start0 = self.t_start;
        if cores.filter.samples() == 0 && self.n == 0 {
            // anchor the sample clock at the first communication point
            self.t_start = t;
            if let Err(e) = cores.filter.set_start_time(t) {
                (self.core, self.reference) = (Some(cores.filter), cores.reference);
                return Err(e);
            }
        }
        let (v, y, theta_ref, ts, t_start) = (self.v_drive, self.y_cap, self.theta_ref, self.p.Ts, self.t_start);
        let name = if self.p.filter == FilterKind::Ekf { "EKF" } else { "UKF" };
        let mut out = (self.n, self.nis, self.est_periods, self.ref_periods);
        let r = run_samples(&mut cores, &mut self.backup, &mut out, n_samples, |c, out, k| {
            let rep = c.filter.step(v, y).map_err(|e| {
                format!(
                    "{name} sample {} of {n_samples} at t = {:?} s (step from t = {t:?} s, h = {h:?} s, v_drive = {v:?} V, y_cap = {y:?} V): {e}; the step is refused, the estimate stays at t = {t:?} s",
                    k + 1,
                    t + k as f64 * ts,
                )
            })?;
            if let Some(info) = rep.info.filter(|i| i.fused) {
                out.1 = info.nis;
            }
            if let Some(p) = c.filter.last_period().filter(|_| rep.period) {
                out.2.record(p);
            }
            if let Some(r) = c.reference.as_mut() {
                if let Some(p) = r.push(t_start + out.0 as f64 * ts, v, theta_ref) {
                    out.3.record(&p);
                }
            }
            out.0 += 1;
            Ok(())
        });
        if r.is_err() && cores.filter.samples() == 0 {
            // the anchor of a first step that failed goes too: nothing changed
            self.t_start = t_start0;
            let _ = cores.filter.set_start_time(t_start0);
        }
        (self.core, self.reference) = (Some(cores.filter), cores.reference);
        r?;
        (self.n, self.nis, self.est_periods, self.ref_periods) = out;
        let core = self.core.as_ref().ok_or("the estimator is not initialised")?;
        self.present = *core.present();
        if let Some((tj, d)) = core.delayed_estimate() {
            self.t_delayed = tj;
            self.delayed = *d;
        }
        Ok(())
    }
}

#[cfg(test)]
#[path = "tests/scanner_estimator.rs"]
mod tests;
