//! `MicroScannerPlant` — the scanner of cases B and C in MuJoCo (SPEC §3.8): the mirror on its
//! torsion hinge with the electrostatic comb torque (see [`crate::scanner`]). The device is
//! chosen by the String parameter `model` (`scanner_ch4` or `scanner_ch5`): its MJCF folder
//! is read from the FMU's `resources/<model>/` at `fmi2ExitInitializationMode`; a missing or
//! broken MJCF is an fmi2Error carrying MuJoCo's message.
//!
//! A communication step `[t, t+h]` of any length is integrated exactly to its end: substeps at
//! the MuJoCo timestep, the last one shortened. The drive within the step is
//! `v_drive + dv_drive·(τ − t)` (first-order hold; `dv_drive = 0`, its start value, gives a
//! zero-order hold), evaluated at every RK4 stage (each substep's start with Euler), is the command of the drive
//! amplifier (`mems_core::amplifier`: `amp_bandwidth`, `amp_noise`; ideal by default); the
//! electrodes get the amplifier's output, reported as `v_amp` and `dv_amp` for the sensing
//! circuit's feedthrough.
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

use fmu_export::vars::{int_param, real_input, real_output, real_param, string_param, Var};
use fmu_export::{Context, DefaultExperiment, Model, StateInfo};
use mems_core::amplifier::Amplifier;

use super::slot::SimSlot;
use crate::mj::device_dir;
use crate::scanner::{Scanner, ScannerConfig};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MicroScannerPlant {
    // inputs
    v_drive: f64,
    dv_drive: f64,
    // parameters
    model: String,
    theta_start: f64,
    omega_start: f64,
    timestep: f64,
    v_bias: f64,
    v_carrier: f64,
    t_noise: f64,
    seed: i32,
    device_seed: i32,
    amp_bandwidth: f64,
    amp_noise: f64,
    // outputs
    theta: f64,
    omega: f64,
    torque: f64,
    c_drive: f64,
    v_amp: f64,
    dv_amp: f64,
    /// the drive amplifier (after initialisation)
    amp: Option<Amplifier>,
    // the FMU's resources/ folder (the instance's, never part of a state) and the simulation
    // (after initialisation; a state holds only its evolving part, see `fmus::slot`)
    #[serde(skip)]
    resources: Option<PathBuf>,
    sim: SimSlot<Scanner>,
}

impl MicroScannerPlant {
    fn config(&self) -> ScannerConfig {
        ScannerConfig {
            timestep: (self.timestep > 0.0).then_some(self.timestep),
            theta_start: self.theta_start,
            omega_start: self.omega_start,
            v_bias: self.v_bias,
            v_carrier: self.v_carrier,
            t_noise: self.t_noise,
            seed: self.seed as u64,
            device_seed: self.device_seed,
        }
    }

    /// The outputs now, for the command `u_now` (the input `v_drive` extrapolated to now).
    fn outputs(&mut self, u_now: f64) {
        if let (Some(s), Some(a)) = (self.sim.live(), self.amp.as_ref()) {
            self.v_amp = a.voltage(u_now);
            self.dv_amp = a.rate(u_now, self.dv_drive);
            self.theta = s.theta();
            self.omega = s.omega();
            self.torque = s.torque(self.theta, self.v_amp);
            self.c_drive = s.c_drive();
        }
    }

    /// The amplifier's own noise stream for the plant `seed` (never a thermal-noise seed).
    fn amp_seed(&self) -> u64 {
        (self.seed as u64) | (1 << 62)
    }

    /// The simulation as the model runs it (after initialisation), for tools and tests.
    pub fn scanner(&self) -> Option<&Scanner> {
        self.sim.live()
    }
}

