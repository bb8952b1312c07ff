//! Period metrics of case C: one motion period's amplitude and phase from the extrema of the
//! angle and of the drive (definitions in [`super`]).
#![allow(non_snake_case)]

use serde::{Deserialize, Serialize};

use super::peak_tracker::{check_extremum, midpoint, not_after, Extremum, PeakTracker, PeakTrackerConfig};
use mems_core::state_check::ensure;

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
    /// half peak-to-peak \[rad\]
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
    pub(super) angle: PeakTracker,
    pub(super) drive: PeakTracker,
    /// times of the last drive maxima, oldest first (NaN: none)
    pub(super) drive_peaks: [f64; DRIVE_PEAKS],
    pub(super) last_max: Option<Extremum>,
    pub(super) last_min: Option<Extremum>,
    /// a period whose closing maximum is known, waiting for its prior drive peak to be certain
    pub(super) pending: Option<(Extremum, Extremum)>,
    pub(super) last: Option<Period>,
    pub(super) count: u64,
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
    pub fn check_restored(
        &self,
        fresh: &PeriodMetrics,
        samples: u64,
        time_of: &dyn Fn(u64) -> f64,
    ) -> Result<(), String> {
        self.angle.check_restored(&fresh.angle, "angle tracker", samples, time_of)?;
        self.drive.check_restored(&fresh.drive, "drive tracker", samples, time_of)?;
        let t_last = if samples > 0 { time_of(samples - 1) } else { f64::NAN };
        let mut seen = false;
        for (i, &t) in self.drive_peaks.iter().enumerate() {
            if t.is_nan() {
                ensure(!seen, || {
                    format!("drive_peaks[{i}] is none after a peak (oldest first): {:?}", self.drive_peaks)
                })?;
                continue;
            }
            not_after(&format!("drive_peaks[{i}]"), t, t_last)?;
            ensure(!seen || t >= self.drive_peaks[i - 1], || {
                format!("drive_peaks[{i}] = {t:?} s is before the peak ahead of it: {:?}", self.drive_peaks)
            })?;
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
            ensure(self.last_max.as_ref() == Some(max), || {
                format!("the pending period's maximum {max:?} is not the last maximum {:?}", self.last_max)
            })?;
        }
        let count = self.count;
        ensure(count <= samples, || format!("count = {count} periods in {samples} samples"))?;
        match &self.last {
            None => ensure(count == 0, || format!("count = {count} periods, but no last period"))?,
            Some(p) => {
                ensure(count > 0 && p.index == count - 1, || {
                    format!("the last period has index {} with count = {count}", p.index)
                })?;
                for (name, x) in [("t_trough", p.t_trough), ("t_peak", p.t_peak)] {
                    not_after(&format!("last period: {name}"), x, t_last)?;
                }
                for (name, x) in [("theta_max", p.theta_max), ("theta_min", p.theta_min), ("amplitude", p.amplitude)] {
                    mems_core::state_check::finite(&format!("last period: {name}"), x)?;
                }
                ensure(p.amplitude.to_bits() == midpoint(-p.theta_min, p.theta_max).to_bits(), || {
                    format!(
                        "last period: amplitude = {:e} is not half of theta_max - theta_min = {:e} - {:e}",
                        p.amplitude, p.theta_max, p.theta_min
                    )
                })?;
                ensure(p.t_drive_peak.is_nan() || (p.t_drive_peak.is_finite() && p.t_drive_peak <= p.t_peak), || {
                    format!(
                        "last period: t_drive_peak = {:?} s is not none or a time at or before t_peak = {:?} s",
                        p.t_drive_peak, p.t_peak
                    )
                })?;
                // a phase exactly where a motion period (and so a prior drive peak) is known
                let timed = !p.motion_period.is_nan();
                let phase = 360.0 * (p.t_peak - p.t_drive_peak) / p.motion_period;
                let ok = if timed {
                    p.motion_period.is_finite()
                        && p.motion_period > 0.0
                        && p.t_drive_peak.is_finite()
                        && p.phase_deg.to_bits() == phase.to_bits()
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

    #[cold]
    #[inline(never)]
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

    /// One sample at time t: drive voltage `v` \[V\] and angle `theta` \[rad\]. Returns the motion
    /// period completed at this sample, if any. Non-finite values are ignored by the tracker
    /// they feed. Always inlined, as [`PeakTracker::push`] is.
    #[inline(always)]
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
