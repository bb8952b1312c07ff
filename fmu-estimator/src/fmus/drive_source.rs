//! `DriveSource` — the drive voltage u(t) of a coupled system as an FMU (SPEC §2: "drive u(t)"),
//! so that a system description (SSP) holds everything a run needs, the drive included.
//!
//! - `waveform = 1` sine: `u = offset + amplitude·sin(ω·τ + phase)`, `ω = 2π·frequency`,
//!   `du = amplitude·ω·cos(ω·τ + phase)` — evaluated in this order, which is the order of the
//!   fmpy masters' Python drive (`case_a_cosim.sine_drive`), so both give the same bits;
//! - `waveform = 2` frequency schedule: `schedule` lists knots `t0:f0,t1:f1,…` (s:Hz, t0 = 0,
//!   times increasing); f(τ) is piecewise linear through them and constant after the last (the
//!   format of `plant-tool sweep sched=`); the phase is its exact integral
//!   `φ(τ) = phase + 2π·∫₀^τ f`, accumulated knot by knot (precomputed at initialisation),
//!   `u = offset + amplitude·sin φ`, `du = amplitude·2π·f(τ)·cos φ` — the case B/C climbs
//!   onto the parametric resonance;
//! - cut-off: from `t ≥ t_cut` on, `u = v_after` and `du = 0` (the case B power cut-off, the
//!   case C ring-down under a DC bias).
//!
//! - `noise_sigma`: white Gaussian noise of the drive amplifier added to `u` (a new seeded
//!   sample per communication step, as in the sensing circuits); `du` stays the commanded slope.
//!   Default 0: the ideal source.
//!
//! Time is counted from the experiment's start (`startTime` of fmi2SetupExperiment): the
//! waveform, the `schedule` knots and `t_cut` refer to τ = t − startTime. Outputs describe the instance
//! time: after initialisation τ = 0, after `fmi2DoStep(t, h)` τ + h, kept as `anchor + n·h`
//! like the layer's clock, so with startTime 0 `τ_k = k·h` exactly (no running sum).
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use fmu_export::vars::{int_param, real_output, real_param, string_param, Var};
use fmu_export::{Context, DefaultExperiment, Model, StateInfo};
use mems_core::noise::Rng;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriveSource {
    waveform: i32,
    offset: f64,
    amplitude: f64,
    frequency: f64,
    schedule: String,
    phase: f64,
    t_cut: f64,
    v_after: f64,
    noise_sigma: f64,
    seed: i32,
    /// knots (t, f) of the schedule and 2π·∫₀^t f at each knot
    knots: Vec<(f64, f64, f64)>,
    // clock: τ = anchor + n·h
    anchor: f64,
    h: f64,
    n: u64,
    rng: Rng,
    noise: f64,
    // outputs
    u: f64,
    du: f64,
    f: f64,
}

fn vars() -> Vec<Var<DriveSource>> {
    type M = DriveSource;
    vec![
        int_param("waveform", 1, Some(1), Some(2), "1 sine at frequency, 2 frequency schedule (piecewise linear through the knots of schedule)", |m: &M| m.waveform, |m, x| m.waveform = x),
        real_param("offset", 0.0, "V", "DC offset of the drive", |m: &M| m.offset, |m, x| m.offset = x),
        real_param("amplitude", 1.0, "V", "amplitude of the sine", |m: &M| m.amplitude, |m, x| m.amplitude = x),
        real_param("frequency", 1700.0, "Hz", "frequency of the sine (waveform 1)", |m: &M| m.frequency, |m, x| m.frequency = x)
            .bounds(Some(0.0), None),
        string_param("schedule", "0:1700", "waveform 2: frequency knots t0:f0,t1:f1,... [s:Hz], t0 = 0, times increasing; piecewise linear, constant after the last",
                     |m: &M| m.schedule.as_str(), |m, s| m.schedule = s.to_owned()),
        real_param("phase", 0.0, "rad", "phase of the sine at t = 0", |m: &M| m.phase, |m, x| m.phase = x),
        real_param("t_cut", 1e30, "s", "cut-off time: from t >= t_cut on u = v_after, du = 0 (default: never)", |m: &M| m.t_cut, |m, x| m.t_cut = x),
        real_param("v_after", 0.0, "V", "drive voltage after the cut-off", |m: &M| m.v_after, |m, x| m.v_after = x),
        real_param("noise_sigma", 0.0, "V", "standard deviation of the drive amplifier's white noise added to u", |m: &M| m.noise_sigma, |m, x| m.noise_sigma = x)
            .bounds(Some(0.0), None),
        int_param("seed", 1, Some(0), None, "seed of the noise generator", |m: &M| m.seed, |m, x| m.seed = x),
        real_output("u", "V", "drive voltage at the instance time", |m: &M| m.u),
        real_output("du", "V/s", "time derivative of the drive voltage", |m: &M| m.du),
        real_output("f", "Hz", "instantaneous drive frequency (before the cut-off)", |m: &M| m.f),
    ]
}

