//! Period metrics of case C: peak location (causal), one signal at a time ([`PeakTracker`]).
//!
//! Each signal (drive and angle) goes through a [`PeakTracker`]: a Schmitt trigger around a
//! mid-level with hysteresis splits it into alternating high and low lobes; within a lobe the
//! largest (smallest) sample is tracked and, once `half_width` samples after it have arrived,
//! a least-squares parabola through the 2·half_width + 1 samples centred on it gives the
//! sub-sample location and value of the extremum (half_width = 1: the classical three-point
//! parabolic interpolation). The extremum is reported when the lobe ends (the signal crosses
//! mid ∓ hysteresis), i.e. with a latency of about a quarter period; a motion period is
//! reported once its prior drive peak is certain (a drive peak after t_peak has been seen, or
//! the next angle maximum arrived): up to ≈ 1.25 drive periods after t_peak. Nothing uses a
//! sample from the future of the moment it is reported at.
//!
//! The mid-level adapts to (max + min)/2 of the last reported pair and the hysteresis to
//! `hysteresis_frac` of the last half range (at least `hysteresis_min`); with a NaN
//! `mid_init` the first mid-level is learnt from the running range of the first samples.
//!
//! Accuracy of the fit on a sinusoid x = A·cos(ω·t) sampled at Ts with a window
//! ±h·Ts: the location is unbiased for a window centred on the true peak (the cos is even) and
//! biased by at most O((ω·h·Ts)²·Ts) otherwise, the value by ≈ A·(ω·h·Ts)⁴/24 relative. The
//! default window ±0.8 µs ([`PeriodMetricsConfig::for_sampling`](super::PeriodMetricsConfig::for_sampling)) is ±4.5° of a 15.5 kHz
//! period: value bias ≈ 2e-6·A. Noise on the samples averages over the window.
#![allow(non_snake_case)]

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use mems_core::state_check::ensure;

/// Largest `half_width` a [`PeakTracker`] accepts.
pub const MAX_HALF_WIDTH: usize = 4096;

/// How a [`PeakTracker`] segments and fits one signal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeakTrackerConfig {
    /// samples on each side of the extreme sample in the parabola fit (≥ 1; 1: three-point
    /// interpolation)
    pub half_width: usize,
    /// hysteresis as a fraction of the last half range (max − min)/2, in [0, 1)
    pub hysteresis_frac: f64,
    /// smallest hysteresis, in the unit of the signal (> 0): below it, noise is not a lobe
    pub hysteresis_min: f64,
    /// initial mid-level; NaN: learnt from the first samples
    pub mid_init: f64,
}

impl PeakTrackerConfig {
    fn validate(&self, what: &str) -> Result<(), String> {
        if !(1..=MAX_HALF_WIDTH).contains(&self.half_width) {
            return Err(format!("{what}: half_width = {} must be in 1..={MAX_HALF_WIDTH}", self.half_width));
        }
        if !(self.hysteresis_frac >= 0.0 && self.hysteresis_frac < 1.0) {
            return Err(format!("{what}: hysteresis_frac = {} must be in [0, 1)", self.hysteresis_frac));
        }
        if !(self.hysteresis_min > 0.0 && self.hysteresis_min.is_finite()) {
            return Err(format!("{what}: hysteresis_min = {:e} must be positive and finite", self.hysteresis_min));
        }
        if self.mid_init.is_infinite() {
            return Err(format!("{what}: mid_init must be finite or NaN (learn)"));
        }
        Ok(())
    }
}

/// A located maximum or minimum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Extremum {
    /// time of the extremum (sub-sample) \[s\]
    pub t: f64,
    /// value at the extremum (unit of the signal)
    pub value: f64,
    /// true: a maximum; false: a minimum
    pub is_max: bool,
}

/// (lo + hi)/2, finite for finite lo and hi (halved first where the sum would overflow).
#[inline]
pub(super) fn midpoint(lo: f64, hi: f64) -> f64 {
    let m = 0.5 * (hi + lo);
    if m.is_finite() {
        m
    } else {
        0.5 * hi + 0.5 * lo
    }
}

/// Lobe the tracker is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub(super) enum Lobe {
    /// mid-level not known yet (NaN `mid_init`): learning the range
    Learning,
    /// mid-level known, no lobe entered yet
    Unknown,
    High,
    Low,
}