fn vars() -> Vec<Var<MicroScannerPlant>> {
    type M = MicroScannerPlant;
    vec![
        real_input("v_drive", 0.0, "V", "drive voltage on the comb electrodes at the start of the step", |m: &M| m.v_drive, |m, x| m.v_drive = x)
            .bounds(Some(-1e4), Some(1e4)),
        real_input("dv_drive", 0.0, "V/s", "rate of the drive voltage over the step (first-order hold; 0 holds v_drive)", |m: &M| m.dv_drive, |m, x| m.dv_drive = x)
            .bounds(Some(-1e12), Some(1e12)),
        string_param("model", "scanner_ch4", "device folder under resources/ (the MJCF): scanner_ch4 (case B) or scanner_ch5 (case C)",
                     |m: &M| m.model.as_str(), |m, s| m.model = s.to_owned()),
        real_param("theta_start", 0.0, "rad", "initial tilt angle", |m: &M| m.theta_start, |m, x| m.theta_start = x)
            .bounds(Some(-1.0), Some(1.0)),
        real_param("omega_start", 0.0, "rad/s", "initial angular velocity", |m: &M| m.omega_start, |m, x| m.omega_start = x)
            .bounds(Some(-1e5), Some(1e5)),
        real_param("timestep", 0.0, "s", "MuJoCo timestep; 0 uses the MJCF's <option timestep> (scanner_ch4 1e-5 s, scanner_ch5 1e-7 s, RK4); a communication step shorter than it is one step of its own length", |m: &M| m.timestep, |m, x| m.timestep = x)
            .bounds(Some(0.0), Some(1e-5)),
        real_param("V_bias", 10.0, "V", "DC bias of the separate sensing comb (scanner_ch4); scanner_ch5 senses through the drive electrodes and has none, the value is not used", |m: &M| m.v_bias, |m, x| m.v_bias = x)
            .bounds(Some(-1e3), Some(1e3)),
        real_param("V_carrier", 0.0, "V", "amplitude of a carrier far above the mechanics on the drive electrodes (case C: 6 V at 500 kHz); adds V_carrier^2/2 to V^2", |m: &M| m.v_carrier, |m, x| m.v_carrier = x)
            .bounds(Some(0.0), Some(1e3)),
        real_param("T_noise", 300.0, "K", "temperature of the thermal (Brownian) torque noise of the hinge damping; 0 switches it off", |m: &M| m.t_noise, |m, x| m.t_noise = x)
            .bounds(Some(0.0), Some(1e4)),
        int_param("seed", 1, Some(0), None, "seed of the thermal noise", |m: &M| m.seed, |m, x| m.seed = x),
        int_param("device_seed", 0, Some(0), None, "fabricated device: 0 the MJCF's design; any other value draws one device from the design's tolerances (mjcf/<model>/README.md: stiffness, damping, inertia, both combs' amplitudes, widths, centres and bases, the sensing comb's asymmetry), the same device as the circuit FMU's of that seed", |m: &M| m.device_seed, |m, x| m.device_seed = x),
        real_param("amp_bandwidth", 0.0, "Hz", "drive amplifier's -3 dB bandwidth (first-order low-pass between the v_drive command and the electrodes; 0: an ideal amplifier)", |m: &M| m.amp_bandwidth, |m, x| m.amp_bandwidth = x)
            .bounds(Some(0.0), Some(1e9)),
        real_param("amp_noise", 0.0, "V/Hz0.5", "drive amplifier's white noise density, referred to its output and filtered by its bandwidth (one sample per communication step at the input, sigma = amp_noise*sqrt(1/(2h)); 0: none)", |m: &M| m.amp_noise, |m, x| m.amp_noise = x)
            .bounds(Some(0.0), Some(1e3)),
        real_output("theta", "rad", "tilt angle", |m: &M| m.theta),
        real_output("omega", "rad/s", "angular velocity", |m: &M| m.omega),
        real_output("torque", "N.m", "electrostatic torque at the current angle and v_drive (drive comb, sensing-comb bias, carrier; without the thermal noise)", |m: &M| m.torque),
        real_output("C_drive", "F", "drive-electrode capacitance at the current angle", |m: &M| m.c_drive),
        real_output("v_amp", "V", "voltage on the drive electrodes now: the amplifier's output (v_drive itself when ideal), with its noise", |m: &M| m.v_amp),
        real_output("dv_amp", "V/s", "rate of the electrode voltage now (dv_drive when ideal): the source of a sensing circuit's drive feedthrough", |m: &M| m.dv_amp),
    ]
}

