//! Scanner EKF/UKF of case C: the streaming estimator over a record — the filter on the delayed
//! time line, the drive ring, the present-time estimate and the period metrics (the delay
//! handling is described in [`super`]).
#![allow(non_snake_case)]

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use super::hot::{Build, Recursion};
use super::model::check_measurement;
use super::ukf::is_pd2;
use super::{same_bits, same_encoding, Estimate, Euler, FilterKind, ScannerFilterParams, ScannerModel, UpdateInfo};
use crate::estimation::period_metrics::{Period, PeriodMetrics, PeriodMetricsConfig};
use crate::estimation::{symmetrize, EkfError};
use mems_core::fma::{Fused, Separate};
use mems_core::state_check::{all_finite, ensure, finite, same};

/// Counters over a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FilterStats {
    /// samples consumed
    pub samples: u64,
    /// samples whose measurement refers to a time before the start (the first `lag`)
    pub warmup: u64,
    /// measurements fused
    pub updates: u64,
    /// NaN measurements skipped
    pub skipped_nan: u64,
    /// UKF guard events (module docs)
    pub cholesky_repairs: u64,
    pub joseph_repairs: u64,
    pub ekf_fallbacks: u64,
}

/// What [`ScannerFilter::step`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// the filter step (None during the warm-up)
    pub info: Option<UpdateInfo>,
    /// a motion period completed on the delayed time line at this sample: it is
    /// [`ScannerFilter::last_period`] (a flag, not a copy: the report is returned every sample)
    pub period: bool,
}

/// The streaming present-time estimate is recomputed exactly every this many windows (lag + 1
/// samples): the amortised cost of the exact loop is 1/PRESENT_RESYNC model steps per sample,
/// and the first-order error of the slide accumulates in between (`streaming_present_…` test).
pub(super) const PRESENT_RESYNC: u64 = 4;

/// The streaming estimator: the model, the delayed posterior, the drive ring and the period
/// metrics of the estimate. One call of [`step`](Self::step) per sample; allocation-free after
/// `new`; serialisable (FMU state).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerFilter {
    pub(super) model: ScannerModel,
    /// posterior at the delayed sample `j_est()` (the initial estimate before the first update)
    pub(super) est: Estimate,
    /// samples consumed
    pub(super) n: u64,
    /// time of sample 0 \[s\]
    pub(super) t_start: f64,
    /// drive samples, sample i at index i mod len (len = lag + 2)
    pub(super) drive: Vec<f64>,
    /// n mod len: the slot of the next sample
    pub(super) head: usize,
    pub(super) stats: FilterStats,
    pub(super) metrics: PeriodMetrics,
    /// The present-time estimate at t_n (what [`predict_ahead`](Self::predict_ahead) computes),
    /// maintained incrementally ([`present`](Self::present)).
    pub(super) present: Estimate,
    /// Jacobian of the window's propagation, ∂x_n/∂x_j, and its accumulated process noise W
    /// (P_present = Φ·P_j·Φᵀ + W).
    pub(super) phi: Matrix2<f64>,
    pub(super) w: Matrix2<f64>,
    /// g_i = ∂ω⁺/∂θ of the window's step with drive i, in the drive ring's slots: its Jacobian
    /// G_i is [`ScannerModel::jacobian_of`] it (the rest of G is constant).
    pub(super) jac: Vec<f64>,
    /// incremental steps since the last exact recomputation
    pub(super) since_sync: u64,
    /// The Gaussian kernel exp(−(θ/θ0)²) at the posterior's angle est.x\[0\] and at the present
    /// estimate's present.x\[0\], carried from sample to sample (each moved from a kernel at a
    /// nearby angle by
    /// [`CentredGaussian::kernel_moved`](mems_core::profile::CentredGaussian::kernel_moved): one short series instead of a libm
    /// `exp` on the filter's and the slide's chains); recomputed by `exp` at every exact
    /// recomputation of the present estimate, so the rounding of the moves accumulates over at
    /// most 4·(lag + 1) samples (tests: estimates within 1e-12 relative of `exp` per step).
    pub(super) e_est: f64,
    pub(super) e_present: f64,
    /// slide the present estimate by the generic 2×2 products (the reference of the
    /// structured slide; tests only, not part of a state)
    #[serde(skip)]
    pub(super) reference_slide: bool,
    /// the filter step computes its kernel by `exp` (`ScannerModel::{ekf,ukf}_step_xi`, the
    /// reference of the carried kernels; tests only, not part of a state; `e_est` is then not
    /// maintained between the exact recomputations)
    #[serde(skip)]
    pub(super) reference_kernels: bool,
    /// every sample by the general step, none by the fast path ([`super::hot`], whose
    /// reference it is; tests only, not part of a state)
    #[serde(skip)]
    pub(super) reference_step: bool,
    /// run the SSE2 build of the step on a processor with AVX2 too (the reference of the AVX2
    /// build; tests and benchmarks only, not part of a state)
    #[serde(skip)]
    pub(super) baseline_isa: bool,
}

