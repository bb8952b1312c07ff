//! `PiezoStagePlant` — the case A plant in MuJoCo (SPEC §3.7): the 6-DOF piezo micro-stage
//! with its PZT drive and off-axis coupling, and the on-stage gyroscope (MuJoCo `gyro` sensor
//! at the IMU site, then the error model of SPEC §4.4; see [`crate::stage`], [`crate::gyro`]).
//! The MJCF is read from the FMU's `resources/piezo_stage/`.
//!
//! A communication step of any length is integrated exactly to its end (substeps at the MuJoCo
//! timestep, the last one shortened); the drive commands and the temperature are held over the
//! step (zero-order hold). Each drive channel has a PZT drive amplifier (`mems_core::amplifier`:
//! `amp_bandwidth`, `amp_noise`; ideal by default, and then the legs get the held commands, the
//! plant bit for bit as before the amplifier): with a bandwidth the legs get its lagged output,
//! evaluated at every RK4 stage (at the start of each substep with Euler), so the voltage moves
//! within the step. The main
//! tilt channel's electrode voltage and its rate are the outputs `v_amp`, `dv_amp` (the source of
//! the sensing circuit's drive feedthrough). The gyro outputs hold the most recent sample of the
//! gyro's own (asynchronous) clock, 0 before its first sample.
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

use fmu_export::vars::{
    boolean, int_param, real_input, real_output, real_output_array, real_param, Causality, Var, Variability,
};
use fmu_export::{Context, DefaultExperiment, Model, StateInfo};
use mems_core::amplifier::Amplifier;

use super::slot::SimSlot;

use crate::gyro::{GyroParams, T_REF_DEGC};
use crate::stage::{Stage, StageConfig};

const DPS: f64 = std::f64::consts::PI / 180.0;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PiezoStagePlant {
    // inputs
    u: [f64; 3],
    temperature: f64,
    // parameters
    timestep: f64,
    compensation: bool,
    stiffness_scale: f64,
    gyro: GyroParams,
    seed: i32,
    device_seed: i32,
    amp_bandwidth: f64,
    amp_noise: f64,
    // outputs
    theta: [f64; 2],
    omega: [f64; 2],
    z: f64,
    v_z: f64,
    gyro_out: [f64; 3],
    v_amp: f64,
    dv_amp: f64,
    /// the drive amplifiers of (u_tilt_x, u_tilt_y, u_z) (after initialisation)
    amps: Option<[Amplifier; 3]>,
    // the instance's resources/ folder (never part of a state) and the simulation (a state
    // holds only its evolving part, see `fmus::slot`)
    #[serde(skip)]
    resources: Option<PathBuf>,
    sim: SimSlot<Stage>,
}

/// The drive channel whose amplifier output is `v_amp`, `dv_amp`: u_tilt_y (the main tilt axis).
const MAIN: usize = 1;

impl PiezoStagePlant {
    /// The outputs now, for the commands `u` as they stand (held: their rate is 0).
    fn outputs(&mut self) {
        if let (Some(s), Some(a)) = (self.sim.live(), self.amps.as_ref()) {
            self.theta = [s.q(3), s.q(4)];
            self.omega = [s.v(3), s.v(4)];
            self.z = s.q(2);
            self.v_z = s.v(2);
            self.gyro_out = s.gyro.output;
            self.v_amp = a[MAIN].voltage(self.u[MAIN]);
            self.dv_amp = a[MAIN].rate(self.u[MAIN], 0.0);
        }
    }

    /// The amplifier of drive channel `c` (0 u_tilt_x, 1 u_tilt_y, 2 u_z) has its own noise
    /// stream for the plant `seed`: bit 62 and the channel number above bit 40 set, never the
    /// gyro's seed (`seed` itself, below 2^31) nor another channel's.
    fn amp_seed(&self, c: usize) -> u64 {
        (self.seed as u64) | (1 << 62) | ((c as u64 + 1) << 40)
    }

    /// The amplifiers are ideal and noiseless: the legs get the held commands themselves.
    fn amps_ideal(&self) -> bool {
        self.amp_bandwidth == 0.0 && self.amp_noise == 0.0
    }

