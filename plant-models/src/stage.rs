//! The 6-DOF piezoelectric micro-stage carrying the MEMS IMU (case A, SPEC §4.1, §4.4): a plate
//! on three slide and three hinge joints (each with the stiffness and damping of one mode) in
//! MuJoCo, driven by four PZT legs whose forces MuJoCo does not have:
//!
//! - legs at (±a, 0) take `±u_tilt_y` (torque about Y), legs at (0, ±a) take `±u_tilt_x`
//!   (torque about X), all four take `u_z` (vertical force); each leg pushes `g·u` \[N\];
//! - the Y pair is misaligned by ψ about Z (the off-axis coupling: a torque `2ag·sin ψ·u_tilt_y`
//!   about X) and its gains differ by ±δ (a vertical force `2gδ·u_tilt_y`);
//! - the stage's active off-axis compensation (option) adds `−(1 − r)·sin ψ·u_tilt_y` to the X
//!   pair, leaving the fraction r of the coupling.
//!
//! Generalized forces: `τ_ry = 2ag·cos ψ·u_y`, `τ_rx = 2ag·(u_x + sin ψ·u_y·(r or 1))`,
//! `F_z = g·(4u_z + 2δ·u_y)`, from the legs' voltages: the held commands, or a drive amplifier's
//! output evaluated at the start of each substep ([`Stage::advance_with`]). The IMU is a body
//! with a site and a MuJoCo `gyro` sensor; its reading goes through the error model of
//! [`crate::gyro`].
use std::path::Path;

use serde::{Deserialize, Serialize};

use mems_core::device::Device;

use crate::gyro::{Gyro, GyroParams};
use crate::mj::{substeps, Sim, SimState};
use crate::rigid::RigidBody;
use crate::scanner::check_resolution;

/// Joint names in MJCF order and their role.
pub const JOINTS: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageDevice {
    qadr: [usize; 6],
    dadr: [usize; 6],
    gyro_adr: usize,
    /// The site the gyro sensor is on.
    gyro_site: usize,
    /// Leg force per volt \[N/V\], lever arm \[m\], misalignment ψ \[rad\], gain mismatch δ,
    /// compensation residual r.
    pub gain: f64,
    pub arm: f64,
    pub misalignment: f64,
    pub mismatch: f64,
    pub residual: f64,
    /// Diagonal inertia [kg or kg·m²], stiffness and damping per joint.
    pub inertia: [f64; 6],
    pub stiffness: [f64; 6],
    pub damping: [f64; 6],
    /// Stiffness added to the MJCF's by [`StageConfig::stiffness_scale`], applied as a force.
    pub extra_stiffness: [f64; 6],
}

impl StageDevice {
    /// The device `device` of the MJCF's design: each joint's stiffness and damping, the inertia
    /// and the PZT constants drawn from the design's tolerances (`mems_core::device`).
    fn read(sim: &mut Sim, device: &Device) -> Result<Self, String> {
        if sim.model().nv != 6 {
            return Err(format!("the stage MJCF has six degrees of freedom, this one has {}", sim.model().nv));
        }
        if !device.is_nominal() {
            for name in JOINTS {
                let (j, d) = (sim.joint_id(name)?, sim.joint(name)?.1);
                let (k, b) = sim.spring(j, d);
                sim.set_spring(
                    j,
                    d,
                    device.value(&format!("stiffness.{name}"), k),
                    device.value(&format!("damping.{name}"), b),
                )?;
            }
            sim.scale_inertia(device.value("inertia", 1.0))?;
        }
        let mut qadr = [0; 6];
        let mut dadr = [0; 6];
        let mut stiffness = [0.0; 6];
        let mut damping = [0.0; 6];
        for (i, name) in JOINTS.iter().enumerate() {
            let (q, d) = sim.joint(name)?;
            qadr[i] = q;
            dadr[i] = d;
            let (k, b) = sim.spring(sim.joint_id(name)?, d);
            stiffness[i] = k;
            damping[i] = b;
        }
        let diag = sim.inertia_diag()?;
        let inertia = dadr.map(|d| diag[d]);
        let gyro_adr = sim.sensor("imu_gyro", 3)?;
        let dev = StageDevice {
            qadr,
            dadr,
            gyro_adr,
            gyro_site: sim.sensor_object("imu_gyro")?,
            inertia,
            stiffness,
            damping,
            extra_stiffness: [0.0; 6],
            gain: device.value("pzt_gain", sim.scalar("pzt_gain")?),
            arm: sim.scalar("pzt_arm")?,
            misalignment: device.value("pzt_misalignment", sim.scalar("pzt_misalignment")?),
            mismatch: device.value("pzt_gain_mismatch", sim.scalar("pzt_gain_mismatch")?),
            residual: sim.scalar("compensation_residual")?,
        };
        if !(dev.gain.is_finite()
            && dev.arm > 0.0
            && dev.misalignment.is_finite()
            && dev.mismatch.is_finite()
            && (0.0..=1.0).contains(&dev.residual))
        {
            return Err(format!("stage drive constants out of range: {dev:?}"));
        }
        Ok(dev)
    }

