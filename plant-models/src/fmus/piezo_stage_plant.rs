//! `PiezoStagePlant` — the case A plant in MuJoCo (SPEC §3.7): the 6-DOF piezo micro-stage
//! with its PZT drive and off-axis coupling, and the on-stage gyroscope (MuJoCo `gyro` sensor
//! at the IMU site, then the error model of SPEC §4.4; see [`crate::stage`], [`crate::gyro`]).
//! The MJCF is read from the FMU's `resources/piezo_stage/`.
//!
//! A communication step of any length is integrated exactly to its end (substeps at the MuJoCo
//! timestep, the last one shortened); the drive voltages and the temperature are held over the
//! step. The gyro outputs hold the most recent sample of the gyro's own (asynchronous) clock,
//! 0 before its first sample.
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

use fmu_export::vars::{boolean, int_param, real_input, real_output, real_param, Causality, Var, Variability};
use fmu_export::{Context, DefaultExperiment, Model, StateInfo};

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
    // outputs
    theta: [f64; 2],
    omega: [f64; 2],
    z: f64,
    v_z: f64,
    gyro_out: [f64; 3],
    // the instance's resources/ folder (never part of a state) and the simulation (a state
    // holds only its evolving part, see `fmus::slot`)
    #[serde(skip)]
    resources: Option<PathBuf>,
    sim: SimSlot<Stage>,
}

impl PiezoStagePlant {
    fn outputs(&mut self) {
        if let Some(s) = self.sim.live() {
            self.theta = [s.q(3), s.q(4)];
            self.omega = [s.v(3), s.v(4)];
            self.z = s.q(2);
            self.v_z = s.v(2);
            self.gyro_out = s.gyro.output;
        }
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
        real_param("timestep", 0.0, "s", "MuJoCo timestep; 0 uses the MJCF's <option timestep> (1.6e-7 s)", |m: &M| m.timestep, |m, x| m.timestep = x)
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
        real_output("theta_x", "rad", "stage tilt about X (off axis)", |m: &M| m.theta[0]),
        real_output("theta_y", "rad", "stage tilt about Y (main axis)", |m: &M| m.theta[1]),
        real_output("omega_x", "rad/s", "tilt rate about X", |m: &M| m.omega[0]),
        real_output("omega_y", "rad/s", "tilt rate about Y", |m: &M| m.omega[1]),
        real_output("z", "m", "vertical displacement", |m: &M| m.z),
        real_output("v_z", "m/s", "vertical velocity", |m: &M| m.v_z),
        real_output("gyro_x", "rad/s", "on-stage gyroscope, X axis (held sample)", |m: &M| m.gyro_out[0]),
        real_output("gyro_y", "rad/s", "on-stage gyroscope, Y axis (held sample)", |m: &M| m.gyro_out[1]),
        real_output("gyro_z", "rad/s", "on-stage gyroscope, Z axis (held sample)", |m: &M| m.gyro_out[2]),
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
            resources: ctx.resource_dir.clone(),
            sim: SimSlot::Empty,
        })
    }

    fn initialize(&mut self) -> Result<(), String> {
        let root = self.resources.as_ref().ok_or(
            "no fmuResourceLocation was given to fmi2Instantiate: the MJCF is read from the FMU's resources/ folder",
        )?;
        let cfg = StageConfig {
            timestep: (self.timestep > 0.0).then_some(self.timestep),
            compensation: self.compensation,
            stiffness_scale: self.stiffness_scale,
            gyro: self.gyro,
            seed: self.seed as u64,
            device_seed: self.device_seed,
        };
        self.sim = SimSlot::Live(Stage::load(&root.join("piezo_stage"), cfg, 0.0)?);
        self.outputs();
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, _n: u64) -> Result<(), String> {
        let Some(sim) = self.sim.live_mut() else {
            return Err("the simulation is not initialised".into());
        };
        let cp = sim.checkpoint();
        if let Err(e) = sim.advance(t, h, self.u, self.temperature) {
            sim.rollback(cp)?;
            return Err(e);
        }
        self.outputs();
        Ok(())
    }

    /// The simulation is restored into the one `fresh` loaded from this instance's resources
    /// (device, MJCF hash, timestep, state size and MuJoCo time checked, see `mj::Sim::restore`;
    /// the gyro clock against the instance time, see `gyro::Gyro::check_restored`); the outputs
    /// must be the simulation's own.
    fn accept_state(&mut self, fresh: &Self, info: &StateInfo) -> Result<(), String> {
        self.resources = fresh.resources.clone();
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
        Ok(())
    }
}

const OUTPUTS: [&str; 9] = ["theta_x", "theta_y", "omega_x", "omega_y", "z", "v_z", "gyro_x", "gyro_y", "gyro_z"];
