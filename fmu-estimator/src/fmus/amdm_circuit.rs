//! `AmdmCircuit` — the case C sensing circuit (SPEC §3.3, §6.2; dissertation §5.3.3, Fig. 5.2).
//!
//! The same comb electrodes drive and sense: a carrier `V_c0·sin(2π f_c t)` is summed onto the
//! drive, the chain TIA → high-pass → square-law detector → low-pass recovers
//! `y_cap ≈ a_cir·C_s(θ) + b_cir`. Inside each communication step the chain is integrated at
//! `f_internal` on an absolute grid, with the inputs extrapolated as
//! `θ(t) = θ_k + ω_k·(t − t_k)`, `v_drive(t) = v_k + dv_k·(t − t_k)` (see `sensing::amdm` for the
//! equations and the component values). `y_cap` also carries white Gaussian noise of
//! `noise_sigma`, one seeded sample per communication step (the ADC's noise).
//!
//! `device_seed` (SPEC §3.9): 0 the parameters as given; any other value draws the electrodes
//! of one fabricated device from `mems_core::device::SCANNER_CH5` (mjcf/scanner_ch5/README.md:
//! each term's amplitude, width and centre, Cb — the same numbers as MicroScannerPlant's drive
//! electrodes of that seed — and the parasitic C_p).
//!
//! Capacitance profile (the truth the plant's electrodes have):
//! - `profile = 1`: `C_s = C0·exp(−(θ/θ0)²) + C1·exp(−(θ/θ1)²) + Cb` (Table 5.2's Gaussian with
//!   `C1 = 0`; a second, narrower component is what makes the ch. 5 plant self-excite, SPEC §6.1);
//! - `profile = 2`: `C_s = a_s·θ² + b_s` (the quadratic of Eq. 85, for the circuit analysis).
use serde::{Deserialize, Serialize};

use crate::sensing::amdm::{AmdmChain, AmdmParams, Nodes};
use crate::sensing::recorder::Recorder;
use fmu_export::vars::{
    boolean, int_output, int_param, real_input, real_output, real_param, Causality, Var, Variability,
};
use fmu_export::{Context, DefaultExperiment, Model, StateInfo};
use mems_core::device::Device;
use mems_core::noise::Rng;
use mems_core::profile::{CapacitanceProfile, GaussianSum, GaussianTerm};

/// The capacitance profile's parameters as the variables hold them (the math is
/// [`CapacitanceProfile`]'s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProfileParams {
    pub kind: i32,
    pub c0: f64,
    pub theta0: f64,
    pub c1: f64,
    pub theta1: f64,
    pub cb: f64,
    pub a_s: f64,
    pub b_s: f64,
}

impl ProfileParams {
    /// `profile = 2`: the quadratic a_s·θ² + b_s; otherwise the two centred Gaussians C0, θ0 and
    /// C1, θ1 over Cb (the second is skipped while C1 = 0).
    pub fn profile(&self) -> Result<CapacitanceProfile, String> {
        self.device_profile(&Device::new("scanner_ch5", 0)?)
    }

