//! Per-period amplitude and phase of the case-C scanner, computed causally (SPEC §6.4;
//! dissertation §5.3.1 and §5.5.3, Eq. 78–79 and 109–110, Table 5.3). Pure math, no FMI
//! types, no allocation per sample (the two small sample rings are allocated once in `new`).
//!
//! The same [`PeriodMetrics`] runs on a filter's estimate and on the ground truth, so the
//! scores of [`score_periods`] compare like with like.
//!
//! # Definitions
//!
//! The mirror moves at half the drive frequency (parametric resonance): one motion period
//! T_m spans two drive periods T_dr. For each motion period, delimited by two consecutive
//! maxima of θ,
//!
//! ```text
//! amplitude = (θ_max − θ_min) / 2            θ_max: the period's closing maximum,
//!                                            θ_min: the minimum between the two maxima
//! Δt        = t_peak − t_drive               t_drive: the last maximum of the drive voltage
//!                                            at or before t_peak (the "prior drive peak")
//! T_m       = 2·(t_drive − t_drive,prev)     from the two drive maxima before t_peak
//! phase_deg = 360° · Δt / T_m   ∈ [0°, 180°)
//! ```
//!
//! The 360° is the 2π that Eq. 79 omits (SPEC §6.4 erratum): a timing error δt is a phase
//! error 360°·δt/T_m, so two samples at 10 MHz of a 15.5 kHz motion are 1.12° and the 0.18°
//! target is ≈ 32 ns. T_m comes from the drive (the known, noise-free input), not from the
//! angle peaks: the factor that turns time into phase is then the same for every signal fed
//! with the same drive, and all of the phase error is timing error of the angle peak.
//!
//! # Sign (SPEC §6.6)
//!
//! Both numbers are invariant to θ → −θ: the maximum of −θ is the minimum of θ, half a motion
//! period = one drive period later, and so is the prior drive peak, so Δt is unchanged (in
//! steady state); the half peak-to-peak is unchanged. The period *times* are not: the periods
//! of −θ are delimited by the minima of θ. [`score_periods`] pairs periods by time, so to score
//! an estimate that converged to −θ, feed the truth metrics −θ_true (the same code on the
//! aligned truth); the tests do so.
//!
//! # Peak location (causal)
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
//! default window ±0.8 µs ([`PeriodMetricsConfig::for_sampling`]) is ±4.5° of a 15.5 kHz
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
    /// time of the extremum (sub-sample) [s]
    pub t: f64,
    /// value at the extremum (unit of the signal)
    pub value: f64,
    /// true: a maximum; false: a minimum
    pub is_max: bool,
}

/// (lo + hi)/2, finite for finite lo and hi (halved first where the sum would overflow).
#[inline]
fn midpoint(lo: f64, hi: f64) -> f64 {
    let m = 0.5 * (hi + lo);
    if m.is_finite() {
        m
    } else {
        0.5 * hi + 0.5 * lo
    }
}

