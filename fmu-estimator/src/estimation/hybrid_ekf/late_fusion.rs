//! Hybrid EKF of case B: late detections, fused at the crossing instant ([`HybridEkf`]).
//!
//! The causal detector ([`StreamingDog`]) reports the crossing at sample c when it
//! consumes sample k = c + L (L = ⌊w/2⌋, fixed). The filter keeps a ring of the last L + 1
//! samples — drive, y_cap and the a-priori estimate — and on a detection re-runs the filter from
//! x̂⁻(t_c): the update at c now includes θ_th, then c + 1 … k − 1 with their stored inputs, then
//! sample k as usual, overwriting the stored a-priori estimates. Every Jacobian (in the model's
//! form, [`Jacobian`](super::Jacobian)) is re-evaluated along the new trajectory, so the result is (to the rounding, tested to 1e-12) what a filter
//! that had been told the detection at sample c in advance computes ([`filter_offline`](super::filter_offline)). Cost:
//! L extra steps per detection (two per period of motion: at w = 400 and 800 samples per period,
//! ≈ ½ extra step per sample on average; the re-filtered samples by the fast path, each handing
//! the next the comb kernel at its prior, so that no exponential of a step's result sits on the
//! re-filtering's chain: `ThresholdModel::try_step_carried`); the ring and a scratch buffer
//! of the same size are allocated once. `hybrid = false` runs the same detector (its detections are reported, not
//! fused) and is the plain EKF on the same data.
//!
//! **A sample is transactional.** [`HybridEkf::step`] computes — the detector's push (staged:
//! computed, not yet applied), the re-filtering into the scratch buffer, the update at sample
//! k — and only then commits to the history, the prior, the counters and the detector; after a
//! numerical failure anywhere nothing has been written, so an `Err` leaves the filter as it was
//! (the importer may go on with other inputs, or restore a saved state). The scratch buffer
//! holds nothing between samples: it is neither part of a saved state nor of equality.
#![allow(non_snake_case)]

use mems_core::fma::{Fused, MulAdd, Separate};
use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use super::{Estimate, ThresholdModel, UpdateInfo};
use crate::estimation::dog::{Detection, DogDesign, StreamingDog};
use crate::estimation::{check_estimate, EkfError};

/// The re-filtering's work buffer (the module doc): its contents never outlive a sample, so it
/// is not saved (a restored filter gets an empty one, sized at its first re-filtering) and two
/// filters are equal whatever it holds.
#[derive(Clone, Debug, Default)]
pub(super) struct Scratch(pub(super) Box<[Estimate]>);

impl PartialEq for Scratch {
    fn eq(&self, _: &Scratch) -> bool {
        true
    }
}

/// What one [`HybridEkf::step`] produced. The prediction to the next sample, x̂⁻(t_{k+1}) (a
/// co-simulation output "at t + h"), is [`HybridEkf::prior`] after the step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepOutput {
    /// x̂⁺(t_k): every measurement up to sample k and every crossing known by now
    pub posterior: Estimate,
    /// the crossing the detector reported at this sample (at sample `index` = k − latency)
    pub detection: Option<Detection>,
    /// the detection was fused (re-filtered from its crossing sample); false if `hybrid = false`
    pub fused: bool,
    /// the update at sample k
    pub info: UpdateInfo,
    /// samples re-filtered in this step (0 or the latency)
    pub refiltered: usize,
}

/// Counters since construction or [`HybridEkf::reset`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Counters {
    /// samples consumed
    pub samples: u64,
    /// NaN y_cap samples (skipped by the filter, held by the detector)
    pub missing_y: u64,
    /// crossings reported by the detector
    pub detections: u64,
    /// crossings fused
    pub fused: u64,
    /// filter steps re-run for late fusion
    pub refiltered_steps: u64,
}