/// Streaming extremum finder of one quasi-periodic signal (module docs). O(half_width) per
/// sample at most (the fit, once per lobe), O(1) otherwise; no allocation after `new`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeakTracker {
    pub(super) cfg: PeakTrackerConfig,
    /// last `ring.len()` samples (t, x), sample n at index n mod len
    pub(super) ring: Vec<(f64, f64)>,
    /// samples seen, and n mod ring.len()
    pub(super) n: u64,
    pub(super) pos: usize,
    pub(super) lobe: Lobe,
    pub(super) mid: f64,
    pub(super) hyst: f64,
    /// running range while learning
    pub(super) learn_lo: f64,
    pub(super) learn_hi: f64,
    /// extreme sample of the current lobe: value and sample number
    pub(super) best_x: f64,
    pub(super) best_n: u64,
    /// fitted extremum of the current `best` (None until half_width samples after it)
    pub(super) fitted: Option<Extremum>,
    pub(super) last_max: Option<f64>,
    pub(super) last_min: Option<f64>,
}

impl PeakTracker {
    pub fn new(cfg: PeakTrackerConfig) -> Result<Self, String> {
        cfg.validate("peak tracker")?;
        Ok(Self::fresh(cfg, vec![(f64::NAN, f64::NAN); 2 * cfg.half_width + 2]))
    }

    /// The state of a new tracker around the sample ring `ring` (of length 2·half_width + 2).
    fn fresh(cfg: PeakTrackerConfig, ring: Vec<(f64, f64)>) -> Self {
        let lobe = if cfg.mid_init.is_nan() { Lobe::Learning } else { Lobe::Unknown };
        PeakTracker {
            cfg,
            ring,
            n: 0,
            pos: 0,
            lobe,
            mid: cfg.mid_init,
            hyst: cfg.hysteresis_min,
            learn_lo: f64::INFINITY,
            learn_hi: f64::NEG_INFINITY,
            best_x: f64::NAN,
            best_n: 0,
            fitted: None,
            last_max: None,
            last_min: None,
        }
    }

    /// Becomes a copy of `src` without allocating (the ring's allocation is reused when the
    /// lengths agree, as they do for trackers of the same configuration).
    pub fn copy_from(&mut self, src: &PeakTracker) {
        let mut ring = std::mem::take(&mut self.ring);
        ring.clear();
        ring.extend_from_slice(&src.ring);
        *self = PeakTracker { ring, ..*src };
    }

    /// Back to the state of `new` (the ring keeps its allocation).
    pub fn reset(&mut self) {
        let mut ring = std::mem::take(&mut self.ring);
        ring.iter_mut().for_each(|s| *s = (f64::NAN, f64::NAN));
        *self = Self::fresh(self.cfg, ring);
    }

    pub fn config(&self) -> &PeakTrackerConfig {
        &self.cfg
    }

    /// Current mid-level (NaN while learning) and hysteresis.
    pub fn levels(&self) -> (f64, f64) {
        (self.mid, self.hyst)
    }

    #[inline]
    fn sample(&self, i: u64) -> (f64, f64) {
        self.ring[(i % self.ring.len() as u64) as usize]
    }

    /// Least-squares parabola through the samples best_n − h ..= hi (those still in the ring
    /// and not before the first sample); its vertex if it has the right curvature and lies
    /// inside the window, else the extreme sample itself.
    #[cold]
    #[inline(never)]
    fn fit(&self, hi: u64, is_max: bool) -> Extremum {
        let h = self.cfg.half_width as u64;
        let oldest = self.n.saturating_sub(self.ring.len() as u64);
        let lo = self.best_n.saturating_sub(h).max(oldest);
        let (tb, xb) = self.sample(self.best_n);
        let raw = Extremum { t: tb, value: xb, is_max };
        if hi < lo + 2 {
            return raw;
        }
        let (t_lo, _) = self.sample(lo);
        let (t_hi, _) = self.sample(hi);
        let dt = (t_hi - t_lo) / (hi - lo) as f64;
        if !(dt > 0.0 && dt.is_finite()) {
            return raw;
        }
        // normal equations of x − x_b = c0 + c1·τ + c2·τ², τ = (t − t_b)/dt
        let (mut s, mut r) = ([0.0f64; 5], [0.0f64; 3]);
        let (mut tau_min, mut tau_max) = (0.0f64, 0.0f64);
        for i in lo..=hi {
            let (t, x) = self.sample(i);
            let tau = (t - tb) / dt;
            let dx = x - xb;
            let t2 = tau * tau;
            s[0] += 1.0;
            s[1] += tau;
            s[2] += t2;
            s[3] += t2 * tau;
            s[4] += t2 * t2;
            r[0] += dx;
            r[1] += dx * tau;
            r[2] += dx * t2;
            tau_min = tau_min.min(tau);
            tau_max = tau_max.max(tau);
        }
        let A = Matrix3::new(s[0], s[1], s[2], s[1], s[2], s[3], s[2], s[3], s[4]);
        let Some(c) = A.lu().solve(&Vector3::new(r[0], r[1], r[2])) else { return raw };
        let (c0, c1, c2) = (c[0], c[1], c[2]);
        let curvature_ok = if is_max { c2 < 0.0 } else { c2 > 0.0 };
        if !curvature_ok {
            return raw;
        }
        let tau_v = -c1 / (2.0 * c2);
        if !(tau_v >= tau_min && tau_v <= tau_max) {
            return raw;
        }
        let (t, value) = (tb + tau_v * dt, xb + c0 - c1 * c1 / (4.0 * c2));
        // (samples near ±f64::MAX can overflow the normal equations: then the sample itself)
        if !(t.is_finite() && value.is_finite()) {
            return raw;
        }
        Extremum { t, value, is_max }
    }