/// Lobe the tracker is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
enum Lobe {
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
    cfg: PeakTrackerConfig,
    /// last `ring.len()` samples (t, x), sample n at index n mod len
    ring: Vec<(f64, f64)>,
    /// samples seen, and n mod ring.len()
    n: u64,
    pos: usize,
    lobe: Lobe,
    mid: f64,
    hyst: f64,
    /// running range while learning
    learn_lo: f64,
    learn_hi: f64,
    /// extreme sample of the current lobe: value and sample number
    best_x: f64,
    best_n: u64,
    /// fitted extremum of the current `best` (None until half_width samples after it)
    fitted: Option<Extremum>,
    last_max: Option<f64>,
    last_min: Option<f64>,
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
    #[inline]
    pub fn push(&mut self, t: f64, x: f64) -> Option<Extremum> {
        if !(t.is_finite() && x.is_finite()) {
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
fn not_after(what: &str, t: f64, t_last: f64) -> Result<(), String> {
    let tol = 1e-9 * t_last.abs() + 1e-12;
    ensure(t.is_finite() && t <= t_last + tol, || format!("{what} = {t:?} s is not a time at or before the last sample ({t_last:?} s)"))
}

/// An extremum read back from a state: finite, of the kind `is_max`, not after `t_last`.
fn check_extremum(what: &str, e: &Extremum, is_max: bool, t_last: f64) -> Result<(), String> {
    ensure(e.is_max == is_max, || format!("{what}.is_max = {} where a {} is expected", e.is_max, if is_max { "maximum" } else { "minimum" }))?;
    mems_core::state_check::finite(&format!("{what}.value"), e.value)?;
    not_after(&format!("{what}.t"), e.t, t_last)
}

impl PeakTracker {
    /// A tracker read back from untrusted bytes (an FMU state) is one that `fresh` (a tracker of
    /// the same configuration, as built by `new`) becomes when fed `samples` finite samples,
    /// sample i at `time_of(i)`: configuration and ring length equal, ring index and lobe
    /// consistent with the count, the samples finite at their times, levels and extrema finite
    /// and not after the last sample.
    pub fn check_restored(&self, fresh: &PeakTracker, what: &str, samples: u64, time_of: &dyn Fn(u64) -> f64) -> Result<(), String> {
        let (c, f) = (&self.cfg, &fresh.cfg);
        let same_cfg = c.half_width == f.half_width
            && c.hysteresis_frac.to_bits() == f.hysteresis_frac.to_bits()
            && c.hysteresis_min.to_bits() == f.hysteresis_min.to_bits()
            && c.mid_init.to_bits() == f.mid_init.to_bits();
        ensure(same_cfg, || format!("{what}: configuration {c:?} is not what the parameters give ({f:?})"))?;
        let len = self.ring.len();
        ensure(len == fresh.ring.len(), || format!("{what}: ring length {len} is not what the parameters give ({})", fresh.ring.len()))?;
        let n = self.n;
        ensure(n == samples, || format!("{what}: n = {n} samples, but {samples} were fed"))?;
        ensure(self.pos as u64 == n % len as u64, || format!("{what}: ring position pos = {} is not n mod {len} (n = {n})", self.pos))?;
        // slots of the last min(n, len) samples hold them (finite, in time order), the others
        // have never been written
        let t_last = if n > 0 { time_of(n - 1) } else { f64::NAN };
        for i in n.saturating_sub(len as u64)..n {
            let (t, x) = self.ring[(i % len as u64) as usize];
            ensure(x.is_finite(), || format!("{what}: sample {i} = {x} in the ring is not finite"))?;
            ensure(t.to_bits() == time_of(i).to_bits(), || format!("{what}: sample {i} in the ring is at t = {t:?} s, not at its time {:?} s", time_of(i)))?;
        }
        for s in (n.min(len as u64) as usize)..len {
            let (t, x) = self.ring[s];
            ensure(t.is_nan() && x.is_nan(), || format!("{what}: ring slot {s} = ({t}, {x}) is written, but only {n} samples were fed"))?;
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
            format!("{what}: lobe {:?} does not follow from the learnt range ({lo:e}, {hi:e}) after {n} samples", self.lobe)
        })?;
        let h = c.half_width as u64;
        match self.lobe {
            Lobe::Learning | Lobe::Unknown => {
                let mid_ok = match self.lobe {
                    Lobe::Learning => self.mid.is_nan(),
                    _ if learns => self.mid.to_bits() == midpoint(lo, hi).to_bits(),
                    _ => self.mid.to_bits() == c.mid_init.to_bits(),
                };
                ensure(mid_ok, || format!("{what}: mid-level {:e} in lobe {:?} is not the given or learnt one", self.mid, self.lobe))?;
                ensure(self.hyst.to_bits() == c.hysteresis_min.to_bits(), || format!("{what}: hysteresis {:e} before the first lobe is not hysteresis_min {:e}", self.hyst, c.hysteresis_min))?;
                let untouched = self.best_x.is_nan() && self.best_n == 0 && self.fitted.is_none() && self.last_max.is_none() && self.last_min.is_none();
                ensure(untouched, || format!("{what}: in lobe {:?} (no lobe entered yet) it holds an extremum (best_n = {}, best_x = {:e}, fitted {:?}, last max {:?}, last min {:?})",
                    self.lobe, self.best_n, self.best_x, self.fitted, self.last_max, self.last_min))?;
            }
            Lobe::High | Lobe::Low => {
                mems_core::state_check::finite(&format!("{what}: mid-level"), self.mid)?;
                ensure(self.hyst.is_finite() && self.hyst >= c.hysteresis_min, || format!("{what}: hysteresis {:e} is not finite and at least hysteresis_min {:e}", self.hyst, c.hysteresis_min))?;
                mems_core::state_check::finite(&format!("{what}: best_x"), self.best_x)?;
                ensure(self.best_n < n, || format!("{what}: best_n = {} is not a sample seen (n = {n})", self.best_n))?;
                let due = n - self.best_n > h;
                ensure(self.fitted.is_some() == due, || {
                    format!("{what}: fitted = {:?} {} {h} samples after best_n = {} (n = {n})", self.fitted, if due { "missing" } else { "before" }, self.best_n)
                })?;
                if let Some(e) = &self.fitted {
                    check_extremum(&format!("{what}: fitted"), e, self.lobe == Lobe::High, t_last)?;
                }
                if n - self.best_n <= len as u64 {
                    let (_, x) = self.ring[(self.best_n % len as u64) as usize];
                    ensure(x.to_bits() == self.best_x.to_bits(), || format!("{what}: best_x = {:e} is not sample best_n = {} in the ring ({x:e})", self.best_x, self.best_n))?;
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

/// Configuration of [`PeriodMetrics`]: one tracker for the angle, one for the drive.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriodMetricsConfig {
    pub angle: PeakTrackerConfig,
    pub drive: PeakTrackerConfig,
}

impl PeriodMetricsConfig {
    /// Defaults for signals sampled every `Ts` seconds: angle fit over ±0.8 µs (at least the
    /// three-point parabola), hysteresis ¼ of the half range, at least 2e-4 rad (0.011°, far
    /// below the ≈ 0.06 rad motion, above the estimate's sample-to-sample jitter), mid-level 0
    /// (the device is symmetric, SPEC §6.6); drive three-point parabola (noise free),
    /// hysteresis ¼ of the half range, at least 0.05 V, mid-level learnt.
    pub fn for_sampling(Ts: f64) -> Self {
        let h = if Ts > 0.0 && Ts.is_finite() { (0.8e-6 / Ts).round().clamp(1.0, 64.0) as usize } else { 1 };
        PeriodMetricsConfig {
            angle: PeakTrackerConfig { half_width: h, hysteresis_frac: 0.25, hysteresis_min: 2e-4, mid_init: 0.0 },
            drive: PeakTrackerConfig { half_width: 1, hysteresis_frac: 0.25, hysteresis_min: 0.05, mid_init: f64::NAN },
        }
    }
}

/// One complete motion period (module docs). Angles in rad, times in s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Period {
    /// 0 for the first period reported
    pub index: u64,
    /// time of the closing maximum of θ
    pub t_peak: f64,
    pub theta_max: f64,
    /// time and value of the minimum between the two maxima
    pub t_trough: f64,
    pub theta_min: f64,
    /// half peak-to-peak [rad]
    pub amplitude: f64,
    /// the prior drive peak (NaN if none was seen)
    pub t_drive_peak: f64,
    /// 2 × the drive period before t_peak (NaN if fewer than two drive peaks)
    pub motion_period: f64,
    /// 360°·(t_peak − t_drive_peak)/motion_period ∈ [0°, 180°) (NaN without drive peaks)
    pub phase_deg: f64,
}

impl Period {
    /// Amplitude in degrees (the unit of Table 5.3 and of the FMU output `amplitude_deg`).
    pub fn amplitude_deg(&self) -> f64 {
        self.amplitude.to_degrees()
    }
}

/// Drive peaks kept to find the prior one.
const DRIVE_PEAKS: usize = 4;

/// Streaming per-period amplitude and phase (module docs). Fed one sample (t, v_drive, θ) at a
/// time with increasing t; allocation-free after `new`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriodMetrics {
    angle: PeakTracker,
    drive: PeakTracker,
    /// times of the last drive maxima, oldest first (NaN: none)
    drive_peaks: [f64; DRIVE_PEAKS],
    last_max: Option<Extremum>,
    last_min: Option<Extremum>,
    /// a period whose closing maximum is known, waiting for its prior drive peak to be certain
    pending: Option<(Extremum, Extremum)>,
    last: Option<Period>,
    count: u64,
}

impl PeriodMetrics {
    pub fn new(cfg: PeriodMetricsConfig) -> Result<Self, String> {
        Ok(PeriodMetrics {
            angle: PeakTracker::new(cfg.angle).map_err(|e| format!("angle {e}"))?,
            drive: PeakTracker::new(cfg.drive).map_err(|e| format!("drive {e}"))?,
            drive_peaks: [f64::NAN; DRIVE_PEAKS],
            last_max: None,
            last_min: None,
            pending: None,
            last: None,
            count: 0,
        })
    }

    /// Back to the state of `new` (allocations kept).
    /// Becomes a copy of `src` without allocating (for a refused step's rollback).
    pub fn copy_from(&mut self, src: &PeriodMetrics) {
        self.angle.copy_from(&src.angle);
        self.drive.copy_from(&src.drive);
        self.drive_peaks = src.drive_peaks;
        self.last_max = src.last_max;
        self.last_min = src.last_min;
        self.pending = src.pending;
        self.last = src.last;
        self.count = src.count;
    }

    pub fn reset(&mut self) {
        self.angle.reset();
        self.drive.reset();
        self.drive_peaks = [f64::NAN; DRIVE_PEAKS];
        self.last_max = None;
        self.last_min = None;
        self.pending = None;
        self.last = None;
        self.count = 0;
    }

    /// Period metrics read back from untrusted bytes (an FMU state) are what `fresh` (built by
    /// `new` with the same configuration) becomes when fed `samples` samples with finite
    /// values, sample i at `time_of(i)` (the estimator and the FMU feed nothing else): both
    /// trackers as [`PeakTracker::check_restored`] says, the drive peaks in time order,
    /// extrema of the right kind, the last period consistent with the count and with itself,
    /// every value finite (NaN only where it means "none") and no time after the last sample.
    pub fn check_restored(&self, fresh: &PeriodMetrics, samples: u64, time_of: &dyn Fn(u64) -> f64) -> Result<(), String> {
        self.angle.check_restored(&fresh.angle, "angle tracker", samples, time_of)?;
        self.drive.check_restored(&fresh.drive, "drive tracker", samples, time_of)?;
        let t_last = if samples > 0 { time_of(samples - 1) } else { f64::NAN };
        let mut seen = false;
        for (i, &t) in self.drive_peaks.iter().enumerate() {
            if t.is_nan() {
                ensure(!seen, || format!("drive_peaks[{i}] is none after a peak (oldest first): {:?}", self.drive_peaks))?;
                continue;
            }
            not_after(&format!("drive_peaks[{i}]"), t, t_last)?;
            ensure(!seen || t >= self.drive_peaks[i - 1], || format!("drive_peaks[{i}] = {t:?} s is before the peak ahead of it: {:?}", self.drive_peaks))?;
            seen = true;
        }
        if let Some(e) = &self.last_max {
            check_extremum("last_max", e, true, t_last)?;
        }
        if let Some(e) = &self.last_min {
            check_extremum("last_min", e, false, t_last)?;
        }
        if let Some((max, min)) = &self.pending {
            check_extremum("pending maximum", max, true, t_last)?;
            check_extremum("pending minimum", min, false, t_last)?;
            ensure(self.last_max.as_ref() == Some(max), || format!("the pending period's maximum {max:?} is not the last maximum {:?}", self.last_max))?;
        }
        let count = self.count;
        ensure(count <= samples, || format!("count = {count} periods in {samples} samples"))?;
        match &self.last {
            None => ensure(count == 0, || format!("count = {count} periods, but no last period"))?,
            Some(p) => {
                ensure(count > 0 && p.index == count - 1, || format!("the last period has index {} with count = {count}", p.index))?;
                for (name, x) in [("t_trough", p.t_trough), ("t_peak", p.t_peak)] {
                    not_after(&format!("last period: {name}"), x, t_last)?;
                }
                for (name, x) in [("theta_max", p.theta_max), ("theta_min", p.theta_min), ("amplitude", p.amplitude)] {
                    mems_core::state_check::finite(&format!("last period: {name}"), x)?;
                }
                ensure(p.amplitude.to_bits() == midpoint(-p.theta_min, p.theta_max).to_bits(), || {
                    format!("last period: amplitude = {:e} is not half of theta_max - theta_min = {:e} - {:e}", p.amplitude, p.theta_max, p.theta_min)
                })?;
                ensure(p.t_drive_peak.is_nan() || (p.t_drive_peak.is_finite() && p.t_drive_peak <= p.t_peak), || {
                    format!("last period: t_drive_peak = {:?} s is not none or a time at or before t_peak = {:?} s", p.t_drive_peak, p.t_peak)
                })?;
                // a phase exactly where a motion period (and so a prior drive peak) is known
                let timed = !p.motion_period.is_nan();
                let phase = 360.0 * (p.t_peak - p.t_drive_peak) / p.motion_period;
                let ok = if timed {
                    p.motion_period.is_finite() && p.motion_period > 0.0 && p.t_drive_peak.is_finite() && p.phase_deg.to_bits() == phase.to_bits()
                } else {
                    p.phase_deg.is_nan()
                };
                ensure(ok, || {
                    format!("last period: phase_deg = {} does not follow from t_peak, t_drive_peak and motion_period = {:?}, {:?}, {:e} s", p.phase_deg, p.t_peak, p.t_drive_peak, p.motion_period)
                })?;
            }
        }
        Ok(())
    }

    /// The last complete period reported.
    pub fn last(&self) -> Option<&Period> {
        self.last.as_ref()
    }

    /// Periods reported so far.
    pub fn count(&self) -> u64 {
        self.count
    }

    fn complete(&mut self, max: Extremum, min: Extremum) -> Period {
        // prior drive peak: the latest at or before t_peak, and the one before it
        let mut t_d = f64::NAN;
        let mut t_d_prev = f64::NAN;
        for &t in self.drive_peaks.iter() {
            if t <= max.t {
                t_d_prev = t_d;
                t_d = t;
            }
        }
        let T_m = 2.0 * (t_d - t_d_prev);
        let phase_deg = 360.0 * (max.t - t_d) / T_m;
        // both or neither: none without two drive peaks (or where the ratio would overflow)
        let timed = T_m > 0.0 && phase_deg.is_finite();
        let p = Period {
            index: self.count,
            t_peak: max.t,
            theta_max: max.value,
            t_trough: min.t,
            theta_min: min.value,
            amplitude: midpoint(-min.value, max.value),
            t_drive_peak: t_d,
            motion_period: if timed { T_m } else { f64::NAN },
            phase_deg: if timed { phase_deg } else { f64::NAN },
        };
        self.count += 1;
        self.last = Some(p);
        p
    }

    /// One sample at time t: drive voltage `v` [V] and angle `theta` [rad]. Returns the motion
    /// period completed at this sample, if any. Non-finite values are ignored by the tracker
    /// they feed.
    #[inline]
    pub fn push(&mut self, t: f64, v: f64, theta: f64) -> Option<Period> {
        if let Some(e) = self.drive.push(t, v) {
            if e.is_max {
                self.drive_peaks.rotate_left(1);
                self.drive_peaks[DRIVE_PEAKS - 1] = e.t;
            }
        }
        let mut out = None;
        if let Some((max, min)) = self.pending {
            if self.drive_peaks[DRIVE_PEAKS - 1] > max.t {
                self.pending = None;
                out = Some(self.complete(max, min));
            }
        }
        if let Some(e) = self.angle.push(t, theta) {
            if e.is_max {
                if let Some((max, min)) = self.pending.take() {
                    // no drive peak after the previous maximum: complete it with what there is
                    out = Some(self.complete(max, min));
                }
                if let (Some(prev), Some(min)) = (self.last_max, self.last_min) {
                    if min.t > prev.t {
                        self.pending = Some((e, min));
                    }
                }
                self.last_max = Some(e);
            } else {
                self.last_min = Some(e);
            }
        }
        out
    }
}

/// Errors of paired periods, estimate − truth.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PeriodScore {
    /// periods paired (within `max_dt` of each other)
    pub n_paired: usize,
    /// of those, periods with a phase in both (the phase RMSE is over these)
    pub n_phase: usize,
    /// RMSE and mean error of the amplitude [deg]
    pub amplitude_rmse_deg: f64,
    pub amplitude_bias_deg: f64,
    /// RMSE and mean error of the phase [deg]; each difference wrapped into [−90°, 90°)
    /// (phases live in [0°, 180°), so 179° vs 1° is an error of 2°)
    pub phase_rmse_deg: f64,
    pub phase_bias_deg: f64,
}

/// Pairs each estimated period with the truth period whose `t_peak` is nearest, if within
/// `max_dt` (both slices sorted by `t_peak`, as [`PeriodMetrics`] reports them), and
/// returns the RMSEs of Eq. 109 (phase, over periods) and of the amplitude. Periods whose
/// `t_peak` is not finite are ignored. Offline scoring: allocates nothing, O(n + m).
pub fn score_periods(est: &[Period], truth: &[Period], max_dt: f64) -> PeriodScore {
    let mut s = PeriodScore::default();
    let (mut sa, mut sa2, mut sp, mut sp2) = (0.0, 0.0, 0.0, 0.0);
    let mut j = 0usize;
    for e in est.iter().filter(|p| p.t_peak.is_finite()) {
        while j + 1 < truth.len() && (truth[j + 1].t_peak - e.t_peak).abs() <= (truth[j].t_peak - e.t_peak).abs() {
            j += 1;
        }
        let Some(t) = truth.get(j) else { break };
        let within = (t.t_peak - e.t_peak).abs() <= max_dt;
        if !within {
            continue;
        }
        s.n_paired += 1;
        let da = e.amplitude_deg() - t.amplitude_deg();
        sa += da;
        sa2 += da * da;
        if e.phase_deg.is_finite() && t.phase_deg.is_finite() {
            let dp = (e.phase_deg - t.phase_deg + 90.0).rem_euclid(180.0) - 90.0;
            s.n_phase += 1;
            sp += dp;
            sp2 += dp * dp;
        }
    }
    let (n, m) = (s.n_paired as f64, s.n_phase as f64);
    s.amplitude_rmse_deg = if s.n_paired > 0 { (sa2 / n).sqrt() } else { f64::NAN };
    s.amplitude_bias_deg = if s.n_paired > 0 { sa / n } else { f64::NAN };
    s.phase_rmse_deg = if s.n_phase > 0 { (sp2 / m).sqrt() } else { f64::NAN };
    s.phase_bias_deg = if s.n_phase > 0 { sp / m } else { f64::NAN };
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use mems_core::noise::Rng;
    use std::f64::consts::PI;

    const F_DR: f64 = 31.12e3;

    /// V = 30 + 30·sin(2π·f_dr·t), θ = A·sin(π·f_dr·t + ψ) sampled at fs from t0 for `secs`.
    fn run(fs: f64, A: f64, psi: f64, t0: f64, secs: f64, noise: f64, cfg: PeriodMetricsConfig) -> Vec<Period> {
        let mut m = PeriodMetrics::new(cfg).expect("config");
        let mut rng = Rng::new(11);
        let n = (secs * fs) as usize;
        let mut out = Vec::new();
        for k in 0..n {
            let t = t0 + k as f64 / fs;
            let v = 30.0 + 30.0 * (2.0 * PI * F_DR * t).sin();
            let th = A * (PI * F_DR * t + psi).sin() + rng.gaussian(noise);
            if let Some(p) = m.push(t, v, th) {
                // causality: a period is reported after its peak, never before
                assert!(p.t_peak <= t, "reported at {t} before its peak {}", p.t_peak);
                out.push(p);
            }
        }
        out
    }

    /// The exact phase of θ = A·sin(π f t + ψ) against V's peaks, in [0°, 180°).
    fn exact_phase(psi: f64) -> f64 {
        // θ peaks at π f t + ψ = π/2 + 2πm; V peaks at 2π f t = π/2 + 2πn
        let t_dr = 1.0 / F_DR;
        let t_p = (0.5 * PI - psi) / (PI * F_DR);
        let t_d = 0.25 * t_dr;
        360.0 * (t_p - t_d).rem_euclid(t_dr) / (2.0 * t_dr)
    }

    #[test]
    fn recovers_known_amplitude_and_phase_of_a_sinusoid() {
        // psi chosen so that no peak falls on a sample: the parabola has to interpolate
        for &(fs, hw_note) in &[(10e6, "10 MHz"), (2e6, "2 MHz"), (1e6, "1 MHz")] {
            for &psi in &[0.3137, 1.9, -2.4] {
                let A = 0.0625;
                let cfg = PeriodMetricsConfig::for_sampling(1.0 / fs);
                let p = run(fs, A, psi, 1.234567e-6, 3e-3, 0.0, cfg);
                assert!(p.len() >= 44, "{hw_note}: {} periods in 3 ms", p.len());
                let want = exact_phase(psi);
                let (mut ea, mut ep): (f64, f64) = (0.0, 0.0);
                for q in &p[1..] {
                    ea = ea.max((q.amplitude - A).abs() / A);
                    let d = (q.phase_deg - want + 90.0).rem_euclid(180.0) - 90.0;
                    ep = ep.max(d.abs());
                    // T_m from two drive peaks (three-point parabola, ωTs = 2π/64 at 2 MHz)
                    let tm_tol = if fs >= 10e6 { 1e-6 } else { 5e-4 };
                    assert!((q.motion_period * F_DR - 2.0).abs() < tm_tol, "{}", q.motion_period * F_DR);
                }
                eprintln!("{hw_note}, psi {psi}: phase {want:.4}°, worst amplitude error {ea:.1e} (rel), phase {ep:.1e}°");
                // 10 MHz: 17-point fit, value bias ≈ A·(ω·0.8 µs)⁴/24-ish (measured 1.7e-7);
                // 1–2 MHz: three-/five-point parabola at 64–128 samples per motion period
                // (measured ≤ 1.7e-6 and ≤ 6e-3°). Tolerances ≈ 5× the measured worst case.
                let (ta, tp) = if fs >= 10e6 { (1e-6, 3e-4) } else { (1e-5, 3e-2) };
                assert!(ea < ta, "{hw_note}: amplitude error {ea:e} >= {ta:e}");
                assert!(ep < tp, "{hw_note}: phase error {ep:e}° >= {tp:e}°");
            }
        }
    }

    #[test]
    fn sign_flip_keeps_amplitude_and_phase() {
        let cfg = PeriodMetricsConfig::for_sampling(1e-7);
        let a = run(10e6, 0.06, 0.7, 0.0, 2e-3, 0.0, cfg);
        let b = run(10e6, 0.06, 0.7 + PI, 0.0, 2e-3, 0.0, cfg); // −θ
        assert!(a.len() > 20 && b.len() > 20);
        for (p, q) in a[1..].iter().zip(b[1..].iter()) {
            assert!((p.amplitude - q.amplitude).abs() < 1e-9);
            assert!((p.phase_deg - q.phase_deg).abs() < 1e-4, "{} vs {}", p.phase_deg, q.phase_deg);
            // the periods of −θ close half a motion period (one drive period) later or earlier
            let dt = (q.t_peak - p.t_peak).rem_euclid(2.0 / F_DR);
            assert!((dt * F_DR - 1.0).abs() < 1e-6, "{dt}");
        }
        let s = score_periods(&a, &a, 1.0 / (4.0 * F_DR));
        assert_eq!((s.n_paired, s.amplitude_rmse_deg, s.phase_rmse_deg), (a.len(), 0.0, 0.0));
        // unaligned (−θ against θ) nothing pairs within a quarter drive period
        assert_eq!(score_periods(&b, &a, 1.0 / (4.0 * F_DR)).n_paired, 0);
    }

    #[test]
    fn noise_averages_in_the_window_fit() {
        // white noise of 1e-4 rad per sample (≈ the size of an estimate's jitter is far less;
        // this is a stress case): the 17-point fit beats the three-point parabola
        let psi = 0.4;
        let want = exact_phase(psi);
        let mut rmse = [0.0; 2];
        for (i, h) in [1usize, 8].into_iter().enumerate() {
            let mut cfg = PeriodMetricsConfig::for_sampling(1e-7);
            cfg.angle.half_width = h;
            cfg.angle.hysteresis_min = 2e-3;
            let p = run(10e6, 0.06, psi, 0.0, 10e-3, 1e-4, cfg);
            let e2: f64 = p[1..]
                .iter()
                .map(|q| ((q.phase_deg - want + 90.0).rem_euclid(180.0) - 90.0).powi(2))
                .sum::<f64>()
                / (p.len() - 1) as f64;
            rmse[i] = e2.sqrt();
        }
        eprintln!("phase RMSE with 1e-4 rad noise: 3-point {:.3}°, 17-point {:.3}°", rmse[0], rmse[1]);
        // theory for the 17-point fit: σ_τ = σ/√(Σ τ²)/(2|c2|) = 1e-4/√408/(2·2.87e-6) ≈ 0.86
        // samples ≈ 0.48°, plus the bias of centring on a noise-selected sample
        assert!(rmse[1] < 0.5 * rmse[0], "{rmse:?}");
        assert!(rmse[1] < 1.0, "{rmse:?}");
    }

    #[test]
    fn dc_drive_gives_amplitude_without_phase() {
        let mut m = PeriodMetrics::new(PeriodMetricsConfig::for_sampling(1e-7)).expect("config");
        let mut got = Vec::new();
        for k in 0..400_000 {
            let t = k as f64 * 1e-7;
            if let Some(p) = m.push(t, 23.76, 0.05 * (2.0 * PI * 15.5e3 * t).cos()) {
                got.push(p);
            }
        }
        assert!(got.len() > 500, "{}", got.len());
        for p in &got {
            assert!(p.phase_deg.is_nan() && p.t_drive_peak.is_nan());
            assert!((p.amplitude - 0.05).abs() < 1e-8);
        }
        assert_eq!(m.count(), got.len() as u64);
        assert_eq!(m.last().map(|p| p.index), Some(got.len() as u64 - 1));
        m.reset();
        assert!(m.last().is_none() && m.count() == 0);
    }

    #[test]
    fn first_partial_lobe_is_not_a_peak() {
        // the record starts just after a maximum, going down: no maximum may be reported there
        let mut t = PeakTracker::new(PeakTrackerConfig {
            half_width: 1,
            hysteresis_frac: 0.25,
            hysteresis_min: 1e-3,
            mid_init: 0.0,
        })
        .expect("config");
        let mut ext = Vec::new();
        for k in 0..2000 {
            let tt = k as f64 * 1e-6;
            if let Some(e) = t.push(tt, (2.0 * PI * 1e3 * tt + 0.1).cos()) {
                ext.push(e);
            }
        }
        assert!(!ext[0].is_max, "{:?}", ext[0]);
        assert!((ext[0].t - (PI - 0.1) / (2.0 * PI * 1e3)).abs() < 1e-9, "{:?}", ext[0]);
        // alternating, with exact values
        for w in ext.windows(2) {
            assert_ne!(w[0].is_max, w[1].is_max);
        }
        for e in &ext {
            assert!((e.value.abs() - 1.0).abs() < 1e-9);
        }
        // non-finite samples are ignored
        assert!(t.push(1.0, f64::NAN).is_none());
    }

    #[test]
    fn restored_metrics_are_checked_field_by_field() {
        let fresh = PeriodMetrics::new(PeriodMetricsConfig::for_sampling(1e-7)).expect("config");
        let time_of = |i: u64| 2e-3 + i as f64 * 1e-7;
        fresh.check_restored(&fresh, 0, &time_of).expect("new");
        let mut m = fresh.clone();
        for k in 0..5000u64 {
            let t = time_of(k);
            m.push(t, 30.0 + 30.0 * (2.0 * PI * F_DR * t).sin(), 0.06 * (PI * F_DR * t + 0.4).sin());
            if k < 40 || k % 499 == 0 {
                m.check_restored(&fresh, k + 1, &time_of).unwrap_or_else(|e| panic!("after sample {k}: {e}"));
            }
        }
        assert!(m.count() > 2 && !m.drive_peaks[2].is_nan());
        type Forge = (&'static str, fn(&mut PeriodMetrics));
        let cases: [Forge; 14] = [
            ("angle tracker: configuration", |m| m.angle.cfg.half_width += 1),
            ("drive tracker: ring length 3", |m| {
                m.drive.ring.pop();
            }),
            ("angle tracker: ring position pos = 18", |m| m.angle.pos = m.angle.ring.len()),
            ("angle tracker: n = 5001 samples", |m| m.angle.n += 1),
            ("in the ring is not finite", |m| m.angle.ring[3].1 = f64::NAN),
            ("not at its time", |m| m.drive.ring[3].0 += 1e-12),
            ("phase_deg", |m| m.last.as_mut().expect("a period").motion_period *= 1.5),
            ("angle tracker: best_n", |m| m.angle.best_n = m.angle.n),
            ("angle tracker: levels", |m| m.angle.mid += 1e-9),
            ("drive tracker: lobe Learning", |m| m.drive.lobe = Lobe::Learning),
            ("is before the peak ahead of it", |m| m.drive_peaks.swap(2, 3)),
            ("last period: t_peak", |m| m.last.as_mut().expect("a period").t_peak = 1.0),
            ("the last period has index", |m| m.count += 1),
            ("last_max.is_max", |m| m.last_max.as_mut().expect("a maximum").is_max = false),
        ];
        for (what, forge) in cases {
            let mut g = m.clone();
            forge(&mut g);
            let e = g.check_restored(&fresh, 5000, &time_of).expect_err(what);
            assert!(e.contains(what), "{what}: {e}");
        }
    }

    #[test]
    fn bad_configuration_is_refused() {
        let good = PeriodMetricsConfig::for_sampling(1e-7);
        assert_eq!(good.angle.half_width, 8);
        assert_eq!(PeriodMetricsConfig::for_sampling(1e-6).angle.half_width, 1);
        for bad in [
            PeakTrackerConfig { half_width: 0, ..good.angle },
            PeakTrackerConfig { hysteresis_frac: 1.0, ..good.angle },
            PeakTrackerConfig { hysteresis_min: 0.0, ..good.angle },
            PeakTrackerConfig { mid_init: f64::INFINITY, ..good.angle },
        ] {
            assert!(PeriodMetrics::new(PeriodMetricsConfig { angle: bad, ..good }).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn scoring_pairs_by_time_and_wraps_phase() {
        let mk = |t: f64, a: f64, ph: f64| Period {
            index: 0,
            t_peak: t,
            theta_max: a,
            t_trough: t - 1.0,
            theta_min: -a,
            amplitude: a,
            t_drive_peak: f64::NAN,
            motion_period: 64e-6,
            phase_deg: ph,
        };
        let truth = [mk(0.0, 0.06, 179.0), mk(64e-6, 0.06, 10.0), mk(128e-6, 0.06, 10.0)];
        let d1 = 0.001f64.to_radians();
        let est = [mk(1e-6, 0.06 + d1, 1.0), mk(64e-6, 0.06 - d1, 13.0), mk(500e-6, 0.06, 10.0)];
        let s = score_periods(&est, &truth, 16e-6);
        assert_eq!((s.n_paired, s.n_phase), (2, 2));
        assert!((s.amplitude_rmse_deg - 0.001).abs() < 1e-12 && s.amplitude_bias_deg.abs() < 1e-12);
        // errors +2° (1 vs 179, wrapped) and +3°
        assert!((s.phase_rmse_deg - (6.5f64).sqrt()).abs() < 1e-12, "{s:?}");
        assert!((s.phase_bias_deg - 2.5).abs() < 1e-12);
        assert_eq!(score_periods(&[], &truth, 1.0).n_paired, 0);
        assert!(score_periods(&est, &[], 1.0).phase_rmse_deg.is_nan());
    }
}
