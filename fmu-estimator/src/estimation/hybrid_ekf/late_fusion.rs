//! Hybrid EKF of case B: late detections, fused at the crossing instant ([`HybridEkf`]).
//!
//! The causal detector ([`StreamingDog`]) reports the crossing at sample c when it
//! consumes sample k = c + L (L = ⌊w/2⌋, fixed). The filter keeps a ring of the last L + 1
//! samples — drive, y_cap and the a-priori estimate — and on a detection re-runs the filter from
//! x̂⁻(t_c): the update at c now includes θ_th, then c + 1 … k − 1 with their stored inputs, then
//! sample k as usual, overwriting the stored a-priori estimates. Every Jacobian is re-evaluated
//! along the new trajectory, so the result is exactly (bit for bit, tested to 1e-12) what a filter
//! that had been told the detection at sample c in advance computes ([`filter_offline`](super::filter_offline)). Cost:
//! L extra steps per detection (two per period of motion: at w = 400 and 800 samples per period,
//! ≈ ½ extra step per sample on average); the ring and a scratch buffer of the same size are
//! allocated once. `hybrid = false` runs the same detector (its detections are reported, not
//! fused) and is the plain EKF on the same data.
#![allow(non_snake_case)]

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use super::{Estimate, ThresholdModel, UpdateInfo};
use crate::estimation::dog::{Detection, DogDesign, StreamingDog};
use crate::estimation::{check_estimate, EkfError};

/// What one [`HybridEkf::step`] produced.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepOutput {
    /// x̂⁺(t_k): every measurement up to sample k and every crossing known by now
    pub posterior: Estimate,
    /// x̂⁻(t_{k+1}): the prediction to the next sample (a co-simulation output "at t + h")
    pub prior_next: Estimate,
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
    /// re-filtered a-priori estimates before they are committed
    pub(super) scratch: Box<[Estimate]>,
    pub(super) counters: Counters,
    /// a numerical failure: further steps are refused until reset (part of a saved state: a
    /// restored failed filter refuses them with the same error)
    #[serde(with = "fault_serde")]
    pub(super) fault: Option<EkfError>,
}