    /// Natural frequencies [rad/s] and damping ratios of the six joint modes (with the
    /// stiffness scale applied).
    pub fn modes(&self) -> [(f64, f64); 6] {
        [0, 1, 2, 3, 4, 5].map(|i| {
            let (m, k, b) = (self.inertia[i], self.stiffness[i] + self.extra_stiffness[i], self.damping[i]);
            ((k / m).sqrt(), b / (2.0 * (k * m).sqrt()))
        })
    }

    /// Tilt gain b_c [rad/s²/V] of the main (Y) axis.
    pub fn b_c(&self) -> f64 {
        2.0 * self.arm * self.gain * self.misalignment.cos() / self.inertia[4]
    }

    /// Generalized forces on (x, y, z, rx, ry, rz) of the drive voltages (u_tilt_x, u_tilt_y, u_z).
    pub fn forces(&self, u: [f64; 3], compensation: bool) -> [f64; 6] {
        let (ux, uy, uz) = (u[0], u[1], u[2]);
        let left = if compensation { self.residual } else { 1.0 };
        let two_ag = 2.0 * self.arm * self.gain;
        [
            0.0,
            0.0,
            self.gain * (4.0 * uz + 2.0 * self.mismatch * uy),
            two_ag * (ux + self.misalignment.sin() * uy * left),
            two_ag * self.misalignment.cos() * uy,
            0.0,
        ]
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageConfig {
    pub timestep: Option<f64>,
    pub compensation: bool,
    /// Scale of every joint's stiffness (a flexure-stiffness variation of this device from the
    /// MJCF's nominal one; 1 = nominal). Applied as the extra spring force −(s − 1)·k·q.
    pub stiffness_scale: f64,
    pub gyro: GyroParams,
    pub seed: u64,
    /// The fabricated device (`mems_core::device`): 0 the MJCF's design.
    pub device_seed: i32,
}

#[derive(Clone, Debug)]
pub struct Stage {
    sim: Sim,
    pub dev: StageDevice,
    pub cfg: StageConfig,
    pub gyro: Gyro,
    started: bool,
    /// The integration state at the last checkpoint.
    kept: Vec<f64>,
    /// The plant takes MuJoCo's RK4 steps itself ([`Stage::advance_own`]).
    own: bool,
    /// The rigid body's equations in closed form, when they are MuJoCo's
    /// ([`RigidBody::from_mujoco`]): the stages evaluated without MuJoCo ([`Stage::advance_rigid`]).
    rigid: Option<RigidBody>,
}

pub struct Checkpoint {
    gyro: Gyro,
    started: bool,
}

/// What an FMU state holds of a stage: the MuJoCo state, the gyro's sampling state and whether
/// the first step has anchored the gyro clock. Device and settings follow from the MJCF and the
/// parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageState {
    pub sim: SimState,
    pub gyro: Gyro,
    pub started: bool,
}

impl Stage {
    pub fn load(dir: &Path, cfg: StageConfig, t0: f64) -> Result<Self, String> {
        if !(cfg.stiffness_scale > 0.0 && cfg.stiffness_scale.is_finite()) {
            return Err(format!("stiffness_scale {:e} must be positive and finite", cfg.stiffness_scale));
        }
        let mut sim = Sim::load(dir, cfg.timestep)?;
        let device = Device::new(sim.device(), cfg.device_seed)?;
        let mut dev = StageDevice::read(&mut sim, &device)?;
        dev.extra_stiffness = dev.stiffness.map(|k| (cfg.stiffness_scale - 1.0) * k);
        let wmax = dev.modes().iter().map(|m| m.0).fold(0.0, f64::max);
        check_resolution(sim.timestep(), wmax, "the stiffest stage mode", sim.is_euler())?;
        let w0 = [0, 1, 2].map(|i| sim.sensordata(dev.gyro_adr + i));
        let gyro = Gyro::new(cfg.gyro, cfg.seed, t0, w0)?;
        let own = !sim.is_euler() && sim.is_unconstrained_chain();
        let rigid = if own { RigidBody::from_mujoco(&mut sim, &JOINTS, "imu_gyro")? } else { None };
        Ok(Stage { sim, dev, cfg, gyro, started: false, kept: Vec::new(), own, rigid })
    }

    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// Whether the plant takes MuJoCo's RK4 steps itself (\[`Stage::advance_own`\],
    /// \[`Stage::advance_rigid`\]) or each is an `mj_step` with the forcing from the passive-force
    /// callback.
    pub fn steps_itself(&self) -> bool {
        self.own
    }