impl ScannerFilter {
    /// An estimator whose sample 0 is at `t_start`, with the default period metrics.
    pub fn new(params: ScannerFilterParams, t_start: f64) -> Result<Self, String> {
        Self::with_metrics(params, t_start, PeriodMetricsConfig::for_sampling(params.Ts))
    }

    pub fn with_metrics(
        params: ScannerFilterParams,
        t_start: f64,
        metrics: PeriodMetricsConfig,
    ) -> Result<Self, String> {
        if !t_start.is_finite() {
            return Err(format!("start time {t_start} must be finite"));
        }
        let model = ScannerModel::new(params)?;
        let e0 = model.gauss(params.initial_estimate().x[0]);
        Ok(ScannerFilter {
            est: params.initial_estimate(),
            n: 0,
            t_start,
            drive: vec![f64::NAN; model.lag + 2],
            head: 0,
            stats: FilterStats::default(),
            metrics: PeriodMetrics::new(metrics)?,
            present: params.initial_estimate(),
            phi: Matrix2::identity(),
            w: Matrix2::zeros(),
            jac: vec![0.0; model.lag + 2],
            since_sync: 0,
            e_est: e0,
            e_present: e0,
            reference_slide: false,
            reference_kernels: false,
            reference_step: false,
            baseline_isa: false,
            model,
        })
    }

    /// The same estimator sliding its present estimate by the generic 2×2 products (the
    /// reference path of the structured slide; for tests and benchmarks).
    pub fn with_reference_slide(mut self, on: bool) -> Self {
        self.reference_slide = on;
        self
    }

    /// The same estimator computing the filter step's Gaussian kernel by `exp` every sample
    /// (the reference path of the carried kernels; for tests and benchmarks).
    pub fn with_reference_kernels(mut self, on: bool) -> Self {
        self.reference_kernels = on;
        self
    }

    /// The same estimator doing every sample by the general step (the reference of the fast
    /// path, `super::hot`; for tests and benchmarks).
    pub fn with_reference_step(mut self, on: bool) -> Self {
        self.reference_step = on;
        self
    }

    /// The same estimator running the SSE2 build of [`step`](Self::step) on every processor
    /// (the reference of the AVX2 build; for tests and benchmarks).
    pub fn with_baseline_isa(mut self, on: bool) -> Self {
        self.baseline_isa = on;
        self
    }

    /// Becomes a copy of `src` (an estimator with the same parameters) without allocating:
    /// the FMU keeps a copy to roll a multi-sample step back when one of its samples fails.
    pub fn copy_from(&mut self, src: &ScannerFilter) {
        self.model = src.model;
        self.est = src.est;
        self.n = src.n;
        self.t_start = src.t_start;
        self.drive.clear();
        self.drive.extend_from_slice(&src.drive);
        self.head = src.head;
        self.stats = src.stats;
        self.metrics.copy_from(&src.metrics);
        self.present = src.present;
        self.phi = src.phi;
        self.w = src.w;
        self.jac.clear();
        self.jac.extend_from_slice(&src.jac);
        self.since_sync = src.since_sync;
        self.e_est = src.e_est;
        self.e_present = src.e_present;
        self.reference_slide = src.reference_slide;
        self.reference_kernels = src.reference_kernels;
        self.reference_step = src.reference_step;
        self.baseline_isa = src.baseline_isa;
    }

    /// Moves sample 0 to `t_start`; only before the first sample.
    pub fn set_start_time(&mut self, t_start: f64) -> Result<(), String> {
        if self.n != 0 {
            return Err(format!("the start time cannot change after {} samples", self.n));
        }
        if !t_start.is_finite() {
            return Err(format!("start time {t_start} must be finite"));
        }
        self.t_start = t_start;
        Ok(())
    }

    /// Replaces the filter's posterior (tests of failure handling only).
    #[cfg(test)]
    pub fn force_estimate_for_tests(&mut self, e: Estimate) {
        self.est = e;
    }

    /// Back to the initial state (allocations kept).
    pub fn reset(&mut self) {
        self.est = self.model.params.initial_estimate();
        self.n = 0;
        self.head = 0;
        self.drive.iter_mut().for_each(|v| *v = f64::NAN);
        self.stats = FilterStats::default();
        self.metrics.reset();
        self.present = self.est;
        self.phi = Matrix2::identity();
        self.w = Matrix2::zeros();
        self.jac.iter_mut().for_each(|g| *g = 0.0);
        self.since_sync = 0;
        self.e_est = self.model.gauss(self.est.x[0]);
        self.e_present = self.e_est;
    }