impl HybridEkf {
    /// The filter from `init` (x̂⁻ at the first sample), with a detector of `design`.
    pub fn new(
        model: ThresholdModel,
        design: DogDesign,
        init: Estimate,
        hybrid: bool,
    ) -> Result<Self, String> {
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
            scratch: vec![zero; design.latency()].into_boxed_slice(),
            counters: Counters::default(),
            fault: None,
        })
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
        self.scratch.fill(zero);
        self.counters = Counters::default();
        self.fault = None;
        Ok(())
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

    /// The latched numerical failure, if any (every further step is refused with it).
    pub fn fault(&self) -> Option<EkfError> {
        self.fault
    }

    /// Crossing sample of the last detection that [`HybridEkf::step`] reported, if there was one
    /// and the detector still knows it (after a numerical failure at a sample with a detection,
    /// the detector has moved on to the unreported one: `None`).
    pub fn last_reported_crossing(&self) -> Option<u64> {
        self.detector.last_crossing().filter(|_| !self.unreported_detection())
    }

    /// A numerical failure happened at a sample at which the detector reported a crossing: the
    /// detector counts it, the counters do not.
    fn unreported_detection(&self) -> bool {
        let newest = self.detector.samples().checked_sub(1 + self.latency() as u64);
        self.fault.is_some() && newest.is_some() && self.detector.last_crossing() == newest
    }

    /// Accepts a filter read back from untrusted bytes (a serialized FMU state), or says which
    /// field is wrong. `fresh` is the filter the parameters give (just constructed): the model,
    /// `hybrid`, the initial estimate, the detector's design and every size and mask must equal
    /// its. What evolves must be what [`HybridEkf::step`] can have left: the detector as
    /// [`StreamingDog::check_restored`] requires and one sample ahead of the counters exactly
    /// when a fault is latched (it consumed the failing sample); the prior a finite positive
    /// definite estimate; the history finite (y NaN only where counted as missing), zero where
    /// nothing has been written yet, its a-priori estimates positive definite, its y the
    /// detector's inputs where the detector still holds them; the scratch the estimates the
    /// last fusion committed to the history (zero before the first); the counters consistent
    /// with each other and with the detector (every detection fused if `hybrid`, `latency`
    /// re-filtered steps each, no more detections than the refractory time allows).
    pub fn check_restored(&self, fresh: &HybridEkf) -> Result<(), String> {
        use mems_core::state_check::{all_finite, ensure, same};
        same("model", &self.model, &fresh.model)?;
        same("hybrid", &self.hybrid, &fresh.hybrid)?;
        same("init", &self.init, &fresh.init)?;
        same("hist_v length", &self.hist_v.len(), &fresh.hist_v.len())?;
        same("hist_y length", &self.hist_y.len(), &fresh.hist_y.len())?;
        same("hist_prior length", &self.hist_prior.len(), &fresh.hist_prior.len())?;
        same("mask", &self.mask, &fresh.mask)?;
        same("scratch length", &self.scratch.len(), &fresh.scratch.len())?;
        self.detector.check_restored(&fresh.detector).map_err(|e| format!("detector: {e}"))?;
        self.prior.check_restored("prior")?;
        check_estimate(&self.prior, "restoring").map_err(|e| format!("prior: {e}"))?;
        let c = &self.counters;
        let (k, faulted) = (c.samples, self.fault.is_some());
        let n = self.detector.samples();
        ensure(n.checked_sub(faulted as u64) == Some(k), || {
            format!("counters.samples = {k} does not match the detector's {n} samples ({})", if faulted { "a fault is latched: one more" } else { "no fault: as many" })
        })?;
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
        ensure(c.missing_y <= missing && missing - c.missing_y <= faulted as u64 && nan_y <= c.missing_y, || {
            format!("counters.missing_y = {} does not match the detector's {missing} missing samples or the {nan_y} NaN in the history", c.missing_y)
        })?;
        let made = c.detections.checked_add(self.unreported_detection() as u64);
        ensure(made.is_some_and(|m| m <= self.detector.max_detections() && (m > 0) == self.detector.last_crossing().is_some()), || {
            format!("counters.detections = {} is not possible after {n} samples (at most {}; the detector's last crossing {:?})", c.detections, self.detector.max_detections(), self.detector.last_crossing())
        })?;
        let fused = if self.hybrid { c.detections } else { 0 };
        ensure(c.fused == fused, || format!("counters.fused = {} is not {fused} (hybrid = {}: every detection or none)", c.fused, self.hybrid))?;
        let steps = fused.checked_mul(self.latency() as u64);
        ensure(Some(c.refiltered_steps) == steps, || {
            format!("counters.refiltered_steps = {} is not the latency {} times counters.fused = {fused}", c.refiltered_steps, self.latency())
        })?;
        // the y of the history as the detector quantised it, while its first ring holds them
        for j in k.saturating_sub(cap)..k {
            let (y, q) = (self.hist_y[(j & self.mask) as usize], self.detector.input(j));
            if let Some(q) = q.filter(|_| !y.is_nan()) {
                let want = self.detector.quantised(y) as i128;
                ensure(q == want, || format!("hist_y[{}] = {y:e} (sample {j}) is not the detector's input {q} (it quantises to {want})", j & self.mask))?;
            }
        }
        // the scratch: the a-priori estimates the last fusion re-filtered (samples c + 1 … c + L),
        // committed to the history, which still holds those of samples k − cap … (all zero
        // before the first fusion; unknown after a failure in a re-filtering)
        let refiltering_failed = self.hybrid && self.unreported_detection();
        let last_fused = self.detector.last_crossing().filter(|_| c.fused > 0 && !refiltering_failed);
        for (i, e) in self.scratch.iter().enumerate() {
            e.check_restored(&format!("scratch[{i}]"))?;
            let want = match last_fused {
                Some(cf) => (cf + 1 + i as u64 + cap >= k).then(|| self.hist_prior[((cf + 1 + i as u64) & self.mask) as usize]),
                None => (!refiltering_failed).then_some(zero),
            };
            ensure(want.is_none_or(|w| w == *e), || format!("scratch[{i}] (x {:?}) is not the re-filtered estimate the history holds ({:?})", e.x, want.map(|w| w.x)))?;
        }
        Ok(())
    }

    /// Consumes sample k (drive `v` \[V\], `y` = y_cap \[V\]; NaN y is missing). See the module doc.
    pub fn step(&mut self, v: f64, y: f64) -> Result<StepOutput, EkfError> {
        if let Some(e) = self.fault {
            return Err(e);
        }
        if !v.is_finite() {
            return Err(EkfError::InfiniteMeasurement {
                what: "v_drive",
                value: v,
            });
        }
        if y.is_infinite() {
            return Err(EkfError::InfiniteMeasurement {
                what: "y_cap",
                value: y,
            });
        }
        let r = self.advance(v, y);
        if let Err(e) = r {
            self.fault = Some(e);
        }
        r
    }

    #[inline]
    fn advance(&mut self, v: f64, y: f64) -> Result<StepOutput, EkfError> {
        let k = self.counters.samples;
        let mask = self.mask;
        let detection = self.detector.push(y);
        let mut prior_k = self.prior;
        let mut refiltered = 0;
        let mut from = 0;
        // d.index = k − L by construction of the detector (the ring holds k − L … k − 1; the
        // check only fails for a corrupted state, which `check_restored` rejects); the
        // re-filtering runs L < the history's capacity steps, whatever the state says
        let late = detection.filter(|d| {
            self.hybrid && k.checked_sub(d.index) == Some(self.scratch.len() as u64) && (self.scratch.len() as u64) <= mask
        });
        debug_assert!(!self.hybrid || detection.is_none() || late.is_some());
        if let Some(d) = late {
            let c = d.index;
            let mut e = self.hist_prior[(c & mask) as usize];
            for (i, j) in (c..k).enumerate() {
                let at = (j & mask) as usize;
                let fix = if j == c { Some(d.frac) } else { None };
                let (_, next, _) = self.model.step(&e, self.hist_v[at], self.hist_y[at], fix)?;
                self.scratch[i] = next;
                e = next;
            }
            prior_k = e;
            refiltered = (k - c) as usize;
            from = c;
        }
        let (post, next, info) = self.model.step(&prior_k, v, y, None)?;
        // commit
        for i in 0..refiltered {
            self.hist_prior[((from + 1 + i as u64) & mask) as usize] = self.scratch[i];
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
        Ok(StepOutput {
            posterior: post,
            prior_next: next,
            detection,
            fused: refiltered > 0,
            info,
            refiltered,
        })
    }
}