impl DriveSource {
    fn now(&self) -> f64 {
        self.anchor + self.n as f64 * self.h
    }

    /// (u, du, f) at time τ.
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        if self.waveform == 1 {
            if t >= self.t_cut {
                return (self.v_after, 0.0, self.frequency);
            }
            let w = 2.0 * PI * self.frequency;
            let x = w * t + self.phase;
            return (self.offset + self.amplitude * x.sin(), self.amplitude * w * x.cos(), self.frequency);
        }
        let (f, phi) = self.schedule_at(t);
        if t >= self.t_cut {
            return (self.v_after, 0.0, f);
        }
        let ph = self.phase + phi;
        (self.offset + self.amplitude * ph.sin(), self.amplitude * 2.0 * PI * f * ph.cos(), f)
    }

    /// f(τ) and 2π·∫₀^τ f of the schedule: the segment by binary search, so a schedule of
    /// many knots costs O(log n) per step.
    fn schedule_at(&self, t: f64) -> (f64, f64) {
        let k = &self.knots;
        let j = k.partition_point(|knot| knot.0 <= t);
        if j < k.len() {
            let ((t0, f0, p0), (t1, f1, _)) = (k[j.max(1) - 1], k[j.max(1)]);
            let s = (f1 - f0) / (t1 - t0);
            let u = t - t0;
            return (f0 + s * u, p0 + 2.0 * PI * (f0 * u + 0.5 * s * u * u));
        }
        let (tl, fl, pl) = k[k.len() - 1];
        (fl, pl + 2.0 * PI * fl * (t - tl))
    }
}

/// Parses `t0:f0,t1:f1,…`: t0 = 0, times strictly increasing, frequencies ≥ 0; the phase at
/// each knot is accumulated segment by segment.
fn parse_schedule(s: &str) -> Result<Vec<(f64, f64, f64)>, String> {
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for p in s.split(',') {
        let (t, f) = p.trim().split_once(':').ok_or_else(|| format!("schedule = {s:?}: knot {p:?} is not t:f"))?;
        let t: f64 = t.trim().parse().map_err(|e| format!("schedule = {s:?}: knot {p:?}: {e}"))?;
        let f: f64 = f.trim().parse().map_err(|e| format!("schedule = {s:?}: knot {p:?}: {e}"))?;
        if !(t.is_finite() && f.is_finite() && f >= 0.0) {
            return Err(format!("schedule = {s:?}: knot {p:?} needs a finite time and a finite frequency >= 0"));
        }
        pts.push((t, f));
    }
    if pts[0].0 != 0.0 || pts.windows(2).any(|w| w[1].0 <= w[0].0) {
        return Err(format!("schedule = {s:?}: the first knot must be at t = 0 and the times must increase"));
    }
    let mut out = Vec::with_capacity(pts.len());
    let mut phase = 0.0;
    for (i, &(t, f)) in pts.iter().enumerate() {
        if i > 0 {
            let (t0, f0) = pts[i - 1];
            let u = t - t0;
            phase += 2.0 * PI * (f0 * u + 0.5 * (f - f0) / u * u * u);
        }
        out.push((t, f, phase));
    }
    Ok(out)
}