    /// Whether the stages are evaluated from the rigid body's closed form (\[`Stage::advance_rigid`\]).
    pub fn closed_form(&self) -> bool {
        self.rigid.is_some()
    }

    /// Makes every step an `mj_step` (the path the plant's own steps replace; for the tests
    /// comparing the two and the benchmarks).
    pub fn use_mj_step(&mut self) {
        self.own = false;
        self.rigid = None;
    }

    /// Evaluates every stage with MuJoCo's functions (\[`Stage::advance_own`\]) instead of the
    /// closed form (for the tests comparing the two).
    pub fn use_mujoco_dynamics(&mut self) {
        self.rigid = None;
    }

    /// Joint position / velocity by index into [`JOINTS`].
    pub fn q(&self, i: usize) -> f64 {
        self.sim.qpos(self.dev.qadr[i])
    }
    pub fn v(&self, i: usize) -> f64 {
        self.sim.qvel(self.dev.dadr[i])
    }
    pub fn timestep(&self) -> f64 {
        self.sim.timestep()
    }
    /// The true body rate at the IMU site (what MuJoCo's gyro sensor reads) of the current
    /// state ([`Sim::site_rate`]).
    pub fn true_rate(&mut self) -> Result<[f64; 3], String> {
        self.sim.site_rate(self.dev.gyro_site)
    }

    /// What a failed step restores; the integration state goes into a buffer reused from step
    /// to step (nothing is allocated).
    pub fn checkpoint(&mut self) -> Checkpoint {
        self.sim.state_into(&mut self.kept);
        Checkpoint { gyro: self.gyro.clone(), started: self.started }
    }

    pub fn rollback(&mut self, c: Checkpoint) -> Result<(), String> {
        self.gyro = c.gyro;
        self.started = c.started;
        self.sim.set_state(&self.kept)
    }

    /// The part of an FMU state (see [`StageState`]).
    pub fn save(&self) -> StageState {
        StageState { sim: self.sim.save(), gyro: self.gyro.clone(), started: self.started }
    }