    /// An estimator read back from untrusted bytes (an FMU state) is one that `fresh` (built
    /// by [`with_metrics`](Self::with_metrics) from the same parameters and metrics
    /// configuration) can have become through [`step`](Self::step)s from some start time:
    /// - the model (every constant derived from the parameters) and the window lengths equal
    ///   `fresh`'s;
    /// - `head` is n mod the window length; the drive samples of the last lag + 2 samples are
    ///   finite, slots not written yet NaN;
    /// - the counters agree with n: samples = n, warmup = min(n, lag), updates + skipped_nan =
    ///   n − warmup, no guard event beyond that (none for the EKF), since_sync at most the
    ///   resync period 4·(lag + 1) and the samples since the warm-up;
    /// - the posterior is finite, symmetric and positive definite (the initial estimate until
    ///   the first update); the present estimate, Φ, W and the window's Jacobians finite
    ///   unless `outputs_finite` is false (a state saved after an output went non-finite);
    /// - the period metrics were fed the n − warmup delayed samples, the last at t_j;
    /// - before the first sample, everything but the start time is `fresh`'s.
    pub fn check_restored(&self, fresh: &Self, outputs_finite: bool) -> Result<(), String> {
        let m = &self.model;
        same("lag", &m.lag, &fresh.model.lag)?;
        same_encoding("the model's constants", m, &fresh.model)?;
        let (n, lag) = (self.n, m.lag as u64);
        // (4.6e18 samples: 14 600 years at 10 MHz; the fast path converts sample indices signed)
        ensure(n < 1 << 62, || format!("n = {n} samples is beyond 2^62"))?;
        finite("t_start", self.t_start)?;
        finite("the time of sample n", self.sample_time(n))?;
        let len = self.drive.len();
        same("drive window length", &len, &fresh.drive.len())?;
        same("jac window length", &self.jac.len(), &fresh.jac.len())?;
        ensure(self.head as u64 == n % len as u64, || {
            format!("head = {} is not n mod the drive window length (n = {n}, length {len})", self.head)
        })?;
        for (s, v) in self.drive.iter().enumerate() {
            let written = n >= len as u64 || (s as u64) < n;
            ensure(if written { v.is_finite() } else { v.is_nan() }, || {
                format!(
                    "drive[{s}] = {v} {} (n = {n})",
                    if written { "is not finite" } else { "is written, but no sample went there yet" }
                )
            })?;
        }
        let st = &self.stats;
        ensure(st.samples == n, || format!("stats.samples = {} is not n = {n}", st.samples))?;
        let warmup = n.min(lag);
        ensure(st.warmup == warmup, || format!("stats.warmup = {} is not min(n, lag) = {warmup}", st.warmup))?;
        let filtered = n - warmup;
        ensure(st.updates.checked_add(st.skipped_nan) == Some(filtered), || {
            format!(
                "stats.updates + stats.skipped_nan = {} + {} is not the {filtered} samples after the warm-up",
                st.updates, st.skipped_nan
            )
        })?;
        let ukf = m.params.filter == FilterKind::Ukf;
        for (name, c) in [
            ("cholesky_repairs", st.cholesky_repairs),
            ("joseph_repairs", st.joseph_repairs),
            ("ekf_fallbacks", st.ekf_fallbacks),
        ] {
            ensure(c <= filtered && (ukf || c == 0), || {
                format!(
                    "stats.{name} = {c} exceeds the {} UKF samples after the warm-up",
                    if ukf { filtered } else { 0 }
                )
            })?;
        }
        self.est.check_restored("est")?;
        ensure(is_pd2(&self.est.P), || format!("est: P = {:?} is not positive definite", self.est.P))?;
        if n <= lag {
            ensure(same_bits(&self.est, &fresh.est), || {
                format!(
                    "est = {:?} differs from the initial estimate before the first update (n = {n}, lag {lag})",
                    self.est
                )
            })?;
        }
        if outputs_finite {
            all_finite("present.x", self.present.x.iter())?;
            all_finite("present.P", self.present.P.iter())?;
            all_finite("phi", self.phi.iter())?;
            all_finite("w", self.w.iter())?;
            all_finite("jac", self.jac.iter())?;
        }
        // the carried kernels are the kernels of their angles (to the rounding of the moves)
        let kernel_ok = |what: &str, e: f64, theta: f64| {
            let g = m.gauss(theta);
            ensure((e - g).abs() <= 1e-9 * g + 1e-300, || {
                format!("{what} = {e:e} is not exp(-(theta/theta0)^2) = {g:e} at theta = {theta:e} rad")
            })
        };
        kernel_ok("e_est", self.e_est, self.est.x[0])?;
        if outputs_finite {
            kernel_ok("e_present", self.e_present, self.present.x[0])?;
        }
        let resync = (PRESENT_RESYNC * (lag + 1)).min(n.saturating_sub(lag + 2));
        ensure(self.since_sync <= resync, || {
            format!(
                "since_sync = {} exceeds {resync} (resync period {}, n = {n})",
                self.since_sync,
                PRESENT_RESYNC * (lag + 1)
            )
        })?;
        // the metrics' sample i is the delayed sample j = i
        self.metrics
            .check_restored(&fresh.metrics, filtered, &|i| self.sample_time(i))
            .map_err(|e| format!("period metrics: {e}"))?;
        if n == 0 {
            // nothing happened yet but (perhaps) the choice of the start time
            let new = ScannerFilter { t_start: self.t_start, ..fresh.clone() };
            let enc = |x: &Self| bincode::serialize(x).map_err(|e| e.to_string());
            ensure(enc(self)? == enc(&new)?, || {
                format!("before the first sample the estimator is not a new one (present {:?}, phi {:?}, w {:?}, window Jacobians or metrics changed)", self.present, self.phi, self.w)
            })?;
        }
        Ok(())
    }