impl Model for DriveSource {
    const MODEL_IDENTIFIER: &'static str = "DriveSource";
    const DESCRIPTION: &'static str =
        "Drive voltage source of the coupled systems: sine or linear frequency sweep with an optional cut-off, and its time derivative";
    const DOCUMENTATION: &'static str = include_str!("drive_source.md");
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> =
        Some(DefaultExperiment { start_time: 0.0, stop_time: 0.01, step_size: 1.6e-6 });

    fmu_export::variable_table!(DriveSource, vars);

    fn new(_ctx: &Context) -> Result<Self, String> {
        Ok(DriveSource {
            waveform: 1,
            offset: 0.0,
            amplitude: 0.0,
            frequency: 0.0,
            schedule: String::new(),
            phase: 0.0,
            t_cut: f64::INFINITY,
            v_after: 0.0,
            noise_sigma: 0.0,
            seed: 1,
            knots: vec![(0.0, 0.0, 0.0)],
            anchor: 0.0,
            h: 0.0,
            n: 0,
            rng: Rng::new(1),
            noise: 0.0,
            u: 0.0,
            du: 0.0,
            f: 0.0,
        })
    }

    fn initialize(&mut self) -> Result<(), String> {
        // bounds are checked on set; the schedule is parsed here (never in a step)
        self.knots =
            if self.waveform == 2 { parse_schedule(&self.schedule)? } else { vec![(0.0, self.frequency, 0.0)] };
        self.anchor = 0.0;
        self.h = 0.0;
        self.n = 0;
        self.rng = Rng::new(self.seed as u64);
        self.noise = self.rng.gaussian(self.noise_sigma);
        self.calculate()
    }

    fn calculate(&mut self) -> Result<(), String> {
        let (u, du, f) = self.eval(self.now());
        self.u = u + self.noise;
        self.du = du;
        self.f = f;
        Ok(())
    }

    fn do_step(&mut self, _t: f64, h: f64, _n: u64) -> Result<(), String> {
        if h.to_bits() != self.h.to_bits() {
            self.anchor = self.now();
            self.h = h;
            self.n = 0;
        }
        self.n += 1;
        self.noise = self.rng.gaussian(self.noise_sigma);
        self.calculate()
    }

    /// The knots are the schedule's; the source's own clock τ = anchor + n·h is the instance's
    /// time since its start; the held noise sample is finite (0 without noise); the outputs are
    /// the waveform at τ.
    fn accept_state(&mut self, fresh: &Self, info: &StateInfo) -> Result<(), String> {
        use mems_core::state_check::{ensure, finite, same, same_time};
        same("the schedule's knots", &self.knots, &fresh.knots)?;
        ensure(self.anchor >= 0.0 && self.h >= 0.0 && self.n <= 1 << 53 && (self.n == 0 || self.h > 0.0), || {
            format!("the source clock (anchor {:e} s, {} steps of {:e} s) is impossible", self.anchor, self.n, self.h)
        })?;
        same_time(
            "the source time",
            self.now(),
            info.time - info.start,
            info.time.abs().max(info.start.abs()).max(self.h),
        )?;
        finite("the held noise sample", self.noise)?;
        ensure(self.noise_sigma > 0.0 || self.noise == 0.0, || {
            format!("the held noise sample is {:e} V without noise", self.noise)
        })?;
        let mut check = self.clone();
        check.calculate()?;
        ensure([check.u, check.du, check.f].map(f64::to_bits) == [self.u, self.du, self.f].map(f64::to_bits), || {
            format!(
                "the outputs (u {:e}, du {:e}, f {:e}) are not the waveform at its time {:e} s",
                self.u,
                self.du,
                self.f,
                self.now()
            )
        })
    }
}

#[cfg(test)]
#[path = "tests/drive_source.rs"]
mod tests;