impl Model for MicroScannerPlant {
    const MODEL_IDENTIFIER: &'static str = "MicroScannerPlant";
    const DESCRIPTION: &'static str =
        "Cases B and C plant: electrostatic parametric micro-scanner in MuJoCo (MJCF in resources/) with the comb torque 1/2 dC/dtheta V^2 applied between mj_step1 and mj_step2";
    const DOCUMENTATION: &'static str = include_str!("micro_scanner_plant.md");
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> =
        Some(DefaultExperiment { start_time: 0.0, stop_time: 0.01, step_size: 2e-6 });

    fmu_export::variable_table!(MicroScannerPlant, vars);

    fn new(ctx: &Context) -> Result<Self, String> {
        Ok(MicroScannerPlant {
            v_drive: 0.0,
            dv_drive: 0.0,
            model: String::new(),
            theta_start: 0.0,
            omega_start: 0.0,
            timestep: 0.0,
            v_bias: 0.0,
            v_carrier: 0.0,
            t_noise: 0.0,
            seed: 1,
            device_seed: 0,
            theta: 0.0,
            omega: 0.0,
            torque: 0.0,
            c_drive: 0.0,
            amp_bandwidth: 0.0,
            amp_noise: 0.0,
            v_amp: 0.0,
            dv_amp: 0.0,
            amp: None,
            resources: ctx.resource_dir.clone(),
            sim: SimSlot::Empty,
        })
    }

    fn initialize(&mut self) -> Result<(), String> {
        let root = self.resources.as_ref().ok_or(
            "no resource location (fmuResourceLocation, resourcePath) was given at instantiation: the MJCF is read from the FMU's resources/ folder",
        )?;
        let dir = device_dir(root, &self.model)?;
        let sim = Scanner::load(&dir, self.config())?;
        self.amp = Some(Amplifier::new(self.amp_bandwidth, self.amp_noise, self.amp_seed(), self.v_drive)?);
        self.sim = SimSlot::Live(sim);
        self.outputs(self.v_drive);
        Ok(())
    }

    fn calculate(&mut self) -> Result<(), String> {
        self.outputs(self.v_drive);
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, _n: u64) -> Result<(), String> {
        let Some(sim) = self.sim.live_mut() else {
            return Err("the simulation is not initialised".into());
        };
        let amp = self.amp.as_mut().ok_or("the amplifier is not initialised")?;
        let mut next = amp.clone(); // kept only when the step succeeds
        let seg = next.begin(self.v_drive, self.dv_drive, h);
        let cp = sim.checkpoint();
        if let Err(e) = sim.advance_with(t, h, |tau| seg.at(tau - t)) {
            sim.rollback(cp)?;
            return Err(e);
        }
        next.finish(&seg, h);
        *amp = next;
        self.outputs(self.v_drive + self.dv_drive * h);
        Ok(())
    }

    /// The simulation is restored into the one `fresh` loaded from this instance's resources
    /// (device name, MJCF hash, timestep, state size and MuJoCo time checked, see
    /// `mj::Sim::restore`); the outputs that describe the simulation must be its own.
    fn accept_state(&mut self, fresh: &Self, info: &StateInfo) -> Result<(), String> {
        self.resources = fresh.resources.clone();
        let (amp, fresh_amp) = (self.amp.as_ref(), fresh.amp.as_ref());
        match (amp, fresh_amp) {
            (Some(a), Some(f)) => a.check_restored(f)?,
            (None, None) => {}
            _ => return Err("the state's amplifier does not match its simulation".into()),
        }
        self.sim.accept(&fresh.sim, info.time, info.time - info.start)?;
        let s = self.sim.live().ok_or("no simulation")?;
        for (name, held, actual) in
            [("theta", self.theta, s.theta()), ("omega", self.omega, s.omega()), ("C_drive", self.c_drive, s.c_drive())]
        {
            if held.to_bits() != actual.to_bits() {
                return Err(format!("output {name} = {held:e} is not the simulation's {actual:e}"));
            }
        }
        Ok(())
    }
}