/// Detector + hybrid EKF with late fusion at the crossing instant (module doc).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HybridEkf {
    pub(super) model: ThresholdModel,
    pub(super) hybrid: bool,
    pub(super) detector: StreamingDog,
    pub(super) init: Estimate,
    /// x̂⁻ at the next sample to consume
    pub(super) prior: Estimate,
    /// ring of the last L + 1 samples: drive, y_cap, a-priori estimate (index k & mask)
    pub(super) hist_v: Box<[f64]>,
    pub(super) hist_y: Box<[f64]>,
    pub(super) hist_prior: Box<[Estimate]>,
    pub(super) mask: u64,
    /// re-filtered a-priori estimates before they are committed (work buffer)
    #[serde(skip)]
    pub(super) scratch: Scratch,
    pub(super) counters: Counters,
    /// every sample by the general step, none by the fast path (the reference for the tests and
    /// the benchmark; not part of a state)
    #[serde(skip)]
    pub(super) reference: bool,
    /// the baseline build of the step even where AVX2 + FMA are available (tests, benchmark;
    /// not part of a state)
    #[serde(skip)]
    pub(super) baseline_isa: bool,
}

impl HybridEkf {
    /// The filter from `init` (x̂⁻ at the first sample), with a detector of `design`.
    pub fn new(model: ThresholdModel, design: DogDesign, init: Estimate, hybrid: bool) -> Result<Self, String> {
        check_estimate(&init, "initialisation").map_err(|e| format!("initial estimate: {e}"))?;
        let cap = (design.latency() + 1).next_power_of_two();
        let zero = Estimate::new(Vector2::zeros(), Matrix2::zeros());
        Ok(HybridEkf {
            model,
            hybrid,
            detector: StreamingDog::new(design),
            init,
            prior: init,
            hist_v: vec![0.0; cap].into_boxed_slice(),
            hist_y: vec![0.0; cap].into_boxed_slice(),
            hist_prior: vec![zero; cap].into_boxed_slice(),
            mask: (cap - 1) as u64,
            scratch: Scratch(vec![zero; design.latency()].into_boxed_slice()),
            counters: Counters::default(),
            reference: false,
            baseline_isa: false,
        })
    }

    /// The same filter with every sample by [`ThresholdModel::step_general`] (`true`) or by
    /// [`ThresholdModel::step`], the fast path where it applies (`false`, the default).
    pub fn with_reference_step(mut self, reference: bool) -> Self {
        self.reference = reference;
        self
    }

    /// The same filter stepped in the baseline build (`true`) or, where the processor has them,
    /// in the AVX2 + FMA build (`false`, the default; [`step`](Self::step)).
    pub fn with_baseline_isa(mut self, baseline: bool) -> Self {
        self.baseline_isa = baseline;
        self
    }

    /// Back to `init` (or the construction's initial estimate), detector and history cleared (the
    /// filter equals a new one).
    pub fn reset(&mut self, init: Option<Estimate>) -> Result<(), String> {
        if let Some(e) = init {
            check_estimate(&e, "initialisation").map_err(|e| format!("initial estimate: {e}"))?;
            self.init = e;
        }
        self.prior = self.init;
        self.detector.reset();
        let zero = Estimate::new(Vector2::zeros(), Matrix2::zeros());
        self.hist_v.fill(0.0);
        self.hist_y.fill(0.0);
        self.hist_prior.fill(zero);
        self.counters = Counters::default();
        Ok(())
    }

    /// Becomes a copy of `src` (a filter of the same parameters) without allocating: the FMU's
    /// backup for a step of several samples.
    pub fn copy_from(&mut self, src: &HybridEkf) {
        self.model = src.model;
        self.hybrid = src.hybrid;
        self.detector.copy_from(&src.detector);
        self.init = src.init;
        self.prior = src.prior;
        self.hist_v.copy_from_slice(&src.hist_v);
        self.hist_y.copy_from_slice(&src.hist_y);
        self.hist_prior.copy_from_slice(&src.hist_prior);
        self.mask = src.mask;
        self.counters = src.counters;
        self.reference = src.reference;
        self.baseline_isa = src.baseline_isa;
    }