    pub fn stage(&self) -> Option<&Stage> {
        self.sim.live()
    }
}

fn vars() -> Vec<Var<PiezoStagePlant>> {
    type M = PiezoStagePlant;
    let mut v: Vec<Var<M>> = vec![
        real_input("u_tilt_x", 0.0, "V", "representative PZT drive voltage of the X-tilt leg pair", |m: &M| m.u[0], |m, x| m.u[0] = x)
            .bounds(Some(-1e3), Some(1e3)),
        real_input("u_tilt_y", 0.0, "V", "representative PZT drive voltage of the Y-tilt (main axis) leg pair", |m: &M| m.u[1], |m, x| m.u[1] = x)
            .bounds(Some(-1e3), Some(1e3)),
        real_input("u_z", 0.0, "V", "PZT drive voltage common to the four legs (vertical mode)", |m: &M| m.u[2], |m, x| m.u[2] = x)
            .bounds(Some(-1e3), Some(1e3)),
        real_input("temperature", T_REF_DEGC, "degC", "temperature of the IMU (changes the gyro scale factor and bias)", |m: &M| m.temperature, |m, x| m.temperature = x)
            .bounds(Some(-273.15), Some(1000.0)),
        real_param("timestep", 0.0, "s", "MuJoCo timestep; 0 uses the MJCF's <option timestep> (1.6e-6 s, RK4); a communication step shorter than it is one step of its own length", |m: &M| m.timestep, |m, x| m.timestep = x)
            .bounds(Some(0.0), Some(1e-5)),
        boolean("offaxis_compensation", Causality::Parameter, Variability::Fixed, true,
                "the stage's active off-axis compensation (leaves compensation_residual of the coupling)", |m: &M| m.compensation, |m, x| m.compensation = x),
        real_param("stiffness_scale", 1.0, "1", "scale of every flexure stiffness of this device against the MJCF's nominal one (manufacturing variation; the tilt frequency scales with its square root)", |m: &M| m.stiffness_scale, |m, x| m.stiffness_scale = x)
            .bounds(Some(0.5), Some(2.0)),
        real_param("gyro_rate", 7994.0, "Hz", "gyro sample rate (its own clock, about 8 kHz)", |m: &M| m.gyro.rate, |m, x| m.gyro.rate = x)
            .bounds(Some(1.0), Some(1e6)),
        real_param("gyro_phase", 37e-6, "s", "time of the first gyro sample", |m: &M| m.gyro.phase, |m, x| m.gyro.phase = x)
            .bounds(Some(0.0), None),
        real_param("gyro_sf_x", 1.012, "1", "gyro scale factor of X at 22.9 degC (datasheet: 1 +- 3 %)", |m: &M| m.gyro.sf[0], |m, x| m.gyro.sf[0] = x),
        real_param("gyro_sf_y", 1.0, "1", "gyro scale factor of Y at 22.9 degC (the calibrated axis)", |m: &M| m.gyro.sf[1], |m, x| m.gyro.sf[1] = x),
        real_param("gyro_sf_z", 0.991, "1", "gyro scale factor of Z at 22.9 degC", |m: &M| m.gyro.sf[2], |m, x| m.gyro.sf[2] = x),
        real_param("gyro_sf_tc", -4.2414e-3, "1/K", "relative scale-factor change per kelvin (Table 3.6: -5.43 % for +12.8 K)", |m: &M| m.gyro.sf_tc, |m, x| m.gyro.sf_tc = x),
    ];
    let cross: [(&'static str, usize, usize, f64); 6] = [
        ("gyro_cross_xy", 0, 1, 0.006),
        ("gyro_cross_xz", 0, 2, -0.004),
        ("gyro_cross_yx", 1, 0, 0.008),
        ("gyro_cross_yz", 1, 2, 0.003),
        ("gyro_cross_zx", 2, 0, -0.005),
        ("gyro_cross_zy", 2, 1, 0.007),
    ];
    macro_rules! cross_var {
        ($name:expr, $i:expr, $j:expr, $start:expr) => {
            real_param(
                $name,
                $start,
                "1",
                "gyro cross-axis sensitivity (output axis, rate axis; datasheet +- 2 %)",
                |m: &M| m.gyro.cross[$i][$j],
                |m, x| m.gyro.cross[$i][$j] = x,
            )
        };
    }
    v.push(cross_var!(cross[0].0, 0, 1, cross[0].3));
    v.push(cross_var!(cross[1].0, 0, 2, cross[1].3));
    v.push(cross_var!(cross[2].0, 1, 0, cross[2].3));
    v.push(cross_var!(cross[3].0, 1, 2, cross[3].3));
    v.push(cross_var!(cross[4].0, 2, 0, cross[4].3));
    v.push(cross_var!(cross[5].0, 2, 1, cross[5].3));
    v.extend([
        real_param(
            "gyro_bias_x",
            2.1 * DPS,
            "rad/s",
            "gyro bias of X at 22.9 degC (datasheet +- 5 dps)",
            |m: &M| m.gyro.bias[0],
            |m, x| m.gyro.bias[0] = x,
        ),
        real_param(
            "gyro_bias_y",
            -3.4 * DPS,
            "rad/s",
            "gyro bias of Y at 22.9 degC",
            |m: &M| m.gyro.bias[1],
            |m, x| m.gyro.bias[1] = x,
        ),
        real_param(
            "gyro_bias_z",
            1.2 * DPS,
            "rad/s",
            "gyro bias of Z at 22.9 degC",
            |m: &M| m.gyro.bias[2],
            |m, x| m.gyro.bias[2] = x,
        ),
        real_param(
            "gyro_bias_tc",
            0.02 * DPS,
            "rad/s/K",
            "gyro bias change per kelvin (all axes)",
            |m: &M| m.gyro.bias_tc,
            |m, x| m.gyro.bias_tc = x,
        ),
        real_param(
            "gyro_noise",
            0.1 * DPS,
            "rad/s",
            "gyro white noise per sample and axis (Table 3.1: 0.1 dps RMS)",
            |m: &M| m.gyro.noise,
            |m, x| m.gyro.noise = x,
        )
        .bounds(Some(0.0), None),
        real_param(
            "gyro_full_scale",
            2000.0 * DPS,
            "rad/s",
            "gyro saturation (+-2000 dps range); 0: none",
            |m: &M| m.gyro.full_scale,
            |m, x| m.gyro.full_scale = x,
        )
        .bounds(Some(0.0), None),
        real_param(
            "gyro_lsb",
            2000.0 / 32768.0 * DPS,
            "rad/s",
            "gyro quantisation step (16 bit over +-2000 dps); 0: none",
            |m: &M| m.gyro.lsb,
            |m, x| m.gyro.lsb = x,
        )
        .bounds(Some(0.0), None),
        int_param("seed", 1, Some(0), None, "seed of the gyro noise", |m: &M| m.seed, |m, x| m.seed = x),
        int_param("device_seed", 0, Some(0), None, "fabricated device: 0 the MJCF's design; any other value draws one device from the design's tolerances (mjcf/piezo_stage/README.md: each joint's stiffness and damping, the inertia, the PZT gain, misalignment and leg mismatch); the same seed in ParallelPlateSensor gives that device's electrodes", |m: &M| m.device_seed, |m, x| m.device_seed = x),
        real_param("amp_bandwidth", 0.0, "Hz", "PZT drive amplifier's -3 dB bandwidth, each of the three channels (first-order low-pass between the u_* command and the legs, with the stack's capacitive load; 0: an ideal amplifier)", |m: &M| m.amp_bandwidth, |m, x| m.amp_bandwidth = x)
            .bounds(Some(0.0), Some(1e9)),
        real_param("amp_noise", 0.0, "V/Hz0.5", "PZT drive amplifier's white noise density, each channel on its own stream, referred to its output and filtered by its bandwidth (one sample per communication step at the input, sigma = amp_noise*sqrt(1/(2h)); 0: none)", |m: &M| m.amp_noise, |m, x| m.amp_noise = x)
            .bounds(Some(0.0), Some(1e3)),
        real_output("theta_x", "rad", "stage tilt about X (off axis)", |m: &M| m.theta[0]),
        real_output("theta_y", "rad", "stage tilt about Y (main axis)", |m: &M| m.theta[1]),
        real_output("omega_x", "rad/s", "tilt rate about X", |m: &M| m.omega[0]),
        real_output("omega_y", "rad/s", "tilt rate about Y", |m: &M| m.omega[1]),
        real_output("z", "m", "vertical displacement", |m: &M| m.z),
        real_output("v_z", "m/s", "vertical velocity", |m: &M| m.v_z),
        real_output("gyro_x", "rad/s", "on-stage gyroscope, X axis (held sample)", |m: &M| m.gyro_out[0]),
        real_output("gyro_y", "rad/s", "on-stage gyroscope, Y axis (held sample)", |m: &M| m.gyro_out[1]),
        real_output("gyro_z", "rad/s", "on-stage gyroscope, Z axis (held sample)", |m: &M| m.gyro_out[2]),
        real_output("v_amp", "V", "voltage on the main tilt (u_tilt_y) legs now: its amplifier's output (u_tilt_y itself when ideal), with its noise", |m: &M| m.v_amp),
        real_output("dv_amp", "V/s", "rate of the main tilt legs' voltage now (0 when ideal: the command is held): the source of the sensing circuit's drive feedthrough", |m: &M| m.dv_amp),
    ]);
    v
}

impl Model for PiezoStagePlant {
    const MODEL_IDENTIFIER: &'static str = "PiezoStagePlant";
    const DESCRIPTION: &'static str =
        "Case A plant: 6-DOF piezo micro-stage in MuJoCo (MJCF in resources/) with PZT drive forces applied between mj_step1 and mj_step2, off-axis coupling and compensation, and the on-stage MEMS gyroscope with its error model";
    const DOCUMENTATION: &'static str = include_str!("piezo_stage_plant.md");
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> =
        Some(DefaultExperiment { start_time: 0.0, stop_time: 0.01, step_size: 1.6e-6 });

    fmu_export::variable_table!(PiezoStagePlant, vars);
    fmu_export::array_table!(PiezoStagePlant, || {
        vec![real_output_array(
            "gyro",
            Some("rad/s"),
            &[3],
            "on-stage gyroscope, X, Y and Z axes (gyro_x, gyro_y, gyro_z) as one array",
            |m: &PiezoStagePlant, out| out.copy_from_slice(&m.gyro_out),
        )]
    });

    fn new(ctx: &Context) -> Result<Self, String> {
        Ok(PiezoStagePlant {
            u: [0.0; 3],
            temperature: T_REF_DEGC,
            timestep: 0.0,
            compensation: true,
            stiffness_scale: 1.0,
            gyro: GyroParams {
                rate: 8000.0,
                phase: 0.0,
                sf: [1.0; 3],
                sf_tc: 0.0,
                cross: [[0.0; 3]; 3],
                bias: [0.0; 3],
                bias_tc: 0.0,
                noise: 0.0,
                full_scale: 0.0,
                lsb: 0.0,
            },
            seed: 1,
            device_seed: 0,
            theta: [0.0; 2],
            omega: [0.0; 2],
            z: 0.0,
            v_z: 0.0,
            gyro_out: [0.0; 3],
            amp_bandwidth: 0.0,
            amp_noise: 0.0,
            v_amp: 0.0,
            dv_amp: 0.0,
            amps: None,
            resources: ctx.resource_dir.clone(),
            sim: SimSlot::Empty,
        })
    }

    fn initialize(&mut self) -> Result<(), String> {
        let root = self.resources.as_ref().ok_or(
            "no resource location (fmuResourceLocation, resourcePath) was given at instantiation: the MJCF is read from the FMU's resources/ folder",
        )?;
        let cfg = StageConfig {
            timestep: (self.timestep > 0.0).then_some(self.timestep),
            compensation: self.compensation,
            stiffness_scale: self.stiffness_scale,
            gyro: self.gyro,
            seed: self.seed as u64,
            device_seed: self.device_seed,
        };
        let stage = Stage::load(&root.join("piezo_stage"), cfg, 0.0)?;
        let amp = |c: usize| Amplifier::new(self.amp_bandwidth, self.amp_noise, self.amp_seed(c), self.u[c]);
        self.amps = Some([amp(0)?, amp(1)?, amp(2)?]);
        self.sim = SimSlot::Live(stage);
        self.outputs();
        Ok(())
    }

    fn calculate(&mut self) -> Result<(), String> {
        self.outputs();
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, _n: u64) -> Result<(), String> {
        let ideal = self.amps_ideal();
        let (Some(sim), Some(amps)) = (self.sim.live_mut(), self.amps.as_mut()) else {
            return Err("the simulation is not initialised".into());
        };
        // kept only when the step succeeds; the commands are held over the step (zero-order
        // hold: no rate)
        let mut next = amps.clone();
        let segs = [0, 1, 2].map(|c| next[c].begin(self.u[c], 0.0, h));
        let cp = sim.checkpoint();
        let r = if ideal {
            sim.advance(t, h, self.u, self.temperature)
        } else {
            sim.advance_with(t, h, self.temperature, |s| segs.map(|g| g.at(s)))
        };
        if let Err(e) = r {
            sim.rollback(cp)?;
            return Err(e);
        }
        for (a, g) in next.iter_mut().zip(&segs) {
            a.finish(g, h);
        }
        *amps = next;
        self.outputs();
        Ok(())
    }

    /// The simulation is restored into the one `fresh` loaded from this instance's resources
    /// (device, MJCF hash, timestep, state size and MuJoCo time checked, see `mj::Sim::restore`;
    /// the gyro clock against the instance time, see `gyro::Gyro::check_restored`); each
    /// amplifier is checked against `fresh`'s (`Amplifier::check_restored`: the same parameters,
    /// a finite output and no noise sample without noise); the outputs must be the simulation's
    /// own. `v_amp`, `dv_amp` are recomputed from the restored amplifier and the inputs (what a
    /// get would give: a state saved after an input was set holds them from before the set).
    fn accept_state(&mut self, fresh: &Self, info: &StateInfo) -> Result<(), String> {
        self.resources = fresh.resources.clone();
        match (self.amps.as_ref(), fresh.amps.as_ref()) {
            (Some(a), Some(f)) => {
                for (c, (a, f)) in a.iter().zip(f).enumerate() {
                    a.check_restored(f).map_err(|e| format!("drive channel {}: {e}", DRIVES[c]))?;
                }
            }
            (None, None) => {}
            _ => return Err("the state's amplifiers do not match its simulation".into()),
        }
        self.sim.accept(&fresh.sim, info.time, info.time - info.start)?;
        let mut check = self.clone();
        check.outputs();
        let held = [
            self.theta[0],
            self.theta[1],
            self.omega[0],
            self.omega[1],
            self.z,
            self.v_z,
            self.gyro_out[0],
            self.gyro_out[1],
            self.gyro_out[2],
        ];
        let actual = [
            check.theta[0],
            check.theta[1],
            check.omega[0],
            check.omega[1],
            check.z,
            check.v_z,
            check.gyro_out[0],
            check.gyro_out[1],
            check.gyro_out[2],
        ];
        if let Some(i) = (0..held.len()).find(|&i| held[i].to_bits() != actual[i].to_bits()) {
            return Err(format!("output {} = {:e} is not the simulation's {:e}", OUTPUTS[i], held[i], actual[i]));
        }
        (self.v_amp, self.dv_amp) = (check.v_amp, check.dv_amp);
        Ok(())
    }
}

const DRIVES: [&str; 3] = ["u_tilt_x", "u_tilt_y", "u_z"];
const OUTPUTS: [&str; 9] = ["theta_x", "theta_y", "omega_x", "omega_y", "z", "v_z", "gyro_x", "gyro_y", "gyro_z"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_drive_channel_has_its_own_noise_stream_never_the_gyros() {
        let ctx = Context { instance_name: "t".into(), resource_dir: None };
        let mut m = PiezoStagePlant::new(&ctx).expect("new");
        let mut seen = std::collections::HashSet::new();
        for seed in [0, 1, 2, 12345, i32::MAX] {
            m.seed = seed;
            assert!(seen.insert(seed as u64), "the gyro's seed");
            for c in 0..3 {
                assert!(seen.insert(m.amp_seed(c)), "seed {seed}, channel {c}: a stream already used");
            }
        }
    }
}
