//! The electrostatic micro-scanner (cases B and C, SPEC §5.1, §6.1): a mirror on a torsion
//! hinge in MuJoCo (`J θ̈ + b θ̇ + k θ = τ`), driven by the comb torque MuJoCo does not have,
//!
//! `τ = ½·C_dr'(θ)·(V² + V_c²/2) + ½·C_s'(θ)·V_bias² + τ_th`,
//!
//! with `V` the drive voltage, `V_c` the amplitude of a high-frequency carrier on the same
//! electrodes (case C's AMDM, 500 kHz: only its mean square acts on the mirror), `C_s` the
//! separate sensing comb biased at `V_bias` (case B only) and `τ_th` the thermal (Brownian)
//! torque of the hinge damping, white with two-sided density `2·k_B·T·b` (per step of length
//! `Δt` a Gaussian of variance `2·k_B·T·b/Δt`). J, k, b are the MJCF's inertia, joint
//! stiffness and damping; the profiles are its `<custom><numeric>` fields.
use std::path::Path;

use mems_core::noise::Rng;
use serde::{Deserialize, Serialize};

use crate::mj::{substeps, Sim, SimState};
use crate::profile::{self, GaussianSum};
use mems_core::device::Device;

/// Boltzmann constant [J/K].
pub const K_B: f64 = 1.380649e-23;

/// What the MJCF of a scanner defines besides the mechanics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerDevice {
    pub drive: GaussianSum,
    /// The separate sensing comb (case B); `None` when drive and sense share electrodes.
    pub sense: Option<GaussianSum>,
    qadr: usize,
    dadr: usize,
    /// J [kg·m²], k [N·m/rad], b [N·m·s] as MuJoCo has them.
    pub inertia: f64,
    pub stiffness: f64,
    pub damping: f64,
}

impl ScannerDevice {
    /// The profile `p` (`drive` or `sense`) of the MJCF as the device `dev` has it: every
    /// amplitude, width and centre, and the base, drawn from the design's tolerances
    /// (`mems_core::device`); the sensing comb's asymmetry adds a shoulder term.
    /// The profile `p` (`drive` or `sense`) of the MJCF as the device `dev` has it
    /// ([`Device::gaussian_sum`]: amplitudes, widths, centres, base and asymmetry drawn from the
    /// design's tolerances).
    fn profile(sim: &Sim, p: &str, dev: &Device) -> Result<GaussianSum, String> {
        let center = sim.numeric(&format!("{p}_center")).ok();
        let design = profile::from_mjcf(
            p,
            sim.scalar(&format!("{p}_Cb"))?,
            &sim.numeric(&format!("{p}_C"))?,
            &sim.numeric(&format!("{p}_width"))?,
            center.as_deref(),
        )?;
        if dev.is_nominal() {
            return Ok(design);
        }
        dev.gaussian_sum(p, design.terms(), design.cb())
    }

    fn read(sim: &mut Sim, dev: &Device) -> Result<Self, String> {
        let (qadr, dadr) = sim.joint("tilt")?;
        if sim.model().nv != 1 {
            return Err(format!(
                "a scanner MJCF has one degree of freedom (the hinge \"tilt\"), this one has {}",
                sim.model().nv
            ));
        }
        let drive = Self::profile(sim, "drive", dev)?;
        let sense = if sim.numeric("sense_C").is_ok() { Some(Self::profile(sim, "sense", dev)?) } else { None };
        let joint = sim.joint_id("tilt")?;
        if !dev.is_nominal() {
            let (k, b) = sim.spring(joint, dadr);
            sim.set_spring(joint, dadr, dev.value("stiffness", k), dev.value("damping", b))?;
            sim.scale_inertia(dev.value("inertia", 1.0))?;
        }
        let (stiffness, damping) = sim.spring(joint, dadr);
        let inertia = sim.inertia_diag()?[dadr];
        Ok(ScannerDevice { drive, sense, qadr, dadr, inertia, stiffness, damping })
    }

    /// Natural frequency [rad/s] and damping ratio of the mechanics alone.
    pub fn modal(&self) -> (f64, f64) {
        let wn = (self.stiffness / self.inertia).sqrt();
        (wn, self.damping / (2.0 * (self.stiffness * self.inertia).sqrt()))
    }
}