    /// Restores a saved state into this stage, freshly loaded from the same device folder with
    /// the same settings: `t` is the FMU time of the state and `since_start` its time since the
    /// start (the MuJoCo time). Before the first step nothing has moved, so the state must be
    /// this fresh stage's own; after it the gyro's clock must agree with `t`
    /// ([`Gyro::check_restored`]). Nothing is changed unless everything holds.
    pub fn restore(&mut self, s: &StageState, t: f64, since_start: f64) -> Result<(), String> {
        if !s.started {
            if s.sim.state != self.sim.state() || s.gyro != self.gyro {
                return Err("the saved stage has not stepped yet but differs from a freshly loaded one".into());
            }
            return Ok(());
        }
        s.gyro.check_restored(&self.gyro, t)?;
        self.sim.restore(&s.sim, since_start, t.abs() + (t - since_start).abs())?;
        self.gyro = s.gyro.clone();
        self.started = true;
        Ok(())
    }

    /// Sets joint positions (by index into [`JOINTS`]) before the first step: an initial
    /// deflection for a ring-down.
    pub fn set_initial(&mut self, q: &[(usize, f64)]) -> Result<(), String> {
        if self.started {
            return Err("the initial state can only be set before the first step".into());
        }
        let q: Vec<(usize, f64)> = q.iter().filter(|(i, _)| *i < 6).map(|&(i, x)| (self.dev.qadr[i], x)).collect();
        self.sim.set_qpos_qvel(&q, &[])
    }