    /// Starts tracking the lobe `lobe` at the current sample.
    #[inline]
    fn enter(&mut self, lobe: Lobe, x: f64) {
        self.lobe = lobe;
        self.best_x = x;
        self.best_n = self.n;
        self.fitted = None;
    }

    /// The mid-level and hysteresis of the last reported maximum and minimum (module docs), if
    /// both are known, in order, and within the range of f64 (levels beyond it, from extrema
    /// near ±f64::MAX, are not adopted: the levels stay finite, as the state check requires).
    fn adapted_levels(&self) -> Option<(f64, f64)> {
        let (hi, lo) = (self.last_max?, self.last_min?);
        let (mid, hyst) = (0.5 * (hi + lo), (self.cfg.hysteresis_frac * 0.5 * (hi - lo)).max(self.cfg.hysteresis_min));
        (hi > lo && mid.is_finite() && hyst.is_finite()).then_some((mid, hyst))
    }

    /// Ends the current lobe at sample `self.n` (the sample that left it): its extremum, if
    /// its extreme sample is a true local extremum (it has a neighbour before it, i.e. it is not
    /// the first sample of the record).
    #[cold]
    #[inline(never)]
    fn close(&mut self, is_max: bool) -> Option<Extremum> {
        if self.best_n == 0 {
            return None;
        }
        let e = match self.fitted {
            Some(e) => e,
            None => self.fit(self.n, is_max),
        };
        if is_max {
            self.last_max = Some(e.value);
        } else {
            self.last_min = Some(e.value);
        }
        if let Some((mid, hyst)) = self.adapted_levels() {
            self.mid = mid;
            self.hyst = hyst;
        }
        Some(e)
    }

    /// One sample (t, x), times increasing. Returns the extremum of a lobe that ended at this
    /// sample. A non-finite sample is ignored (it does not count as a sample).
    ///
    /// Always inlined (into the estimators' per-sample steps: the common sample is a store and
    /// three comparisons); the lobe's fit and close are out of line.
    #[inline(always)]
    pub fn push(&mut self, t: f64, x: f64) -> Option<Extremum> {
        // (t − t) + (x − x) is 0 exactly when both are finite: one comparison
        #[allow(clippy::eq_op)]
        let finite = (t - t) + (x - x) == 0.0;
        if !finite {
            return None;
        }
        self.ring[self.pos] = (t, x);
        self.pos += 1;
        if self.pos == self.ring.len() {
            self.pos = 0;
        }
        let h = self.cfg.half_width as u64;
        let mut out = None;
        match self.lobe {
            Lobe::Learning => {
                self.learn_lo = self.learn_lo.min(x);
                self.learn_hi = self.learn_hi.max(x);
                if self.learn_hi - self.learn_lo > 4.0 * self.cfg.hysteresis_min {
                    self.mid = midpoint(self.learn_lo, self.learn_hi);
                    self.lobe = Lobe::Unknown;
                }
            }
            Lobe::Unknown => {
                if x > self.mid + self.hyst {
                    self.enter(Lobe::High, x);
                } else if x < self.mid - self.hyst {
                    self.enter(Lobe::Low, x);
                }
            }
            Lobe::High => {
                if x > self.best_x {
                    self.best_x = x;
                    self.best_n = self.n;
                    self.fitted = None;
                } else if self.fitted.is_none() && self.n == self.best_n + h {
                    self.fitted = Some(self.fit(self.n, true));
                }
                if x < self.mid - self.hyst {
                    out = self.close(true);
                    self.enter(Lobe::Low, x);
                }
            }
            Lobe::Low => {
                if x < self.best_x {
                    self.best_x = x;
                    self.best_n = self.n;
                    self.fitted = None;
                } else if self.fitted.is_none() && self.n == self.best_n + h {
                    self.fitted = Some(self.fit(self.n, false));
                }
                if x > self.mid + self.hyst {
                    out = self.close(false);
                    self.enter(Lobe::High, x);
                }
            }
        }
        self.n += 1;
        out
    }
}