    pub fn model(&self) -> &ScannerModel {
        &self.model
    }

    pub fn params(&self) -> &ScannerFilterParams {
        &self.model.params
    }

    pub fn stats(&self) -> &FilterStats {
        &self.stats
    }

    /// Samples consumed.
    pub fn samples(&self) -> u64 {
        self.n
    }

    /// Time of sample 0 \[s\].
    pub fn t_start(&self) -> f64 {
        self.t_start
    }

    /// The period metrics of the estimate (delayed time line).
    pub fn metrics(&self) -> &PeriodMetrics {
        &self.metrics
    }

    /// Time of sample i.
    #[inline]
    pub fn sample_time(&self, i: u64) -> f64 {
        self.t_start + i as f64 * self.model.params.Ts
    }

    /// Delayed sample index of `est`: n − 1 − lag once the filter runs, else 0.
    #[inline]
    fn j_est(&self) -> u64 {
        self.n.saturating_sub(self.model.lag as u64 + 1)
    }

    /// First sample of the window [j, n) that the present estimate propagates over: `j_est()`,
    /// and never more than the drive ring holds (lag + 1 samples, also for a state whose
    /// counters were not checked: the loops over the window are bounded by the ring's size).
    #[inline]
    pub(super) fn window_start(&self) -> u64 {
        self.j_est().max(self.n.saturating_sub(self.drive.len().saturating_sub(1) as u64))
    }

    /// Slot of sample i, n − len ≤ i < n (no division: one conditional subtraction).
    #[inline]
    pub(super) fn slot(&self, i: u64) -> usize {
        let len = self.drive.len();
        let s = self.head + len - (self.n - i) as usize;
        if s >= len {
            s - len
        } else {
            s
        }
    }

    #[inline]
    pub(super) fn drive_at(&self, i: u64) -> f64 {
        self.drive[self.slot(i)]
    }

    /// Stores the drive of sample n and advances n.
    #[inline]
    pub(super) fn push_drive(&mut self, v: f64) {
        self.drive[self.head] = v;
        self.head += 1;
        if self.head == self.drive.len() {
            self.head = 0;
        }
        self.n += 1;
    }

    /// The filter's posterior and its time t_j (delayed by the lag), None before the first
    /// update (the first `lag` samples).
    pub fn delayed_estimate(&self) -> Option<(f64, &Estimate)> {
        if self.n > self.model.lag as u64 {
            Some((self.sample_time(self.j_est()), &self.est))
        } else {
            None
        }
    }

    /// The last complete motion period of the estimate (delayed time line).
    pub fn last_period(&self) -> Option<&Period> {
        self.metrics.last()
    }

    /// The estimate at the next sample instant t_n given every sample so far: the delayed
    /// posterior propagated with the stored drive (EKF prediction: mean through g, covariance
    /// through G·P·Gᵀ + Q, for both filters) — the FMU's output at t + h. Costs lag + 1 model
    /// steps; before any update it is the initial state propagated open loop. The streaming
    /// [`present`](Self::present) is the same estimate maintained at O(1) per sample.
    pub fn predict_ahead(&self) -> Estimate {
        let mut e = self.est;
        for i in self.window_start()..self.n {
            e = self.model.ekf_predict(&e, self.drive_at(i));
        }
        e
    }

    /// [`predict_ahead`](Self::predict_ahead), maintained incrementally by [`step`](Self::step):
    /// when the window [j, n) slides by one sample and the filter moves the delayed estimate
    /// from ξ_j = g(x_{j−1}⁺) to x_j⁺, the exact answer is F(x_j⁺) with F the window's
    /// propagation, and F(ξ_j) is the previous present estimate propagated one more step; so
    ///
    /// ```text
    /// x_n ≈ g(x_{n−1}, V_{n−1}) + Φ·(x_j⁺ − ξ_j),      Φ ← G_{n−1}·Φ·G_{j−1}⁻¹
    /// P_n = Φ·P_j⁺·Φᵀ + W,                           W ← G_{n−1}·W·G_{n−1}ᵀ + Q − Φ·Q·Φᵀ
    /// ```
    ///
    /// (first order in the correction x_j⁺ − ξ_j, which is one Kalman gain times an innovation;
    /// Φ and W slide by one Jacobian in and one out). Every 4·(lag + 1) samples, during the warm-up,
    /// and whenever an update is not a plain slide, it is recomputed exactly (the loop of
    /// `predict_ahead`, which also refills the Jacobians). Cost: two model steps, a 2×2 inverse
    /// and a few 2×2 products per sample, plus one amortised exact step; a test bounds its
    /// distance to `predict_ahead`.
    #[inline]
    pub fn present(&self) -> &Estimate {
        &self.present
    }