    /// [`Stage::advance_with`] as MuJoCo's RK4 taken by the plant itself: the classical four
    /// stages of `mj_RungeKutta`, each stage's acceleration `M⁻¹·(passive − bias + Q)` from
    /// MuJoCo's own functions at that stage's state ([`Sim::evaluate`]: kinematics, mass matrix
    /// and its factor, velocities, the joints' springs and dampers, the rigid body's bias
    /// forces), `Q` the PZT forces at the stage's time — what `mj_step` computes, without the
    /// parts of `mj_forward` this model has no use for (collision, constraints, actuation,
    /// sensors) and with the first stage's evaluation shared with the previous step's end (the
    /// gyro's rate there). Equal to `mj_step` to rounding (plant-models/tests/convergence.rs);
    /// for models [`Sim::is_unconstrained_chain`] accepts. The data's derived quantities
    /// describe the current state whenever a step starts: `mj_forward` at load and after every
    /// state write, [`Sim::evaluate`] at the end of each step.
    fn advance_own(
        &mut self,
        t0: f64,
        h: f64,
        temperature: f64,
        mut u: impl FnMut(f64) -> [f64; 3],
    ) -> Result<(), String> {
        const N: usize = 6;
        let dt = self.sim.timestep();
        let (n, last) = substeps(h, dt);
        let (qadr, dadr) = (self.dev.qadr, self.dev.dadr);
        let dk = self.dev.extra_stiffness;
        let compensation = self.cfg.compensation;
        let site = self.dev.gyro_site;
        let mut time = self.sim.time();
        let mut q: [f64; N] = std::array::from_fn(|j| self.sim.qpos(qadr[j]));
        let mut v: [f64; N] = std::array::from_fn(|j| self.sim.qvel(dadr[j]));
        // generalized forces in DOF order, accelerations back in joint order
        let mut f = [0.0; N];
        let mut a = [0.0; N];
        for i in 0..n {
            let step = if i + 1 == n { last } else { dt };
            let start = i as f64 * dt;
            let hh = 0.5 * step;
            let mut stage =
                |sim: &mut Sim, s: f64, qs: &[f64; N], vs: &[f64; N], first: bool| -> Result<[f64; N], String> {
                    if !first {
                        let qp: [(usize, f64); N] = std::array::from_fn(|j| (qadr[j], qs[j]));
                        let vp: [(usize, f64); N] = std::array::from_fn(|j| (dadr[j], vs[j]));
                        sim.put_qv(&qp, &vp, time + s);
                        sim.evaluate()?;
                    }
                    let legs = self.dev.forces(u(start + s), compensation);
                    for j in 0..N {
                        f[dadr[j]] = legs[j] - dk[j] * qs[j];
                    }
                    sim.acceleration(&f, &mut a);
                    Ok(std::array::from_fn(|j| a[dadr[j]]))
                };
            let add = |x: &[f64; N], y: &[f64; N], c: f64| -> [f64; N] { std::array::from_fn(|j| x[j] + c * y[j]) };
            let a1 = stage(&mut self.sim, 0.0, &q, &v, true)?;
            let (q2, v2) = (add(&q, &v, hh), add(&v, &a1, hh));
            let a2 = stage(&mut self.sim, hh, &q2, &v2, false)?;
            let (q3, v3) = (add(&q, &v2, hh), add(&v, &a2, hh));
            let a3 = stage(&mut self.sim, hh, &q3, &v3, false)?;
            let (q4, v4) = (add(&q, &v3, step), add(&v, &a3, step));
            let a4 = stage(&mut self.sim, step, &q4, &v4, false)?;
            for j in 0..N {
                q[j] += step / 6.0 * (v[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j]);
                v[j] += step / 6.0 * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j]);
            }
            time += step;
            if !(q.iter().all(|x| x.is_finite()) && v.iter().all(|x| x.is_finite())) {
                return Err(format!("the state is no longer finite at t = {time:e} s"));
            }
            let qp: [(usize, f64); N] = std::array::from_fn(|j| (qadr[j], q[j]));
            let vp: [(usize, f64); N] = std::array::from_fn(|j| (dadr[j], v[j]));
            self.sim.put_qv(&qp, &vp, time);
            // the end state's dynamics: the next step's first stage, and the gyro's rate here
            self.sim.evaluate()?;
            let w = self.sim.site_rate_evaluated(site);
            self.gyro.observe(if i + 1 == n { t0 + h } else { t0 + (i + 1) as f64 * dt }, w, temperature);
        }
        Ok(())
    }

    /// [`Stage::advance_own`] with every stage's acceleration from the rigid body's closed form
    /// ([`RigidBody`], checked against MuJoCo's mass matrix, bias and passive forces and gyro at
    /// load): the same classical RK4, about a tenth of the cost of MuJoCo's functions per stage.
    /// Equal to `mj_step` to 1e-13 of the motion and the gyro (plant-models/tests/convergence.rs).
    /// The end state is written into MuJoCo's data (position, velocity, time) and the gyro's
    /// rate is the closed form's; the data's derived quantities are recomputed when read
    /// (`mj_forward` after every state write, [`Stage::true_rate`]).
    fn advance_rigid(
        &mut self,
        rb: RigidBody,
        t0: f64,
        h: f64,
        temperature: f64,
        mut u: impl FnMut(f64) -> [f64; 3],
    ) -> Result<(), String> {
        const N: usize = 6;
        let dt = self.sim.timestep();
        let (n, last) = substeps(h, dt);
        let dk = self.dev.extra_stiffness;
        let compensation = self.cfg.compensation;
        let dev = &self.dev;
        let mut time = self.sim.time();
        // RigidBody::from_mujoco checked that qpos/qvel 0…5 are the joints in JOINTS order
        let mut q: [f64; N] = std::array::from_fn(|j| self.sim.qpos(j));
        let mut v: [f64; N] = std::array::from_fn(|j| self.sim.qvel(j));
        for i in 0..n {
            let step = if i + 1 == n { last } else { dt };
            let start = i as f64 * dt;
            let hh = 0.5 * step;
            let mut acc = |s: f64, q: &[f64; N], v: &[f64; N]| -> [f64; N] {
                let legs = dev.forces(u(start + s), compensation);
                let f: [f64; N] = std::array::from_fn(|j| legs[j] - dk[j] * q[j]);
                rb.acceleration(q, v, &f)
            };
            let add = |x: &[f64; N], y: &[f64; N], c: f64| -> [f64; N] { std::array::from_fn(|j| x[j] + c * y[j]) };
            let a1 = acc(0.0, &q, &v);
            let (q2, v2) = (add(&q, &v, hh), add(&v, &a1, hh));
            let a2 = acc(hh, &q2, &v2);
            let (q3, v3) = (add(&q, &v2, hh), add(&v, &a2, hh));
            let a3 = acc(hh, &q3, &v3);
            let (q4, v4) = (add(&q, &v3, step), add(&v, &a3, step));
            let a4 = acc(step, &q4, &v4);
            for j in 0..N {
                q[j] += step / 6.0 * (v[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j]);
                v[j] += step / 6.0 * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j]);
            }
            time += step;
            if !(q.iter().all(|x| x.is_finite()) && v.iter().all(|x| x.is_finite())) {
                return Err(format!("the state is no longer finite at t = {time:e} s"));
            }
            let w = rb.rate(&q, &v);
            self.gyro.observe(if i + 1 == n { t0 + h } else { t0 + (i + 1) as f64 * dt }, w, temperature);
        }
        let qp: [(usize, f64); N] = std::array::from_fn(|j| (j, q[j]));
        let vp: [(usize, f64); N] = std::array::from_fn(|j| (j, v[j]));
        self.sim.put_qv(&qp, &vp, time);
        Ok(())
    }

    /// Integrates from `t0` to `t0 + h` with the drive voltages held; the gyro samples on its
    /// clock at `temperature`.
    pub fn advance(&mut self, t0: f64, h: f64, u: [f64; 3], temperature: f64) -> Result<(), String> {
        self.advance_with(t0, h, temperature, |_| u)
    }

    /// Integrates from `t0` to `t0 + h` with the drive voltages `u(s)` (u_tilt_x, u_tilt_y, u_z)
    /// evaluated at the start `s = i·dt` (time since `t0`) of each substep and held over it, like
    /// MuJoCo's own forces: a drive amplifier's lagged output changes within the step.
    /// [`Stage::advance`] is this with `|_| u`: the same forces at every substep, bit for bit the
    /// ones it computed once per step before.
    pub fn advance_with(
        &mut self,
        t0: f64,
        h: f64,
        temperature: f64,
        mut u: impl FnMut(f64) -> [f64; 3],
    ) -> Result<(), String> {
        if !self.started {
            let w = self.true_rate()?;
            self.gyro.anchor(t0, w);
            self.started = true;
        }
        if let Some(rb) = self.rigid {
            return self.advance_rigid(rb, t0, h, temperature, u);
        }
        if self.own {
            return self.advance_own(t0, h, temperature, u);
        }
        let dt = self.sim.timestep();
        let (n, last) = substeps(h, dt);
        let warnings = self.sim.warning_count();
        let dadr = self.dev.dadr;
        let qadr = self.dev.qadr;
        let dk = self.dev.extra_stiffness;
        let gadr = self.dev.gyro_adr;
        let compensation = self.cfg.compensation;
        for i in 0..n {
            let step = if i + 1 == n { last } else { dt };
            let t = t0 + i as f64 * dt;
            let start = i as f64 * dt;
            let dev = &self.dev;
            self.sim.step(step, |s, q, _v, out| {
                let f = dev.forces(u(start + s), compensation);
                for (j, &a) in dadr.iter().enumerate() {
                    out[a] = f[j] - dk[j] * q[qadr[j]];
                }
            })?;
            if i > 0 {
                // the rate at t (the sensors of the state at the step's start)
                let w = [0, 1, 2].map(|k| self.sim.sensordata(gadr + k));
                self.gyro.observe(t, w, temperature);
            }
        }
        // the rate at the end of the step (the kinematics only: the next step's mj_forward does
        // the rest)
        let w = self.true_rate()?;
        self.gyro.observe(t0 + h, w, temperature);
        if self.sim.warning_count() != warnings {
            return Err(format!("MuJoCo flagged a numerical problem (bad qpos/qvel/qacc) before t = {:e} s", t0 + h));
        }
        if !(0..6).all(|i| self.q(i).is_finite() && self.v(i).is_finite()) {
            return Err(format!("the state is no longer finite at t = {:e} s", t0 + h));
        }
        Ok(())
    }
}