/// A time read back from a state is finite and not after `t_last`, the time of the last sample
/// fed (a fitted vertex may lie a rounding error beyond it).
pub(super) fn not_after(what: &str, t: f64, t_last: f64) -> Result<(), String> {
    let tol = 1e-9 * t_last.abs() + 1e-12;
    ensure(t.is_finite() && t <= t_last + tol, || {
        format!("{what} = {t:?} s is not a time at or before the last sample ({t_last:?} s)")
    })
}

/// An extremum read back from a state: finite, of the kind `is_max`, not after `t_last`.
pub(super) fn check_extremum(what: &str, e: &Extremum, is_max: bool, t_last: f64) -> Result<(), String> {
    ensure(e.is_max == is_max, || {
        format!("{what}.is_max = {} where a {} is expected", e.is_max, if is_max { "maximum" } else { "minimum" })
    })?;
    mems_core::state_check::finite(&format!("{what}.value"), e.value)?;
    not_after(&format!("{what}.t"), e.t, t_last)
}

impl PeakTracker {
    /// A tracker read back from untrusted bytes (an FMU state) is one that `fresh` (a tracker of
    /// the same configuration, as built by `new`) becomes when fed `samples` finite samples,
    /// sample i at `time_of(i)`: configuration and ring length equal, ring index and lobe
    /// consistent with the count, the samples finite at their times, levels and extrema finite
    /// and not after the last sample.
    pub fn check_restored(
        &self,
        fresh: &PeakTracker,
        what: &str,
        samples: u64,
        time_of: &dyn Fn(u64) -> f64,
    ) -> Result<(), String> {
        let (c, f) = (&self.cfg, &fresh.cfg);
        let same_cfg = c.half_width == f.half_width
            && c.hysteresis_frac.to_bits() == f.hysteresis_frac.to_bits()
            && c.hysteresis_min.to_bits() == f.hysteresis_min.to_bits()
            && c.mid_init.to_bits() == f.mid_init.to_bits();
        ensure(same_cfg, || format!("{what}: configuration {c:?} is not what the parameters give ({f:?})"))?;
        let len = self.ring.len();
        ensure(len == fresh.ring.len(), || {
            format!("{what}: ring length {len} is not what the parameters give ({})", fresh.ring.len())
        })?;
        let n = self.n;
        ensure(n == samples, || format!("{what}: n = {n} samples, but {samples} were fed"))?;
        ensure(self.pos as u64 == n % len as u64, || {
            format!("{what}: ring position pos = {} is not n mod {len} (n = {n})", self.pos)
        })?;
        // slots of the last min(n, len) samples hold them (finite, in time order), the others
        // have never been written
        let t_last = if n > 0 { time_of(n - 1) } else { f64::NAN };
        for i in n.saturating_sub(len as u64)..n {
            let (t, x) = self.ring[(i % len as u64) as usize];
            ensure(x.is_finite(), || format!("{what}: sample {i} = {x} in the ring is not finite"))?;
            ensure(t.to_bits() == time_of(i).to_bits(), || {
                format!("{what}: sample {i} in the ring is at t = {t:?} s, not at its time {:?} s", time_of(i))
            })?;
        }
        for s in (n.min(len as u64) as usize)..len {
            let (t, x) = self.ring[s];
            ensure(t.is_nan() && x.is_nan(), || {
                format!("{what}: ring slot {s} = ({t}, {x}) is written, but only {n} samples were fed")
            })?;
        }
        // the learnt range: never (the mid-level was given) or the range of finite samples
        let (lo, hi) = (self.learn_lo, self.learn_hi);
        let never = lo == f64::INFINITY && hi == f64::NEG_INFINITY;
        let learnt = lo.is_finite() && hi.is_finite() && lo <= hi;
        let learns = c.mid_init.is_nan();
        if learns {
            let range_ok = if n == 0 { never } else { learnt };
            ensure(range_ok, || format!("{what}: learnt range ({lo:e}, {hi:e}) is not the range of {n} samples"))?;
        } else {
            ensure(never, || format!("{what}: learnt range ({lo:e}, {hi:e}) with a given mid-level"))?;
        }
        // it learns until the range exceeds 4·hysteresis_min; then the range stays as it was
        // (the range is finite here: checked above)
        let still_learning = learns && (n == 0 || hi - lo <= 4.0 * c.hysteresis_min);
        ensure((self.lobe == Lobe::Learning) == still_learning, || {
            format!(
                "{what}: lobe {:?} does not follow from the learnt range ({lo:e}, {hi:e}) after {n} samples",
                self.lobe
            )
        })?;
        let h = c.half_width as u64;
        match self.lobe {
            Lobe::Learning | Lobe::Unknown => {
                let mid_ok = match self.lobe {
                    Lobe::Learning => self.mid.is_nan(),
                    _ if learns => self.mid.to_bits() == midpoint(lo, hi).to_bits(),
                    _ => self.mid.to_bits() == c.mid_init.to_bits(),
                };
                ensure(mid_ok, || {
                    format!("{what}: mid-level {:e} in lobe {:?} is not the given or learnt one", self.mid, self.lobe)
                })?;
                ensure(self.hyst.to_bits() == c.hysteresis_min.to_bits(), || {
                    format!(
                        "{what}: hysteresis {:e} before the first lobe is not hysteresis_min {:e}",
                        self.hyst, c.hysteresis_min
                    )
                })?;
                let untouched = self.best_x.is_nan()
                    && self.best_n == 0
                    && self.fitted.is_none()
                    && self.last_max.is_none()
                    && self.last_min.is_none();
                ensure(untouched, || {
                    format!("{what}: in lobe {:?} (no lobe entered yet) it holds an extremum (best_n = {}, best_x = {:e}, fitted {:?}, last max {:?}, last min {:?})",
                    self.lobe, self.best_n, self.best_x, self.fitted, self.last_max, self.last_min)
                })?;
            }
            Lobe::High | Lobe::Low => {
                mems_core::state_check::finite(&format!("{what}: mid-level"), self.mid)?;
                ensure(self.hyst.is_finite() && self.hyst >= c.hysteresis_min, || {
                    format!(
                        "{what}: hysteresis {:e} is not finite and at least hysteresis_min {:e}",
                        self.hyst, c.hysteresis_min
                    )
                })?;
                mems_core::state_check::finite(&format!("{what}: best_x"), self.best_x)?;
                ensure(self.best_n < n, || format!("{what}: best_n = {} is not a sample seen (n = {n})", self.best_n))?;
                let due = n - self.best_n > h;
                ensure(self.fitted.is_some() == due, || {
                    format!(
                        "{what}: fitted = {:?} {} {h} samples after best_n = {} (n = {n})",
                        self.fitted,
                        if due { "missing" } else { "before" },
                        self.best_n
                    )
                })?;
                if let Some(e) = &self.fitted {
                    check_extremum(&format!("{what}: fitted"), e, self.lobe == Lobe::High, t_last)?;
                }
                if n - self.best_n <= len as u64 {
                    let (_, x) = self.ring[(self.best_n % len as u64) as usize];
                    ensure(x.to_bits() == self.best_x.to_bits(), || {
                        format!(
                            "{what}: best_x = {:e} is not sample best_n = {} in the ring ({x:e})",
                            self.best_x, self.best_n
                        )
                    })?;
                }
                // the levels were adapted to the last extrema when the later of them was reported;
                // before a maximum and a minimum were both reported, they are the initial ones
                let initial = (if learns { midpoint(lo, hi) } else { c.mid_init }, c.hysteresis_min);
                let levels = match (self.adapted_levels(), self.last_max.is_some() && self.last_min.is_some()) {
                    (Some(l), _) => Some(l),
                    (None, false) => Some(initial),
                    (None, true) => None, // adapted earlier, or initial: any finite levels
                };
                if let Some((mid, hyst)) = levels {
                    ensure(mid.to_bits() == self.mid.to_bits() && hyst.to_bits() == self.hyst.to_bits(), || {
                        format!("{what}: levels (mid {:e}, hysteresis {:e}) are not those of the last extrema {:?}, {:?} or the initial ones ({mid:e}, {hyst:e})", self.mid, self.hyst, self.last_max, self.last_min)
                    })?;
                }
            }
        }
        for (name, v) in [("last_max", self.last_max), ("last_min", self.last_min)] {
            if let Some(x) = v {
                mems_core::state_check::finite(&format!("{what}: {name}"), x)?;
            }
        }
        Ok(())
    }
}