/// Settings of a run that are not part of the device.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerConfig {
    /// MuJoCo timestep \[s\]; `None`: the MJCF's.
    pub timestep: Option<f64>,
    pub theta_start: f64,
    pub omega_start: f64,
    /// DC bias of the separate sensing comb \[V\] (ignored without one).
    pub v_bias: f64,
    /// Amplitude of a carrier far above the mechanics on the drive electrodes \[V\].
    pub v_carrier: f64,
    /// Temperature of the thermal torque noise \[K\]; 0 switches it off.
    pub t_noise: f64,
    pub seed: u64,
    /// The fabricated device (`mems_core::device`): 0 the MJCF's design.
    pub device_seed: i32,
}

/// A scanner simulation: MuJoCo state, device, settings and the noise generator.
#[derive(Clone, Debug)]
pub struct Scanner {
    sim: Sim,
    pub dev: ScannerDevice,
    pub cfg: ScannerConfig,
    rng: Rng,
    /// `(J, k, b)` when MuJoCo reports the mechanism as a linear oscillator and integrates it
    /// with RK4: the plant then takes MuJoCo's RK4 steps itself ([`Scanner::advance_with`]).
    oscillator: Option<(f64, f64, f64)>,
    /// The integration state at the last checkpoint.
    kept: Vec<f64>,
}

/// What an FMU state holds of a scanner: the MuJoCo state and the noise generator. Device and
/// settings follow from the MJCF and the parameters, so they are not part of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerState {
    pub sim: SimState,
    pub rng: Rng,
}

/// What a failed call restores (a refused step changes nothing), with the integration state
/// kept in the scanner ([`Scanner::checkpoint`]).
pub struct Checkpoint {
    rng: Rng,
}

impl Scanner {
    /// Loads `<dir>/scene.xml` and sets the initial state.
    pub fn load(dir: &Path, cfg: ScannerConfig) -> Result<Self, String> {
        let mut sim = Sim::load(dir, cfg.timestep)?;
        let device = Device::new(sim.device(), cfg.device_seed)?;
        let dev = ScannerDevice::read(&mut sim, &device)?;
        let (wn, _) = dev.modal();
        check_resolution(sim.timestep(), wn, "the torsion mode", sim.is_euler())?;
        for (name, x) in [
            ("theta_start", cfg.theta_start),
            ("omega_start", cfg.omega_start),
            ("V_bias", cfg.v_bias),
            ("V_carrier", cfg.v_carrier),
            ("T_noise", cfg.t_noise),
        ] {
            if !x.is_finite() {
                return Err(format!("{name} = {x} is not finite"));
            }
        }
        if cfg.t_noise < 0.0 {
            return Err(format!("T_noise = {} K must not be negative", cfg.t_noise));
        }
        let oscillator = if sim.is_euler() { None } else { sim.linear_oscillator(0.3, 1e3)? };
        sim.set_qpos_qvel(&[(dev.qadr, cfg.theta_start)], &[(dev.dadr, cfg.omega_start)])?;
        Ok(Scanner { sim, dev, cfg, rng: Rng::new(cfg.seed), oscillator, kept: Vec::new() })
    }

    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// Whether the steps are MuJoCo's RK4 taken by the plant for a linear oscillator (`true`),
    /// or `mj_step` with the forcing from the passive-force callback.
    pub fn steps_itself(&self) -> bool {
        self.oscillator.is_some()
    }

    /// Makes every step an `mj_step` (the path the plant's own RK4 replaces; for the tests
    /// comparing the two).
    pub fn use_mj_step(&mut self) {
        self.oscillator = None;
    }

    pub fn theta(&self) -> f64 {
        self.sim.qpos(self.dev.qadr)
    }
    pub fn omega(&self) -> f64 {
        self.sim.qvel(self.dev.dadr)
    }
    pub fn timestep(&self) -> f64 {
        self.sim.timestep()
    }

    /// Electrostatic torque [N·m] at angle `theta` and drive voltage `v` (no thermal noise).
    pub fn torque(&self, theta: f64, v: f64) -> f64 {
        let v2 = v * v + 0.5 * self.cfg.v_carrier * self.cfg.v_carrier;
        let mut t = 0.5 * self.dev.drive.slope(theta) * v2;
        if let Some(s) = &self.dev.sense {
            t += 0.5 * s.slope(theta) * self.cfg.v_bias * self.cfg.v_bias;
        }
        t
    }

