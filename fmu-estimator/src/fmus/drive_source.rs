//! `DriveSource` — the drive voltage u(t) of a coupled system as an FMU (SPEC §2: "drive u(t)"),
//! so that a system description (SSP) holds everything a run needs, the drive included.
//!
//! - `waveform = 1` sine: `u = offset + amplitude·sin(ω·t + phase)`, `ω = 2π·f_start`,
//!   `du = amplitude·ω·cos(ω·t + phase)` — evaluated in this order, which is the order of the
//!   fmpy masters' Python drive (`case_a_cosim.sine_drive`), so both give the same bits;
//! - `waveform = 2` linear sweep: the frequency goes linearly from `f_start` (t = 0) to `f_end`
//!   (t = `t_sweep`) and stays at `f_end`; the phase is its exact integral
//!   `φ(t) = phase + 2π·(f_start·t + ½·s·t²)`, `s = (f_end − f_start)/t_sweep` (continued with
//!   `2π·f_end·(t − t_sweep)` after the sweep), `u = offset + amplitude·sin φ`,
//!   `du = amplitude·2π·f(t)·cos φ` — the case B/C climb onto the parametric resonance;
//! - cut-off: from `t ≥ t_cut` on, `u = v_after` and `du = 0` (the case B power cut-off, the
//!   case C ring-down under a DC bias).
//!
//! - `noise_sigma`: white Gaussian noise of the drive amplifier added to `u` (a new seeded
//!   sample per communication step, as in the sensing circuits); `du` stays the commanded slope.
//!   Default 0: the ideal source.
//!
//! Time is counted from the experiment's start (`startTime` of fmi2SetupExperiment): the
//! waveform, `t_sweep` and `t_cut` refer to τ = t − startTime. Outputs describe the instance
//! time: after initialisation τ = 0, after `fmi2DoStep(t, h)` τ + h, kept as `anchor + n·h`
//! like the layer's clock, so with startTime 0 `τ_k = k·h` exactly (no running sum).
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::OnceLock;

use crate::fmi2::vars::{int_param, real_output, real_param, Var};
use crate::fmi2::{Context, DefaultExperiment, Model};
use crate::noise::Rng;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DriveSource {
    waveform: i32,
    offset: f64,
    amplitude: f64,
    f_start: f64,
    f_end: f64,
    t_sweep: f64,
    phase: f64,
    t_cut: f64,
    v_after: f64,
    noise_sigma: f64,
    seed: i32,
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
        int_param("waveform", 1, Some(1), Some(2), "1 sine at f_start, 2 linear frequency sweep f_start -> f_end over [0, t_sweep]", |m: &M| m.waveform, |m, x| m.waveform = x),
        real_param("offset", 0.0, "V", "DC offset of the drive", |m: &M| m.offset, |m, x| m.offset = x),
        real_param("amplitude", 1.0, "V", "amplitude of the sine", |m: &M| m.amplitude, |m, x| m.amplitude = x),
        real_param("f_start", 1700.0, "Hz", "drive frequency (sine) or the sweep's frequency at t = 0", |m: &M| m.f_start, |m, x| m.f_start = x)
            .bounds(Some(0.0), None),
        real_param("f_end", 1700.0, "Hz", "the sweep's frequency from t = t_sweep on (waveform 2)", |m: &M| m.f_end, |m, x| m.f_end = x)
            .bounds(Some(0.0), None),
        real_param("t_sweep", 0.0, "s", "duration of the sweep (waveform 2; 0: f_end from the start)", |m: &M| m.t_sweep, |m, x| m.t_sweep = x)
            .bounds(Some(0.0), None),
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

    /// (u, du, f) at time t.
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let f_now = self.frequency(t);
        if t >= self.t_cut {
            return (self.v_after, 0.0, f_now);
        }
        if self.waveform == 1 {
            let w = 2.0 * PI * self.f_start;
            let x = w * t + self.phase;
            return (self.offset + self.amplitude * x.sin(), self.amplitude * w * x.cos(), f_now);
        }
        let ph = self.phase + self.sweep_phase(t);
        (self.offset + self.amplitude * ph.sin(), self.amplitude * 2.0 * PI * f_now * ph.cos(), f_now)
    }

    fn frequency(&self, t: f64) -> f64 {
        if self.waveform == 1 {
            self.f_start
        } else if t >= self.t_sweep || self.t_sweep == 0.0 {
            self.f_end
        } else {
            self.f_start + (self.f_end - self.f_start) / self.t_sweep * t
        }
    }

    /// 2π·∫₀ᵗ f (without the initial phase).
    fn sweep_phase(&self, t: f64) -> f64 {
        let ts = self.t_sweep;
        if ts == 0.0 {
            return 2.0 * PI * self.f_end * t;
        }
        let s = (self.f_end - self.f_start) / ts;
        if t < ts {
            2.0 * PI * (self.f_start * t + 0.5 * s * t * t)
        } else {
            2.0 * PI * (self.f_start * ts + 0.5 * s * ts * ts) + 2.0 * PI * self.f_end * (t - ts)
        }
    }
}