    pub fn model(&self) -> &ThresholdModel {
        &self.model
    }
    pub fn hybrid(&self) -> bool {
        self.hybrid
    }
    pub fn detector(&self) -> &StreamingDog {
        &self.detector
    }
    /// x̂⁻ at the next sample.
    pub fn prior(&self) -> &Estimate {
        &self.prior
    }
    pub fn counters(&self) -> &Counters {
        &self.counters
    }
    /// Samples between a crossing and its fusion (⌊w/2⌋).
    pub fn latency(&self) -> usize {
        self.detector.design().latency()
    }
    /// The stored a-priori estimate of sample j, if it is still in the history ring.
    pub fn history_prior(&self, j: u64) -> Option<Estimate> {
        let k = self.counters.samples;
        (j < k && k - j <= self.mask).then(|| self.hist_prior[(j & self.mask) as usize])
    }

    /// Crossing sample of the last detection that [`HybridEkf::step`] reported, if the detector
    /// still knows it.
    pub fn last_reported_crossing(&self) -> Option<u64> {
        self.detector.last_crossing()
    }

    /// Accepts a filter read back from untrusted bytes (a serialized FMU state), or says which
    /// field is wrong. `fresh` is the filter the parameters give (just constructed): the model,
    /// `hybrid`, the initial estimate, the detector's design and every size and mask must equal
    /// its. What evolves must be what [`HybridEkf::step`] can have left: the detector as
    /// [`StreamingDog::check_restored`] requires, at the counters' sample (a failed sample takes
    /// its push back); the prior a finite positive definite estimate; the history finite (y NaN
    /// only where counted as missing), zero where nothing has been written yet, its a-priori
    /// estimates positive definite, its y the detector's inputs where the detector still holds
    /// them; the counters consistent with each other and with the detector (every detection
    /// fused if `hybrid`, `latency` re-filtered steps each, no more detections than the
    /// refractory time allows).
    pub fn check_restored(&self, fresh: &HybridEkf) -> Result<(), String> {
        use mems_core::state_check::{all_finite, ensure, same};
        same("model", &self.model, &fresh.model)?;
        same("hybrid", &self.hybrid, &fresh.hybrid)?;
        same("init", &self.init, &fresh.init)?;
        same("hist_v length", &self.hist_v.len(), &fresh.hist_v.len())?;
        same("hist_y length", &self.hist_y.len(), &fresh.hist_y.len())?;
        same("hist_prior length", &self.hist_prior.len(), &fresh.hist_prior.len())?;
        same("mask", &self.mask, &fresh.mask)?;
        self.detector.check_restored(&fresh.detector).map_err(|e| format!("detector: {e}"))?;
        self.prior.check_restored("prior")?;
        check_estimate(&self.prior, "restoring").map_err(|e| format!("prior: {e}"))?;
        let c = &self.counters;
        let k = c.samples;
        let n = self.detector.samples();
        ensure(n == k, || format!("counters.samples = {k} does not match the detector's {n} samples"))?;
        // history: slots of samples k − cap … k − 1, zero before the first cap samples
        let cap = self.hist_v.len() as u64;
        let zero = Estimate::new(Vector2::zeros(), Matrix2::zeros());
        all_finite("hist_v", self.hist_v.iter())?;
        let mut nan_y = 0;
        for (i, ((&v, &y), e)) in self.hist_v.iter().zip(self.hist_y.iter()).zip(self.hist_prior.iter()).enumerate() {
            if (i as u64) < k {
                ensure(!y.is_infinite(), || format!("hist_y[{i}] = {y} is infinite"))?;
                nan_y += y.is_nan() as u64;
                e.check_restored(&format!("hist_prior[{i}]"))?;
                check_estimate(e, "restoring").map_err(|err| format!("hist_prior[{i}]: {err}"))?;
            } else {
                ensure(v == 0.0 && y.to_bits() == 0 && *e == zero, || {
                    format!("history slot {i} (v {v:e}, y {y:e}, prior {:?}) is not empty after {k} samples", e.x)
                })?;
            }
        }
        // counters
        let missing = self.detector.missing();
        ensure(c.missing_y == missing && nan_y <= c.missing_y, || {
            format!("counters.missing_y = {} does not match the detector's {missing} missing samples or the {nan_y} NaN in the history", c.missing_y)
        })?;
        let made = Some(c.detections);
        ensure(
            made.is_some_and(|m| {
                m <= self.detector.max_detections() && (m > 0) == self.detector.last_crossing().is_some()
            }),
            || {
                format!("counters.detections = {} is not possible after {n} samples (at most {}; the detector's last crossing {:?})", c.detections, self.detector.max_detections(), self.detector.last_crossing())
            },
        )?;
        let fused = if self.hybrid { c.detections } else { 0 };
        ensure(c.fused == fused, || {
            format!("counters.fused = {} is not {fused} (hybrid = {}: every detection or none)", c.fused, self.hybrid)
        })?;
        let steps = fused.checked_mul(self.latency() as u64);
        ensure(Some(c.refiltered_steps) == steps, || {
            format!(
                "counters.refiltered_steps = {} is not the latency {} times counters.fused = {fused}",
                c.refiltered_steps,
                self.latency()
            )
        })?;
        // the y of the history as the detector quantised it, while its first ring holds them
        for j in k.saturating_sub(cap)..k {
            let (y, q) = (self.hist_y[(j & self.mask) as usize], self.detector.input(j));
            if let Some(q) = q.filter(|_| !y.is_nan()) {
                let want = self.detector.quantised(y) as i128;
                ensure(q == want, || {
                    format!(
                        "hist_y[{}] = {y:e} (sample {j}) is not the detector's input {q} (it quantises to {want})",
                        j & self.mask
                    )
                })?;
            }
        }
        Ok(())
    }