/// The latched fault of a saved state ([`EkfError`] holds `&'static str`s: they are saved by
/// name and read back as the names this module's steps use; any other name is refused).
mod fault_serde {
    use super::EkfError;
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Every name the steps of this module put into an error.
    const NAMES: [&str; 5] = ["v_drive", "y_cap", "threshold crossing", "the measurement update", "the prediction"];

    #[derive(Serialize, Deserialize)]
    enum Saved {
        InnovationVariance(String, f64),
        NonFinite(String),
        NotPositiveDefinite(String, f64, f64),
        OutsideMeasurementDomain(String, f64),
        InfiniteMeasurement(String, f64),
    }

    pub fn serialize<S: Serializer>(f: &Option<EkfError>, s: S) -> Result<S::Ok, S::Error> {
        f.map(|e| match e {
            EkfError::InnovationVariance { what, S } => Saved::InnovationVariance(what.into(), S),
            EkfError::NonFinite { after } => Saved::NonFinite(after.into()),
            EkfError::NotPositiveDefinite { after, min_diag, det } => Saved::NotPositiveDefinite(after.into(), min_diag, det),
            EkfError::OutsideMeasurementDomain { what, value } => Saved::OutsideMeasurementDomain(what.into(), value),
            EkfError::InfiniteMeasurement { what, value } => Saved::InfiniteMeasurement(what.into(), value),
        })
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<EkfError>, D::Error> {
        let name = |s: String| {
            NAMES.iter().copied().find(|n| *n == s).ok_or_else(|| D::Error::custom(format!("fault: unknown name {s:?}")))
        };
        Option::<Saved>::deserialize(d)?
            .map(|f| {
                Ok(match f {
                    Saved::InnovationVariance(w, S) => EkfError::InnovationVariance { what: name(w)?, S },
                    Saved::NonFinite(a) => EkfError::NonFinite { after: name(a)? },
                    Saved::NotPositiveDefinite(a, min_diag, det) => EkfError::NotPositiveDefinite { after: name(a)?, min_diag, det },
                    Saved::OutsideMeasurementDomain(w, value) => EkfError::OutsideMeasurementDomain { what: name(w)?, value },
                    Saved::InfiniteMeasurement(w, value) => EkfError::InfiniteMeasurement { what: name(w)?, value },
                })
            })
            .transpose()
    }
}