    /// Drive capacitance \[F\] at the current angle.
    pub fn c_drive(&self) -> f64 {
        self.dev.drive.capacitance(self.theta())
    }

    /// What a failed step restores. The plant's own RK4 writes MuJoCo's state only when a step
    /// has succeeded, so then only the noise generator is kept; otherwise the integration state
    /// too, into a buffer reused from step to step (nothing is allocated).
    pub fn checkpoint(&mut self) -> Checkpoint {
        if self.oscillator.is_none() {
            self.sim.state_into(&mut self.kept);
        }
        Checkpoint { rng: self.rng.clone() }
    }

    /// The part of an FMU state (see [`ScannerState`]).
    pub fn save(&self) -> ScannerState {
        ScannerState { sim: self.sim.save(), rng: self.rng.clone() }
    }

    /// Restores a saved state into this scanner (loaded from the same device folder with the
    /// same settings): `t` is the FMU time of the state, `since_start` its time since the start
    /// (the MuJoCo time). See [`Sim::restore`].
    pub fn restore(&mut self, s: &ScannerState, t: f64, since_start: f64) -> Result<(), String> {
        self.sim.restore(&s.sim, since_start, t.abs() + (t - since_start).abs())?;
        self.rng = s.rng.clone();
        Ok(())
    }

    pub fn rollback(&mut self, c: Checkpoint) -> Result<(), String> {
        self.rng = c.rng;
        if self.oscillator.is_none() {
            self.sim.set_state(&self.kept)?;
        }
        Ok(())
    }

    /// Integrates from `t0` to `t0 + h` with the drive `v(t)`: with Euler evaluated at the start
    /// of each substep and held over it (like MuJoCo's own forces), with RK4 at each of the
    /// integrator's evaluations (its state and time). The thermal torque is one sample per
    /// substep, held over it.
    pub fn advance_with(&mut self, t0: f64, h: f64, mut v: impl FnMut(f64) -> f64) -> Result<(), String> {
        if let Some(c) = self.oscillator {
            return self.advance_rk4(c, t0, h, v);
        }
        let dt = self.sim.timestep();
        let (n, last) = substeps(h, dt);
        let warnings = self.sim.warning_count();
        for i in 0..n {
            let step = if i + 1 == n { last } else { dt };
            let start = t0 + i as f64 * dt;
            let noise_sigma = if self.cfg.t_noise > 0.0 {
                (2.0 * K_B * self.cfg.t_noise * self.dev.damping / step).sqrt()
            } else {
                0.0
            };
            let noise = self.rng.gaussian(noise_sigma);
            let dev = &self.dev;
            let cfg = self.cfg;
            self.sim.step(step, |s, q, _v, out| {
                let volts = v(start + s);
                let theta = q[dev.qadr];
                let v2 = volts * volts + 0.5 * cfg.v_carrier * cfg.v_carrier;
                let mut tau = 0.5 * dev.drive.slope(theta) * v2;
                if let Some(s) = &dev.sense {
                    tau += 0.5 * s.slope(theta) * cfg.v_bias * cfg.v_bias;
                }
                out[dev.dadr] = tau + noise;
            })?;
        }
        if self.sim.warning_count() != warnings {
            return Err(format!("MuJoCo flagged a numerical problem (bad qpos/qvel/qacc) before t = {:e} s", t0 + h));
        }
        if !(self.theta().is_finite() && self.omega().is_finite()) {
            return Err(format!("the state is no longer finite at t = {:e} s", t0 + h));
        }
        Ok(())
    }