    /// Consumes sample k (drive `v` \[V\], `y` = y_cap \[V\]; NaN y is missing). See the module doc:
    /// an `Err` leaves the filter as it was.
    ///
    /// On an x86-64 processor with AVX2 and FMA the step runs as code compiled for them, and the
    /// fast path of the model's step ([`ThresholdModel::step`]) fuses its multiply-adds: its
    /// estimates then differ from the baseline build's in the last digits (tests: ≤ 1e-12
    /// relative; [`with_baseline_isa`](Self::with_baseline_isa)). The general step is the same
    /// bits in both.
    #[inline]
    pub fn step(&mut self, v: f64, y: f64) -> Result<StepOutput, EkfError> {
        #[cfg(target_arch = "x86_64")]
        if !self.baseline_isa && mems_core::fma::has_avx2_fma() {
            // SAFETY: the processor has AVX2 and FMA (checked on the line above).
            return unsafe { self.step_avx2(v, y) };
        }
        self.step_sse2(v, y)
    }

    /// [`step`](Self::step) in the baseline build (out of line: `step` is a small dispatch).
    #[inline(never)]
    fn step_sse2(&mut self, v: f64, y: f64) -> Result<StepOutput, EkfError> {
        self.step_any::<Separate>(v, y)
    }

    /// [`step`](Self::step) compiled for AVX2 + FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn step_avx2(&mut self, v: f64, y: f64) -> Result<StepOutput, EkfError> {
        self.step_any::<Fused>(v, y)
    }

    #[inline(always)]
    fn step_any<A: MulAdd>(&mut self, v: f64, y: f64) -> Result<StepOutput, EkfError> {
        if !v.is_finite() {
            return Err(EkfError::InfiniteMeasurement { what: "v_drive", value: v });
        }
        if y.is_infinite() {
            return Err(EkfError::InfiniteMeasurement { what: "y_cap", value: y });
        }
        let staged = self.detector.stage(y);
        let r = self.advance::<A>(v, y, staged.detection());
        if r.is_ok() {
            self.detector.commit(&staged);
        }
        r
    }

    /// Sample k after the detector's push: computes, then commits (nothing before the commit
    /// changes the filter but the scratch buffer). Always inlined: into each build of the step.
    #[inline(always)]
    fn advance<A: MulAdd>(&mut self, v: f64, y: f64, detection: Option<Detection>) -> Result<StepOutput, EkfError> {
        let k = self.counters.samples;
        let mask = self.mask;
        let latency = self.latency();
        let mut prior_k = self.prior;
        let mut refiltered = 0;
        let mut from = 0;
        // d.index = k − L by construction of the detector (the ring holds k − L … k − 1; the
        // check only fails for a corrupted state, which `check_restored` rejects); the
        // re-filtering runs L < the history's capacity steps, whatever the state says
        let late = detection
            .filter(|d| self.hybrid && k.checked_sub(d.index) == Some(latency as u64) && (latency as u64) <= mask);
        debug_assert!(!self.hybrid || detection.is_none() || late.is_some());
        if let Some(d) = late {
            if self.scratch.0.len() != latency {
                // a restored filter's first re-filtering (the buffer is not part of a state)
                let zero = Estimate::new(Vector2::zeros(), Matrix2::zeros());
                self.scratch = Scratch(vec![zero; latency].into_boxed_slice());
            }
            let c = d.index;
            let mut e = self.hist_prior[(c & mask) as usize];
            // sample c fuses the crossing (the general step); c + 1 … k − 1 by the fast path, each
            // step handing the next the comb kernel at its prior (ThresholdModel::try_step_carried:
            // no exponential of a step's result on the re-filtering's chain); NaN: not known
            let mut kernel = f64::NAN;
            // the model as a local: the loop's stores (the scratch buffer) cannot alias it, so
            // its constants stay in registers; the general step (the crossing, a declined sample)
            // out of line on a copy, so that the estimate need not live in memory
            let model = self.model;
            for (i, j) in (c..k).enumerate() {
                let at = (j & mask) as usize;
                let (vj, yj) = (self.hist_v[at], self.hist_y[at]);
                let carried = if j == c || self.reference {
                    None
                } else {
                    let known = if kernel.is_nan() { model.hot_kernel::<A>(&e) } else { Some(kernel) };
                    known.and_then(|kn| model.try_step_carried::<A>(&e, kn, vj, yj))
                };
                let next = match carried {
                    Some(s) => {
                        kernel = s.kernel_next;
                        s.next
                    }
                    None => {
                        kernel = f64::NAN;
                        let fix = if j == c { Some(d.frac) } else { None };
                        model.step_declined(e, vj, yj, fix)?.1
                    }
                };
                self.scratch.0[i] = next;
                e = next;
            }
            prior_k = e;
            refiltered = (k - c) as usize;
            from = c;
        }
        let (post, next, info) = self.model.step_inlined::<A>(&prior_k, v, y, None, self.reference)?;
        // commit
        for i in 0..refiltered {
            self.hist_prior[((from + 1 + i as u64) & mask) as usize] = self.scratch.0[i];
        }
        let at = (k & mask) as usize;
        self.hist_v[at] = v;
        self.hist_y[at] = y;
        self.hist_prior[at] = prior_k;
        self.prior = next;
        let c = &mut self.counters;
        c.samples += 1;
        c.missing_y += info.skipped_nan as u64;
        c.detections += detection.is_some() as u64;
        c.fused += (refiltered > 0) as u64;
        c.refiltered_steps += refiltered as u64;
        Ok(StepOutput { posterior: post, detection, fused: refiltered > 0, info, refiltered })
    }
}