    /// The profile of the fabricated device `dev` of the scanner_ch5 design
    /// ([`Device::gaussian_sum`], the drawing MicroScannerPlant's electrodes take): C1, θ1 are its
    /// MJCF term 0 (`drive_C[0]`, the narrow finger-tip term), C0, θ0 its term 1 (the broad
    /// overlap term), as scanner_ch5.xml orders them. The quadratic has no tolerances.
    pub fn device_profile(&self, dev: &Device) -> Result<CapacitanceProfile, String> {
        if self.kind != 2 && !dev.is_nominal() {
            let term = |amplitude, width| GaussianTerm { amplitude, center: 0.0, width };
            return dev
                .gaussian_sum("drive", &[term(self.c1, self.theta1), term(self.c0, self.theta0)], self.cb)
                .map(CapacitanceProfile::Sum);
        }
        if self.kind == 2 {
            return Ok(CapacitanceProfile::Quadratic { a_s: self.a_s, b_s: self.b_s });
        }
        let term = |amplitude, width| GaussianTerm { amplitude, center: 0.0, width };
        GaussianSum::new(self.cb, &[term(self.c0, self.theta0), term(self.c1, self.theta1)])
            .map(CapacitanceProfile::Sum)
            .map_err(|e| format!("capacitance profile: {e}"))
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AmdmCircuit {
    theta: f64,
    omega: f64,
    v_drive: f64,
    dv_drive: f64,
    p: AmdmParams,
    profile: ProfileParams,
    /// `profile.profile()`, built at initialisation (not part of a state: an accepted state takes
    /// it from the instance initialised with the state's parameters)
    #[serde(skip)]
    capacitance: Option<CapacitanceProfile>,
    noise_sigma: f64,
    noise_corner: f64,
    adc_bits: i32,
    adc_range: f64,
    seed: i32,
    device_seed: i32,
    chain: Option<AmdmChain>,
    nodes: Nodes,
    noise: f64,
    rng: Rng,
    /// the 1/f noise and the DAQ converter; `y_cap` is what it recorded of `nodes.y + noise`
    recorder: Recorder,
    y_cap: f64,
}

fn vars() -> Vec<Var<AmdmCircuit>> {
    type M = AmdmCircuit;
    let d = AmdmParams::default();
    vec![
        real_input("theta", 0.0, "rad", "mirror tilt angle", |m: &M| m.theta, |m, x| m.theta = x),
        real_input("omega", 0.0, "rad/s", "mirror angular velocity (extrapolates theta inside a step)", |m: &M| m.omega, |m, x| m.omega = x),
        real_input("v_drive", 0.0, "V", "drive voltage without the carrier", |m: &M| m.v_drive, |m, x| m.v_drive = x),
        real_input("dv_drive", 0.0, "V/s", "rate of the drive voltage (extrapolates v_drive inside a step)", |m: &M| m.dv_drive, |m, x| m.dv_drive = x),
        real_param("V_c0", d.v_c0, "V", "carrier amplitude (Table 5.1: 6 V)", |m: &M| m.p.v_c0, |m, x| m.p.v_c0 = x),
        real_param("f_c", d.f_c, "Hz", "carrier frequency (Table 5.1)", |m: &M| m.p.f_c, |m, x| m.p.f_c = x).bounds(Some(0.0), None),
        real_param("R_f", d.r_f, "Ohm", "TIA feedback resistance", |m: &M| m.p.r_f, |m, x| m.p.r_f = x),
        real_param("C_p", d.c_p, "F", "parasitic capacitance in parallel with C_s (pads, wiring)", |m: &M| m.p.c_p, |m, x| m.p.c_p = x),
        int_param("profile", 1, Some(1), Some(2), "capacitance profile: 1 sum of two Gaussians + Cb, 2 quadratic a_s*theta^2 + b_s (Eq. 85)", |m: &M| m.profile.kind, |m, x| m.profile.kind = x),
        real_param("C0", 5.71e-12, "F", "main Gaussian amplitude (Table 5.2)", |m: &M| m.profile.c0, |m, x| m.profile.c0 = x),
        real_param("theta0", 0.2, "rad", "main Gaussian width (Table 5.2)", |m: &M| m.profile.theta0, |m, x| m.profile.theta0 = x).bounds(Some(1e-9), None),
        real_param("C1", 0.0, "F", "second (narrow) Gaussian amplitude of a truth profile (SPEC 6.1); 0 for Table 5.2", |m: &M| m.profile.c1, |m, x| m.profile.c1 = x),
        real_param("theta1", 0.03, "rad", "second Gaussian width", |m: &M| m.profile.theta1, |m, x| m.profile.theta1 = x).bounds(Some(1e-9), None),
        real_param("Cb", 9.79e-12, "F", "capacitance bias (Table 5.2)", |m: &M| m.profile.cb, |m, x| m.profile.cb = x),
        real_param("a_s", -1.5e-9, "F/rad2", "quadratic profile curvature (profile 2)", |m: &M| m.profile.a_s, |m, x| m.profile.a_s = x),
        real_param("b_s", 15.5e-12, "F", "quadratic profile offset (profile 2)", |m: &M| m.profile.b_s, |m, x| m.profile.b_s = x),
        real_param("f_hp", d.f_hp, "Hz", "high-pass cut-off (Butterworth): passes the carrier band f_c +- f_dr", |m: &M| m.p.f_hp, |m, x| m.p.f_hp = x).bounds(Some(0.0), None),
        int_param("n_hp", d.n_hp as i32, Some(1), Some(8), "high-pass order", |m: &M| m.p.n_hp as i32, |m, x| m.p.n_hp = x as usize),
        boolean("hp_bypass", Causality::Parameter, Variability::Fixed, d.hp_bypass, "bypass the high-pass (to show what it removes)", |m: &M| m.p.hp_bypass, |m, x| m.p.hp_bypass = x),
        real_param("a_d", d.a_d, "1", "square-law detector, linear coefficient: V_o3 = a_d*V_o2 + b_d*V_o2^2", |m: &M| m.p.a_d, |m, x| m.p.a_d = x),
        real_param("b_d", d.b_d, "1/V", "square-law detector, quadratic coefficient", |m: &M| m.p.b_d, |m, x| m.p.b_d = x),
        real_param("f_lp", d.f_lp, "Hz", "low-pass cut-off (Butterworth), just above the drive frequency", |m: &M| m.p.f_lp, |m, x| m.p.f_lp = x).bounds(Some(0.0), None),
        int_param("n_lp", d.n_lp as i32, Some(1), Some(8), "low-pass order", |m: &M| m.p.n_lp as i32, |m, x| m.p.n_lp = x as usize),
        real_param("lp_gain", d.lp_gain, "1", "gain of the output stage (negative: inverting)", |m: &M| m.p.lp_gain, |m, x| m.p.lp_gain = x),
        real_param("v_offset", d.v_offset, "V", "output level shift of the output stage", |m: &M| m.p.v_offset, |m, x| m.p.v_offset = x),
        real_param("f_internal", d.f_internal, "Hz", "internal integration rate of the chain (>= 20 MHz)", |m: &M| m.p.f_internal, |m, x| m.p.f_internal = x)
            .bounds(Some(1e3), Some(1e10)),
        int_param("input_order", d.input_order as i32, Some(1), Some(2), "input extrapolation inside a step: 1 first order (theta_k + omega_k*s, SPEC 3.3), 2 second order (theta and v_drive accelerations from the previous step's omega and dv_drive inputs: no h-lag in the motion current)", |m: &M| m.p.input_order as i32, |m, x| m.p.input_order = x as usize),
        real_param("noise_sigma", 0.013856, "V", "standard deviation of the output noise (R = 1.92e-4 V^2, section 5.4)", |m: &M| m.noise_sigma, |m, x| m.noise_sigma = x)
            .bounds(Some(0.0), None),
        real_param("noise_corner", 10.0, "Hz", "1/f corner of the output noise: one-sided PSD 2*noise_sigma^2*h*(1 + noise_corner/f) (0: white only; default 10 Hz, our choice: the dissertation gives no noise spectrum)", |m: &M| m.noise_corner, |m, x| m.noise_corner = x)
            .bounds(Some(0.0), None),
        int_param("adc_bits", 16, Some(0), Some(32), "DAQ resolution: y_cap is quantised to LSB = 2*adc_range/2^adc_bits (0: no converter; default 16, the NI PCIe-6251 of section 5.4.1)", |m: &M| m.adc_bits, |m, x| m.adc_bits = x),
        real_param("adc_range", 5.0, "V", "DAQ full scale +-adc_range (default 5 V: the PCIe-6251's smallest range holding case C's y_cap, 0 ... 4.6 V)", |m: &M| m.adc_range, |m, x| m.adc_range = x)
            .bounds(Some(0.0), None),
        int_param("seed", 1, Some(0), None, "seed of the noise generator", |m: &M| m.seed, |m, x| m.seed = x),
        int_param("device_seed", 0, Some(0), None, "fabricated device: 0 the parameters as given; any other value draws the electrodes' amplitudes, widths, centres and Cb (the same as MicroScannerPlant's of that seed) and C_p from the tolerances of mjcf/scanner_ch5/README.md", |m: &M| m.device_seed, |m, x| m.device_seed = x),
        real_output("y_cap", "V", "circuit output (low-pass), with noise, as the DAQ records it", |m: &M| m.y_cap),
        real_output("v_o1", "V", "TIA output", |m: &M| m.nodes.v_o1),
        real_output("v_o2", "V", "high-pass output", |m: &M| m.nodes.v_o2),
        real_output("v_o3", "V", "square-law detector output", |m: &M| m.nodes.v_o3),
        int_output("adc_clipped", "samples the converter clipped so far (the first is logged as a warning)", |m: &M| m.recorder.clipped()),
    ]
}

impl Model for AmdmCircuit {
    const MODEL_IDENTIFIER: &'static str = "AmdmCircuit";
    const DESCRIPTION: &'static str =
        "Case C sensing circuit: AM/DM chain (carrier on the drive electrodes, TIA with parasitic capacitance, high-pass, square-law detector, low-pass) integrated at f_internal";
    const DOCUMENTATION: &'static str = include_str!("amdm_circuit.md");
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> =
        Some(DefaultExperiment { start_time: 0.0, stop_time: 1e-3, step_size: 1e-7 });

    fmu_export::variable_table!(AmdmCircuit, vars);

    fn new(_ctx: &Context) -> Result<Self, String> {
        Ok(AmdmCircuit {
            theta: 0.0,
            omega: 0.0,
            v_drive: 0.0,
            dv_drive: 0.0,
            p: AmdmParams::default(),
            profile: ProfileParams {
                kind: 1,
                c0: 5.71e-12,
                theta0: 0.2,
                c1: 0.0,
                theta1: 0.03,
                cb: 9.79e-12,
                a_s: 0.0,
                b_s: 0.0,
            },
            capacitance: None,
            noise_sigma: 0.0,
            noise_corner: 0.0,
            adc_bits: 0,
            adc_range: 0.0,
            seed: 1,
            device_seed: 0,
            chain: None,
            nodes: Nodes::default(),
            noise: 0.0,
            rng: Rng::new(1),
            recorder: Recorder::new(1, 0.0, 0.0, 0, 0.0, 1)?,
            y_cap: 0.0,
        })
    }

    fn initialize(&mut self) -> Result<(), String> {
        let dev = Device::new("scanner_ch5", self.device_seed)?;
        self.capacitance = Some(self.profile.device_profile(&dev)?);
        let p = AmdmParams { c_p: dev.value("C_p", self.p.c_p), ..self.p };
        self.chain = Some(AmdmChain::new(&p)?);
        self.nodes = Nodes::default();
        self.recorder =
            Recorder::new(1, self.noise_sigma, self.noise_corner, self.adc_bits, self.adc_range, self.seed)?;
        self.rng = Rng::new(self.seed as u64);
        self.noise = self.rng.gaussian(self.noise_sigma);
        self.y_cap = self.recorder.record(self.nodes.y + self.noise).0;
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, _n: u64) -> Result<(), String> {
        let chain = self.chain.as_mut().ok_or("the chain is not initialised")?;
        if !chain.grid_exact_at(t + h) {
            return Err(format!(
                "t + h = {:e} s is beyond the time range of the internal grid at f_internal = {:e} Hz (t*f_internal must stay below 2^53, i.e. t below {:e} s)",
                t + h, self.p.f_internal, 9.007_199_254_740_992e15 / self.p.f_internal
            ));
        }
        self.recorder.check_step(h)?;
        let profile = self.capacitance.as_ref().ok_or("the capacitance profile is not initialised")?;
        let cap = |th: f64| profile.eval(th);
        self.nodes = chain.advance(t, h, self.theta, self.omega, self.v_drive, self.dv_drive, &cap);
        self.noise = self.rng.gaussian(self.noise_sigma);
        self.recorder.add_flicker(h, std::slice::from_mut(&mut self.noise))?;
        let (y, clipped) = self.recorder.record(self.nodes.y + self.noise);
        self.y_cap = y;
        self.recorder.count_clipped(clipped as u64);
        Ok(())
    }

    fn take_warning(&mut self) -> Option<String> {
        self.recorder.take_warning("y_cap")
    }

    /// The chain against the one the parameters build, its grid index against the instance
    /// time (`AmdmChain::check_restored`); the nodes are the chain's; the held noise sample is
    /// finite (and 0 without noise).
    fn accept_state(&mut self, fresh: &Self, info: &StateInfo) -> Result<(), String> {
        let (Some(chain), Some(built)) = (&self.chain, &fresh.chain) else {
            return Err("a state saved after initialisation holds no AMDM chain".into());
        };
        chain.check_restored(built, info.time)?;
        self.capacitance = fresh.capacitance;
        mems_core::state_check::same("the output nodes", &self.nodes, &chain.nodes())?;
        mems_core::state_check::finite("the held noise sample", self.noise)?;
        mems_core::state_check::ensure(self.noise_sigma > 0.0 || self.noise == 0.0, || {
            format!("the held noise sample is {:e} V without noise", self.noise)
        })?;
        self.recorder.check_restored(&fresh.recorder)?;
        let recorded = self.recorder.record(self.nodes.y + self.noise).0;
        mems_core::state_check::same_bits("y_cap", &self.y_cap, &recorded)
    }
}

#[cfg(test)]
#[path = "tests/amdm_circuit.rs"]
mod tests;