    /// [`Scanner::advance_with`] for a mechanism MuJoCo reports as the linear oscillator
    /// `J θ̈ + b θ̇ + k θ = τ` ([`Sim::linear_oscillator`], checked at load against MuJoCo's own
    /// mass matrix, bias and passive forces): the same classical RK4 that `mj_step` would take
    /// (MuJoCo's `mj_RungeKutta`, the forcing at each stage's state and time, the thermal
    /// sample held over the step), without the cost of four `mj_forward` passes through the
    /// engine's whole pipeline for one degree of freedom. The result is written into MuJoCo's
    /// integration state (position, velocity, time), so saving, restoring and every reader see
    /// MuJoCo's data; it agrees with `mj_step` to rounding (plant-models/tests/convergence.rs).
    fn advance_rk4(
        &mut self,
        (j, k, b): (f64, f64, f64),
        t0: f64,
        h: f64,
        mut v: impl FnMut(f64) -> f64,
    ) -> Result<(), String> {
        let dt = self.sim.timestep();
        let (n, last) = substeps(h, dt);
        let dev = &self.dev;
        let cfg = self.cfg;
        let vc2 = 0.5 * cfg.v_carrier * cfg.v_carrier;
        let sense = dev.sense.as_ref().map(|s| (s, 0.5 * cfg.v_bias * cfg.v_bias));
        let inv_j = 1.0 / j;
        let mut time = self.sim.time();
        let (mut q, mut w) = (self.theta(), self.omega());
        for i in 0..n {
            let step = if i + 1 == n { last } else { dt };
            let start = t0 + i as f64 * dt;
            let noise_sigma =
                if cfg.t_noise > 0.0 { (2.0 * K_B * cfg.t_noise * dev.damping / step).sqrt() } else { 0.0 };
            let noise = self.rng.gaussian(noise_sigma);
            let mut acc = |s: f64, q: f64, w: f64| {
                let volts = v(start + s);
                let mut tau = 0.5 * dev.drive.slope(q) * (volts * volts + vc2);
                if let Some((c, half_vb2)) = sense {
                    tau += c.slope(q) * half_vb2;
                }
                (tau + noise - k * q - b * w) * inv_j
            };
            let hh = 0.5 * step;
            let a1 = acc(0.0, q, w);
            let (q2, w2) = (q + hh * w, w + hh * a1);
            let a2 = acc(hh, q2, w2);
            let (q3, w3) = (q + hh * w2, w + hh * a2);
            let a3 = acc(hh, q3, w3);
            let (q4, w4) = (q + step * w3, w + step * a3);
            let a4 = acc(step, q4, w4);
            q += step / 6.0 * (w + 2.0 * w2 + 2.0 * w3 + w4);
            w += step / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            time += step;
        }
        if !(q.is_finite() && w.is_finite()) {
            return Err(format!("the state is no longer finite at t = {:e} s", t0 + h));
        }
        self.sim.put_state(dev.qadr, q, dev.dadr, w, time);
        Ok(())
    }

    /// Integrates from `t0` to `t0 + h` with `v(t) = v0 + dv·(t − t0)` (first-order hold).
    pub fn advance(&mut self, t0: f64, h: f64, v0: f64, dv: f64) -> Result<(), String> {
        self.advance_with(t0, h, |t| v0 + dv * (t - t0))
    }
}

/// The substep must resolve the fastest mode. Semi-implicit Euler (`euler`): `ω·Δt ≤ 0.05`
/// keeps its frequency error below 1e-4 and the method far from its stability limit
/// `ω·Δt = 2`. RK4: `ω·Δt ≤ 0.2` (its frequency error `(ω·Δt)⁴/120` is then 1.3e-5, its
/// numerical damping `(ω·Δt)⁶/144` per step far below the devices' own; the stability limit is
/// 2.8); the MJCF timesteps themselves are chosen finer by the convergence test
/// (plant-models/tests/convergence.rs). It must not be absurdly fine either: `ω·Δt ≥ 1e-5` (at
/// most 6.3e5 substeps per period of the mode) bounds the work of a communication step by its
/// length and the model's own rate, whatever a `timestep` parameter asks for.
pub fn check_resolution(dt: f64, w: f64, what: &str, euler: bool) -> Result<(), String> {
    let most = if euler { 0.05 } else { 0.2 };
    if w * dt > most {
        return Err(format!(
            "timestep {dt:e} s does not resolve {what} ({:.1} Hz) with the {} integrator: omega*timestep = {:.3} > {most}; use at most {:e} s",
            w / (2.0 * std::f64::consts::PI),
            if euler { "Euler" } else { "RK4" },
            w * dt,
            most / w
        ));
    }
    if (w * dt).is_nan() || w * dt < 1e-5 {
        return Err(format!(
            "timestep {dt:e} s is finer than {what} ({:.1} Hz) needs: omega*timestep = {:e} < 1e-5; use at least {:e} s",
            w / (2.0 * std::f64::consts::PI), w * dt, 1e-5 / w
        ));
    }
    Ok(())
}