    /// The exact recomputation of [`present`](Self::present) (and of Φ, W and the window's
    /// Jacobians).
    ///
    /// Compiled for AVX2 where the processor has it, as [`step`](Self::step) is (the same bits).
    pub(super) fn resync_present(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if !self.baseline_isa && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked on the line above).
            return unsafe { self.resync_present_avx2() };
        }
        self.resync_present_any();
    }

    /// [`resync_present`](Self::resync_present) compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn resync_present_avx2(&mut self) {
        self.resync_present_any();
    }

    #[inline(always)]
    fn resync_present_any(&mut self) {
        if self.model.params.euler == Euler::Explicit && !self.reference_slide {
            return self.resync_present_explicit();
        }
        self.resync_present_generic();
    }

    /// [`resync_present`](Self::resync_present) for explicit Euler: the same recursion with
    /// G = [[1, Ts], [g, a]] written out (as in
    /// [`advance_present_explicit`](Self::advance_present_explicit)), and the Gaussian kernel
    /// e^{−θ²/θ0²} of each step moved from the previous step's (θ advances by Ts·ω, so the
    /// factor's exponent is tiny: [`mems_core::profile::exp_series`]) instead of one libm
    /// `exp` per step; the first step's kernel, and any step whose exponent is not tiny, by
    /// `exp`. Equal to the generic recursion to ≤ 1e-12 relative (tests).
    #[inline(always)]
    pub(super) fn resync_present_explicit(&mut self) {
        self.resync_hot::<Separate>();
    }

    /// The recursion's start at the delayed posterior: Φ = I, W = 0, the kernel by `exp`.
    pub(super) fn recursion_from_posterior(&self) -> Recursion {
        let P = &self.est.P;
        Recursion {
            x: (self.est.x[0], self.est.x[1]),
            p: (P[(0, 0)], 0.5 * (P[(0, 1)] + P[(1, 0)]), P[(1, 1)]),
            f: (1.0, 0.0, 0.0, 1.0),
            w: (0.0, 0.0, 0.0),
            e: self.model.gauss(self.est.x[0]),
        }
    }

    /// The warm-up's present estimate one sample further: the first `lag` samples carry no
    /// measurement, so the exact recomputation over [0, n) is the one over [0, n − 1) (stored)
    /// and one more step of the same recursion: the same bits at O(1) per sample instead of
    /// O(n) (explicit Euler; tests).
    fn extend_present_explicit(&mut self) {
        let m = self.model;
        let P = &self.present.P;
        let (f, w) = (&self.phi, &self.w);
        let mut r = Recursion {
            x: (self.present.x[0], self.present.x[1]),
            p: (P[(0, 0)], P[(0, 1)], P[(1, 1)]),
            f: (f[(0, 0)], f[(0, 1)], f[(1, 0)], f[(1, 1)]),
            w: (w[(0, 0)], w[(0, 1)], w[(1, 1)]),
            e: self.e_present,
        };
        let i = self.n - 1;
        let g = r.step::<Separate>(&m, self.drive_at(i));
        let s = self.slot(i);
        self.jac[s] = g;
        self.store_recursion(&r);
    }

    /// The recursion's end as the present estimate, Φ and W (an exact recomputation: the slide
    /// starts afresh).
    pub(super) fn store_recursion(&mut self, r: &Recursion) {
        let (p, f, w) = (r.p, r.f, r.w);
        self.present = Estimate { x: Vector2::new(r.x.0, r.x.1), P: Matrix2::new(p.0, p.1, p.1, p.2) };
        self.e_present = r.e;
        self.phi = Matrix2::new(f.0, f.1, f.2, f.3);
        self.w = Matrix2::new(w.0, w.1, w.1, w.2);
        self.since_sync = 0;
    }

    /// [`resync_present`](Self::resync_present) by generic 2×2 products and one `exp` per step
    /// (any Euler form; the reference of the explicit one).
    fn resync_present_generic(&mut self) {
        let mut e = self.est;
        let mut phi = Matrix2::identity();
        let mut w = Matrix2::zeros();
        let Q = self.model.Q;
        for i in self.window_start()..self.n {
            let (x, G) = self.model.transition_linearized(&e.x, self.drive_at(i));
            e = Estimate { x, P: symmetrize(&(G * e.P * G.transpose() + Q)) };
            phi = G * phi;
            w = G * w * G.transpose() + Q;
            let s = self.slot(i);
            self.jac[s] = G[(1, 0)];
        }
        self.present = e;
        self.e_est = self.model.gauss(self.est.x[0]);
        self.e_present = self.model.gauss(self.present.x[0]);
        self.phi = phi;
        self.w = symmetrize(&w);
        self.since_sync = 0;
    }

    /// Advances `present` after a committed sample; `xi`: ξ_j = g(x_{j−1}⁺, V_{j−1}) when the
    /// sample slid the window by one (None: recompute exactly).
    #[inline]
    fn advance_present(&mut self, xi: Option<Vector2<f64>>) {
        let lag = self.model.lag as u64;
        let Some(xi) = xi else { return self.resync_present() };
        if self.since_sync >= PRESENT_RESYNC * (lag + 1) || self.n < lag + 3 {
            return self.resync_present();
        }
        if self.model.params.euler == Euler::Explicit && !self.reference_slide {
            return self.advance_present_explicit(xi);
        }
        self.advance_present_generic(xi);
    }

    /// The slide for explicit Euler (Eq. 82), whose Jacobians are G = [[1, Ts], [g, a]] with
    /// a = 1 − Ts·b/J the same for every sample: the products of
    /// [`advance_present_generic`](Self::advance_present_generic) written out with that
    /// structure (G·M and M·G⁻¹ by 6 multiplications instead of 8, G·W·Gᵀ and Φ·P·Φᵀ as the
    /// three entries of symmetric matrices, G⁻¹ by one reciprocal). The same formulas; the
    /// rounding differs by a few ulps (tests: ≤ 1e-12 relative to the generic slide).
    #[inline(always)]
    fn advance_present_explicit(&mut self, xi: Vector2<f64>) {
        let m = &self.model;
        let (Ts, a) = (m.params.Ts, m.a22);
        let j = self.j_est();
        let gp = self.jac[self.slot(j - 1)];
        let det = a - Ts * gp;
        if !(det.abs() > 1e-12) {
            return self.resync_present();
        }
        let r = 1.0 / det;
        let v_front = self.drive_at(self.n - 1);
        let th_old = self.present.x[0];
        let (x_front, g_in) = m.transition_linearized_with(&self.present.x, v_front, self.e_present);
        let s = self.slot(self.n - 1);
        let g = g_in[(1, 0)];
        self.jac[s] = g;
        // M = G_in·Φ
        let f = &self.phi;
        let (m00, m01) = (f[(0, 0)] + Ts * f[(1, 0)], f[(0, 1)] + Ts * f[(1, 1)]);
        let (m10, m11) = (g * f[(0, 0)] + a * f[(1, 0)], g * f[(0, 1)] + a * f[(1, 1)]);
        // Φ = M·G_out⁻¹, G_out⁻¹ = [[a, −Ts], [−g′, 1]]/det
        let phi = Matrix2::new(
            (m00 * a - m01 * gp) * r,
            (m01 - m00 * Ts) * r,
            (m10 * a - m11 * gp) * r,
            (m11 - m10 * Ts) * r,
        );
        // W = G_in·W·G_inᵀ + Q − Q_θ·(Φb)(Φb)ᵀ, b = [Ts²/2, Ts] (Eq. 84, rank one)
        let w = &self.w;
        let (w00, w01, w11) = (w[(0, 0)], 0.5 * (w[(0, 1)] + w[(1, 0)]), w[(1, 1)]);
        let (n00, n01) = (w00 + Ts * w01, w01 + Ts * w11);
        let (n10, n11) = (g * w00 + a * w01, g * w01 + a * w11);
        let (gw00, gw01, gw11) = (n00 + Ts * n01, n10 + Ts * n11, g * n10 + a * n11);
        let (pb0, pb1) =
            (phi[(0, 0)] * (0.5 * Ts * Ts) + phi[(0, 1)] * Ts, phi[(1, 0)] * (0.5 * Ts * Ts) + phi[(1, 1)] * Ts);
        let (q, qt) = (&m.Q, m.params.Q_theta);
        let w00 = gw00 + q[(0, 0)] - pb0 * pb0 * qt;
        let w01 = gw01 + q[(0, 1)] - pb0 * pb1 * qt;
        let w11 = gw11 + q[(1, 1)] - pb1 * pb1 * qt;
        self.w = Matrix2::new(w00, w01, w01, w11);
        let dx = self.est.x - xi;
        let x = Vector2::new(
            x_front[0] + (phi[(0, 0)] * dx[0] + phi[(0, 1)] * dx[1]),
            x_front[1] + (phi[(1, 0)] * dx[0] + phi[(1, 1)] * dx[1]),
        );
        // P = Φ·P_j·Φᵀ + W
        let pj = &self.est.P;
        let (p00, p01, p11) = (pj[(0, 0)], 0.5 * (pj[(0, 1)] + pj[(1, 0)]), pj[(1, 1)]);
        let (a00, a01) = (phi[(0, 0)] * p00 + phi[(0, 1)] * p01, phi[(0, 0)] * p01 + phi[(0, 1)] * p11);
        let (a10, a11) = (phi[(1, 0)] * p00 + phi[(1, 1)] * p01, phi[(1, 0)] * p01 + phi[(1, 1)] * p11);
        let P00 = a00 * phi[(0, 0)] + a01 * phi[(0, 1)] + w00;
        let P01 = a00 * phi[(1, 0)] + a01 * phi[(1, 1)] + w01;
        let P11 = a10 * phi[(1, 0)] + a11 * phi[(1, 1)] + w11;
        self.phi = phi;
        self.e_present = m.capacitance_profile().kernel_moved(self.e_present, th_old, x[0]);
        self.present = Estimate { x, P: Matrix2::new(P00, P01, P01, P11) };
        self.since_sync += 1;
    }

    /// The slide with generic 2×2 products (any Euler form; the reference of
    /// [`advance_present_explicit`](Self::advance_present_explicit)).
    fn advance_present_generic(&mut self, xi: Vector2<f64>) {
        let j = self.j_est();
        let g_out = self.model.jacobian_of(self.jac[self.slot(j - 1)]);
        let det = g_out[(0, 0)] * g_out[(1, 1)] - g_out[(0, 1)] * g_out[(1, 0)];
        if !(det.abs() > 1e-12) {
            return self.resync_present();
        }
        let g_out_inv = Matrix2::new(g_out[(1, 1)], -g_out[(0, 1)], -g_out[(1, 0)], g_out[(0, 0)]) / det;
        let v_front = self.drive_at(self.n - 1);
        let (x_front, g_in) = self.model.transition_linearized(&self.present.x, v_front);
        let s = self.slot(self.n - 1);
        self.jac[s] = g_in[(1, 0)];
        self.phi = g_in * self.phi * g_out_inv;
        // Q = Q_theta·b·bᵀ (Eq. 84, rank one): Φ·Q·Φᵀ = Q_theta·(Φb)(Φb)ᵀ
        let Ts = self.model.params.Ts;
        let pb = self.phi * Vector2::new(0.5 * Ts * Ts, Ts);
        self.w = g_in * self.w * g_in.transpose() + self.model.Q - pb * pb.transpose() * self.model.params.Q_theta;
        let x = x_front + self.phi * (self.est.x - xi);
        let P = symmetrize(&(self.phi * self.est.P * self.phi.transpose() + self.w));
        self.present = Estimate { x, P };
        if !self.reference_slide {
            // (the production slide of semi-implicit Euler keeps the kernel of its state)
            self.e_present = self.model.gauss(x[0]);
        }
        self.since_sync += 1;
    }

    /// One sample: the drive `v` \[V\] and the measurement `y` \[V\] at t_n (both as set at the
    /// start of the communication step). An error (infinite y, non-finite v, or a filter step
    /// that failed, [`EkfError`]) leaves the estimator unchanged.
    ///
    /// On an x86-64 processor with AVX2 and FMA the step runs as code compiled for them. The
    /// general step's arithmetic is the same there, bit for bit; the fast path (`super::hot`)
    /// fuses its multiply-adds, so its estimates differ from the SSE2 build's in the last digits
    /// (tests: ≤ 1e-12 relative; [`with_baseline_isa`](Self::with_baseline_isa)).
    #[inline]
    pub fn step(&mut self, v: f64, y: f64) -> Result<StepReport, EkfError> {
        #[cfg(target_arch = "x86_64")]
        if !self.baseline_isa && mems_core::fma::has_avx2_fma() {
            // SAFETY: the processor has AVX2 and FMA (checked on the line above).
            return unsafe { self.step_avx2(v, y) };
        }
        self.step_sse2(v, y)
    }

    /// [`step`](Self::step) in the baseline build (out of line, so that `step` is a small
    /// dispatch that saves no registers).
    #[inline(never)]
    fn step_sse2(&mut self, v: f64, y: f64) -> Result<StepReport, EkfError> {
        self.step_any::<Separate>(v, y)
    }

    /// [`step`](Self::step) compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn step_avx2(&mut self, v: f64, y: f64) -> Result<StepReport, EkfError> {
        self.step_any::<Fused>(v, y)
    }

    /// [`step`](Self::step) for the instruction set it is compiled for.
    #[inline(always)]
    fn step_any<A: Build>(&mut self, v: f64, y: f64) -> Result<StepReport, EkfError> {
        if let Some(r) = self.try_step_hot::<A>(v, y) {
            return Ok(r);
        }
        if !v.is_finite() {
            return Err(EkfError::InfiniteMeasurement { what: "v_drive", value: v });
        }
        check_measurement(y)?;
        let lag = self.model.lag as u64;
        let k = self.n;
        if k < lag {
            self.push_drive(v);
            self.stats.samples += 1;
            self.stats.warmup += 1;
            if k > 0 && self.model.params.euler == Euler::Explicit && !self.reference_slide {
                self.extend_present_explicit();
            } else {
                self.resync_present();
            }
            return Ok(StepReport { info: None, period: false });
        }
        let j = k - lag;
        let (est, info, xi, e_est) = if j == 0 {
            // the initial estimate is at t_0: nothing to predict yet, only the update
            let (e, i) = match self.model.params.filter {
                FilterKind::Ekf => self.model.ekf_update(&self.est, y)?,
                FilterKind::Ukf => self.ukf_update_only(y)?,
            };
            // (the resync that follows sets the kernel)
            (e, i, None, self.e_est)
        } else {
            let v_prev = self.drive_at(j - 1);
            let mut xi = Vector2::zeros();
            let m = &self.model;
            if self.reference_kernels {
                let (e, i) = match m.params.filter {
                    FilterKind::Ekf => m.ekf_step_xi(&self.est, v_prev, y, &mut xi)?,
                    FilterKind::Ukf => m.ukf_step_xi(&self.est, v_prev, y, &mut xi)?,
                };
                (e, i, Some(xi), self.e_est)
            } else {
                let (e, i, (ta, ea)) = match m.params.filter {
                    FilterKind::Ekf => m.ekf_step_from_kernel(&self.est, self.e_est, v_prev, y, &mut xi)?,
                    FilterKind::Ukf => m.ukf_step_from_kernel(&self.est, self.e_est, v_prev, y, &mut xi)?,
                };
                (e, i, Some(xi), m.capacitance_profile().kernel_moved(ea, ta, e.x[0]))
            }
        };
        // commit
        self.push_drive(v);
        self.est = est;
        self.e_est = e_est;
        self.advance_present(xi);
        let s = &mut self.stats;
        s.samples += 1;
        s.updates += info.fused as u64;
        s.skipped_nan += info.skipped_nan as u64;
        s.cholesky_repairs += info.cholesky_repair as u64;
        s.joseph_repairs += info.joseph_repair as u64;
        s.ekf_fallbacks += info.ekf_fallback as u64;
        let period = self.metrics.push(self.sample_time(j), self.drive_at(j), est.x[0]).is_some();
        Ok(StepReport { info: Some(info), period })
    }

    /// Unscented update of the initial estimate at the first delayed sample (nothing to predict
    /// yet): sigma points drawn from the prior and measured directly; the EKF update if that
    /// fails (counted as a fallback).
    fn ukf_update_only(&self, y: f64) -> Result<(Estimate, UpdateInfo), EkfError> {
        let m = &self.model;
        let prior = &self.est;
        let mut info = UpdateInfo::default();
        if y.is_nan() {
            info.skipped_nan = true;
            return Ok((*prior, info));
        }
        let Some(((l00, l10, l11), repaired)) = m.sigma_factor(&prior.P) else {
            let (e, mut i) = m.ekf_update(prior, y)?;
            i.ekf_fallback = true;
            return Ok((e, i));
        };
        info.cholesky_repair = repaired;
        let w = &m.weights;
        let x = prior.x;
        let g = w.gamma;
        let dX = [
            Vector2::zeros(),
            Vector2::new(g * l00, g * l10),
            Vector2::new(0.0, g * l11),
            Vector2::new(-g * l00, -g * l10),
            Vector2::new(0.0, -g * l11),
        ];
        let mut Y = [0.0; 5];
        for (Yi, d) in Y.iter_mut().zip(dX.iter()) {
            *Yi = m.measure(&(x + d));
        }
        let ym = w.wm0 * Y[0] + w.wi * (Y[1] + Y[2] + Y[3] + Y[4]);
        // the sample mean of the sigma points is x (symmetric set), so dx = dX
        let (mut S, mut Pxy) = (m.params.R, Vector2::zeros());
        for i in 0..5 {
            let wc = if i == 0 { w.wc0 } else { w.wi };
            let dy = Y[i] - ym;
            S += wc * dy * dy;
            Pxy += dX[i] * (wc * dy);
        }
        let K = Pxy / S;
        let P = symmetrize(&(prior.P - K * K.transpose() * S));
        let xp = x + K * (y - ym);
        if S > 0.0 && is_pd2(&P) && xp.iter().all(|v| v.is_finite()) {
            info.fused = true;
            info.nis = (y - ym) * (y - ym) / S;
            Ok((Estimate { x: xp, P }, info))
        } else {
            let (e, mut i) = m.ekf_update(prior, y)?;
            i.cholesky_repair = repaired;
            i.ekf_fallback = true;
            Ok((e, i))
        }
    }
}