impl Model for DriveSource {
    const MODEL_IDENTIFIER: &'static str = "DriveSource";
    const DESCRIPTION: &'static str =
        "Drive voltage source of the coupled systems: sine or linear frequency sweep with an optional cut-off, and its time derivative";
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> =
        Some(DefaultExperiment { start_time: 0.0, stop_time: 0.01, step_size: 1.6e-6 });

    fn variables() -> &'static [Var<Self>] {
        static VARS: OnceLock<Vec<Var<DriveSource>>> = OnceLock::new();
        VARS.get_or_init(vars)
    }

    fn new(_ctx: &Context) -> Result<Self, String> {
        Ok(DriveSource {
            waveform: 1,
            offset: 0.0,
            amplitude: 0.0,
            f_start: 0.0,
            f_end: 0.0,
            t_sweep: 0.0,
            phase: 0.0,
            t_cut: f64::INFINITY,
            v_after: 0.0,
            noise_sigma: 0.0,
            seed: 1,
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
        // bounds are checked on set; what remains is consistency
        if self.waveform == 2 && self.t_sweep == 0.0 && self.f_start != self.f_end {
            return Err(format!(
                "t_sweep = 0 with f_start = {:?} Hz != f_end = {:?} Hz: a sweep needs a positive duration",
                self.f_start, self.f_end
            ));
        }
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
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source() -> DriveSource {
        let mut m = DriveSource::new(&Context { instance_name: "t".into(), resource_dir: None }).expect("new");
        for v in DriveSource::variables() {
            v.apply_start(&mut m);
        }
        m
    }

    #[test]
    fn sine_is_the_python_drive_bit_for_bit() {
        let mut m = source();
        m.amplitude = 1.2;
        m.f_start = 1700.0;
        m.initialize().expect("init");
        let h = 1.6e-6;
        let w = 2.0 * PI * 1700.0;
        for k in 0..1000u64 {
            m.do_step(k as f64 * h, h, 1).expect("step");
            let t = (k + 1) as f64 * h;
            assert_eq!(m.u.to_bits(), (1.2 * (w * t).sin()).to_bits());
            assert_eq!(m.du.to_bits(), (1.2 * w * (w * t).cos()).to_bits());
        }
    }

    #[test]
    fn sweep_phase_is_continuous_and_the_cut_holds() {
        let mut m = source();
        m.waveform = 2;
        m.amplitude = 30.0;
        m.offset = 30.0;
        m.f_start = 1600.0;
        m.f_end = 1220.0;
        m.t_sweep = 0.1;
        m.t_cut = 0.12;
        m.initialize().expect("init");
        let e = 1e-9;
        let (a, b) = (m.sweep_phase(0.1 - e), m.sweep_phase(0.1 + e));
        assert!((b - a - 2.0 * PI * 1220.0 * 2.0 * e).abs() < 1e-6, "{a} {b}");
        assert_eq!(m.frequency(0.05), 1410.0);
        // du is the derivative of u (central difference)
        let t = 0.0371;
        let d = (m.eval(t + 1e-9).0 - m.eval(t - 1e-9).0) / 2e-9;
        assert!((d - m.eval(t).1).abs() < 1e-4 * m.eval(t).1.abs().max(1.0), "{d} vs {}", m.eval(t).1);
        assert_eq!(m.eval(0.12), (0.0, 0.0, 1220.0));
        assert!(m.eval(0.1199).0 != 0.0);
    }

    #[test]
    fn time_counts_from_the_start_and_an_inconsistent_sweep_is_refused() {
        let mut m = source();
        m.amplitude = 2.0;
        m.f_start = 1000.0;
        m.phase = 0.3;
        m.initialize().expect("init");
        assert_eq!(m.u, 2.0 * 0.3f64.sin());
        m.do_step(1e4, 1e-6, 1).expect("a late start is the waveform's origin");
        assert_eq!(m.u, 2.0 * (2.0 * PI * 1000.0 * 1e-6 + 0.3).sin());
        let mut m = source();
        m.waveform = 2;
        m.f_end = 100.0;
        let e = m.initialize().expect_err("sweep");
        assert!(e.contains("t_sweep"), "{e}");
    }
}
