//! `ParallelPlateSensor` — the case A sensing circuit (SPEC §3.1, §4.2; dissertation §3.4.3).
//!
//! Four rotational parallel-plate capacitors under the stage (channels 1A, 1B, 2A, 2B along the
//! main axis Y) read out by DC transimpedance amplifiers:
//!
//! - gap `D = D_n(T) − w_X·tan θ_Y + w_Y·tan θ_X`, `D_n(T) = D_n + dDn_dT·(T − 22.9 °C)`;
//! - `C = ∬ ε0·εr / D dw_X dw_Y` (Eq. 40) in closed form (Eq. 41–42 dual axis, Eq. 46 single axis);
//! - `y = η·(∂C/∂θ_X·ω_X + ∂C/∂θ_Y·ω_Y)` with the bias on (η = −V_bias·R_s), `y = 0` of motion
//!   with it off; plus the drive feedthrough `k_ft·du/dt` (present either way) and white
//!   Gaussian noise of `noise_sigma`, a new seeded sample per communication step.
//!
//! `device_seed` (SPEC §3.9): 0 the design above; any other value draws one fabricated device
//! from `mems_core::device::PIEZO_STAGE` (mjcf/piezo_stage/README.md): each channel's own gap
//! `D_n + δ_c`, gain `η·(1 + ε_c)` and feedthrough `k_ft·(1 + φ_c)`.
//!
//! `axes = 1` evaluates the single-axis model (θ_X ignored), `axes = 2` the dual-axis model.
//! The outputs follow the inputs directly (no internal dynamics): a get after a set reflects it.
use serde::{Deserialize, Serialize};

use crate::sensing::parallel_plate::{capacitance_dual, capacitance_single, Channel, Geometry, Limits};
use crate::sensing::recorder::Recorder;
use fmu_export::vars::{
    boolean, int_output, int_param, real_input, real_output, real_output_array, real_param, Causality, Var, Variability,
};
use fmu_export::{Context, DefaultExperiment, Model, StateInfo};
use mems_core::device::Device;
use mems_core::noise::Rng;

/// One channel of a fabricated device: its gap offset \[m\], gain and feedthrough \[s\].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelDevice {
    pub gap_offset: f64,
    pub eta: f64,
    pub k_ft: f64,
}

/// Temperature at which `D_n` is the gap (the dissertation's room-temperature experiment).
pub const T_REF_DEGC: f64 = 22.9;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ParallelPlateSensor {
    // inputs
    theta_x: f64,
    theta_y: f64,
    omega_x: f64,
    omega_y: f64,
    u_drive: f64,
    du_drive: f64,
    bias_on: bool,
    temperature: f64,
    // parameters
    d_n: f64,
    d_dn_dt: f64,
    eta: f64,
    geometry: Geometry,
    axes: i32,
    k_ft: f64,
    noise_sigma: f64,
    noise_corner: f64,
    adc_bits: i32,
    adc_range: f64,
    seed: i32,
    device_seed: i32,
    // outputs
    y: [f64; 4],
    c: [f64; 4],
    // derived from the parameters at initialisation
    limits: [Limits; 4],
    channels: [ChannelDevice; 4],
    noise: [f64; 4],
    rng: Rng,
    /// the 1/f noise (one bank per channel) and the recording converter
    recorder: Recorder,
}

impl ParallelPlateSensor {
    /// The gap at the current temperature.
    pub fn gap(&self) -> f64 {
        self.d_n + self.d_dn_dt * (self.temperature - T_REF_DEGC)
    }

    /// The gap at the current temperature, if the inputs keep the plates apart everywhere
    /// over the electrodes (min gap = D − W/2·|tan θ_Y| − S_A/2·|tan θ_X| > 0).
    fn check_domain(&self) -> Result<f64, String> {
        let d = self.gap() + self.channels.iter().map(|c| c.gap_offset).fold(0.0, f64::min);
        if !(d > 0.0) {
            return Err(format!(
                "the gap D_n + dDn_dT*(temperature - 22.9) = {d:e} m (the device's narrowest channel) at temperature = {} degC is not positive",
                self.temperature
            ));
        }
        let reach =
            self.geometry.W / 2.0 * self.theta_y.tan().abs() + self.geometry.S_A / 2.0 * self.theta_x.tan().abs();
        if !(reach < d && self.theta_x.abs() < 1.0 && self.theta_y.abs() < 1.0) {
            return Err(format!(
                "theta_x = {:e} rad, theta_y = {:e} rad close the gap ({d:e} m) at the electrode edge",
                self.theta_x, self.theta_y
            ));
        }
        Ok(d)
    }

    fn draw_noise(&mut self) {
        for n in &mut self.noise {
            *n = self.rng.gaussian(self.noise_sigma);
        }
    }

    /// The outputs of the current inputs as recorded, and how many channels the converter
    /// clipped; `Err` (inputs outside the domain) leaves the outputs as they were.
    fn evaluate(&mut self) -> Result<u64, String> {
        self.check_domain()?;
        let mut clipped = 0;
        let d_n = self.gap();
        for i in 0..4 {
            let ch = self.channels[i];
            let d = d_n + ch.gap_offset;
            let eta = if self.bias_on { ch.eta } else { 0.0 };
            let ft = ch.k_ft * self.du_drive;
            let lim = &self.limits[i];
            let (c, rate) = if self.axes == 1 {
                let (c, dc) = capacitance_single(lim, d, self.geometry.eps_r, self.theta_y);
                (c, dc * self.omega_y)
            } else {
                let g = capacitance_dual(lim, d, self.geometry.eps_r, self.theta_x, self.theta_y);
                (g.c, g.dc_dthx * self.omega_x + g.dc_dthy * self.omega_y)
            };
            self.c[i] = c;
            let (q, clip) = self.recorder.record(eta * rate + ft + self.noise[i]);
            self.y[i] = q;
            clipped += clip as u64;
        }
        Ok(clipped)
    }
}

/// (name, description, getter) of an output.
type OutputRow = (&'static str, &'static str, fn(&ParallelPlateSensor) -> f64);

fn vars() -> Vec<Var<ParallelPlateSensor>> {
    type M = ParallelPlateSensor;
    let mut v: Vec<Var<M>> = vec![
        real_input("theta_x", 0.0, "rad", "off-axis tilt angle about X", |m: &M| m.theta_x, |m, x| m.theta_x = x),
        real_input("theta_y", 0.0, "rad", "main-axis tilt angle about Y", |m: &M| m.theta_y, |m, x| m.theta_y = x),
        real_input("omega_x", 0.0, "rad/s", "off-axis angular velocity", |m: &M| m.omega_x, |m, x| m.omega_x = x),
        real_input("omega_y", 0.0, "rad/s", "main-axis angular velocity", |m: &M| m.omega_y, |m, x| m.omega_y = x),
        real_input("u_drive", 0.0, "V", "stage drive voltage (informational; the feedthrough uses du_drive)", |m: &M| m.u_drive, |m, x| m.u_drive = x),
        real_input("du_drive", 0.0, "V/s", "rate of the drive voltage, source of the feedthrough k_ft*du_drive", |m: &M| m.du_drive, |m, x| m.du_drive = x),
        boolean("bias_on", Causality::Input, Variability::Discrete, true, "sensing bias applied (false: only feedthrough and noise remain)", |m: &M| m.bias_on, |m, x| m.bias_on = x),
        real_input("temperature", T_REF_DEGC, "degC", "ambient temperature; changes the gap by dDn_dT per kelvin", |m: &M| m.temperature, |m, x| m.temperature = x)
            .bounds(Some(-273.15), None),
        real_param("D_n", 19.2e-6, "m", "neutral gap between rotor and stator at 22.9 degC (Table 3.3)", |m: &M| m.d_n, |m, x| m.d_n = x)
            .bounds(Some(0.0), None),
        real_param("dDn_dT", 10e-9, "m/K", "gap change with temperature (default: 10 nm/K, differential expansion of the stage assembly; the dissertation gives none)", |m: &M| m.d_dn_dt, |m, x| m.d_dn_dt = x),
        real_param("eta", -2.40752e7, "V.s/F", "effective readout gain -V_bias*R_s (Table 3.3)", |m: &M| m.eta, |m, x| m.eta = x),
        real_param("W", 2780e-6, "m", "total width across the rotors (Table A.2)", |m: &M| m.geometry.W, |m, x| m.geometry.W = x).bounds(Some(0.0), None),
        real_param("S_A", 400e-6, "m", "width of the outer (large) stator electrodes (Table A.2)", |m: &M| m.geometry.S_A, |m, x| m.geometry.S_A = x).bounds(Some(0.0), None),
        real_param("S_B", 320e-6, "m", "width of the inner (small) stator electrodes (Table A.2)", |m: &M| m.geometry.S_B, |m, x| m.geometry.S_B = x).bounds(Some(0.0), None),
        real_param("D_W", 195e-6, "m", "distance between inner and outer stator (Table A.2)", |m: &M| m.geometry.D_W, |m, x| m.geometry.D_W = x).bounds(Some(0.0), None),
        real_param("eps_r", 1.0, "1", "relative permittivity of the gap", |m: &M| m.geometry.eps_r, |m, x| m.geometry.eps_r = x).bounds(Some(0.0), None),
        int_param("axes", 2, Some(1), Some(2), "capacitance model: 1 single axis (Eq. 46), 2 dual axis (Eq. 41-42)", |m: &M| m.axes, |m, x| m.axes = x),
        real_param("k_ft", 0.0, "s", "drive feedthrough gain: y_ft = k_ft*du_drive, independent of the bias", |m: &M| m.k_ft, |m, x| m.k_ft = x),
        real_param("noise_sigma", 0.0, "V", "standard deviation of the white output noise of each channel", |m: &M| m.noise_sigma, |m, x| m.noise_sigma = x)
            .bounds(Some(0.0), None),
        real_param("noise_corner", 10.0, "Hz", "1/f corner of each channel's output noise: one-sided PSD 2*noise_sigma^2*h*(1 + noise_corner/f) (0: white only; default 10 Hz, our choice: the dissertation gives no noise spectrum)", |m: &M| m.noise_corner, |m, x| m.noise_corner = x)
            .bounds(Some(0.0), None),
        int_param("adc_bits", 13, Some(0), Some(32), "recording resolution: each y is quantised to LSB = 2*adc_range/2^adc_bits (0: none; default 13, the MSO-X 3024A's 8-bit ADC with 1024-period averaging: 8 + log2(sqrt(1024)) effective bits, the noise dithering it)", |m: &M| m.adc_bits, |m, x| m.adc_bits = x),
        real_param("adc_range", 8e-3, "V", "recording full scale +-adc_range (default 8 mV: 2 mV/div over the scope's 8 divisions, holding case A's y of about +-4 mV)", |m: &M| m.adc_range, |m, x| m.adc_range = x)
            .bounds(Some(0.0), None),
        int_param("seed", 1, Some(0), None, "seed of the noise generator", |m: &M| m.seed, |m, x| m.seed = x),
        int_param("device_seed", 0, Some(0), None, "fabricated device: 0 the design; any other value draws each channel's gap, gain eta and feedthrough k_ft from the tolerances of mjcf/piezo_stage/README.md (the same device as PiezoStagePlant's of that seed)", |m: &M| m.device_seed, |m, x| m.device_seed = x),
    ];
    let outs: [OutputRow; 8] = [
        ("y_1A", "sensing voltage of channel 1A", |m| m.y[0]),
        ("y_1B", "sensing voltage of channel 1B", |m| m.y[1]),
        ("y_2A", "sensing voltage of channel 2A", |m| m.y[2]),
        ("y_2B", "sensing voltage of channel 2B", |m| m.y[3]),
        ("C_1A", "capacitance of channel 1A", |m| m.c[0]),
        ("C_1B", "capacitance of channel 1B", |m| m.c[1]),
        ("C_2A", "capacitance of channel 2A", |m| m.c[2]),
        ("C_2B", "capacitance of channel 2B", |m| m.c[3]),
    ];
    for (i, (name, desc, get)) in outs.into_iter().enumerate() {
        v.push(real_output(name, if i < 4 { "V" } else { "F" }, desc, get));
    }
    v.push(int_output(
        "adc_clipped",
        "samples the converter clipped so far, all channels (the first is logged as a warning)",
        |m: &M| m.recorder.clipped(),
    ));
    v
}

impl Model for ParallelPlateSensor {
    const MODEL_IDENTIFIER: &'static str = "ParallelPlateSensor";
    const DESCRIPTION: &'static str =
        "Case A sensing circuit: rotational parallel-plate capacitors (4 channels, single or dual axis) with DC transimpedance readout, feedthrough, temperature-dependent gap and seeded noise";
    const DOCUMENTATION: &'static str = include_str!("parallel_plate_sensor.md");
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> =
        Some(DefaultExperiment { start_time: 0.0, stop_time: 0.01, step_size: 1.6e-6 });

    fmu_export::variable_table!(ParallelPlateSensor, vars);
    fmu_export::array_table!(ParallelPlateSensor, || {
        vec![
            real_output_array(
                "y",
                Some("V"),
                &[4],
                "sensing voltages of the four channels (y_1A, y_1B, y_2A, y_2B) as one array",
                |m: &ParallelPlateSensor, out| out.copy_from_slice(&m.y),
            ),
            real_output_array(
                "C",
                Some("F"),
                &[4],
                "capacitances of the four channels (C_1A, C_1B, C_2A, C_2B) as one array",
                |m: &ParallelPlateSensor, out| out.copy_from_slice(&m.c),
            ),
        ]
    });

    fn new(_ctx: &Context) -> Result<Self, String> {
        let geometry = Geometry::default();
        Ok(ParallelPlateSensor {
            theta_x: 0.0,
            theta_y: 0.0,
            omega_x: 0.0,
            omega_y: 0.0,
            u_drive: 0.0,
            du_drive: 0.0,
            bias_on: true,
            temperature: T_REF_DEGC,
            d_n: 19.2e-6,
            d_dn_dt: 0.0,
            eta: 0.0,
            geometry,
            axes: 2,
            k_ft: 0.0,
            noise_sigma: 0.0,
            noise_corner: 0.0,
            adc_bits: 0,
            adc_range: 0.0,
            seed: 1,
            device_seed: 0,
            y: [0.0; 4],
            c: [0.0; 4],
            limits: Channel::ALL.map(|ch| geometry.limits(ch)),
            channels: [ChannelDevice { gap_offset: 0.0, eta: 0.0, k_ft: 0.0 }; 4],
            noise: [0.0; 4],
            rng: Rng::new(1),
            recorder: Recorder::new(4, 0.0, 0.0, 0, 0.0, 1)?,
        })
    }

    fn initialize(&mut self) -> Result<(), String> {
        let g = self.geometry;
        let inner = g.S_A + g.D_W + g.S_B;
        if 2.0 * inner > g.W {
            return Err(format!(
                "geometry does not fit: S_A + D_W + S_B = {inner:e} m on each side exceeds W/2 = {:e} m",
                g.W / 2.0
            ));
        }
        self.limits = Channel::ALL.map(|ch| g.limits(ch));
        let device = Device::new("piezo_stage", self.device_seed)?;
        self.channels = Channel::ALL.map(|ch| ChannelDevice {
            gap_offset: device.value(&format!("gap.{}", ch.name()), 0.0),
            eta: device.value(&format!("eta.{}", ch.name()), self.eta),
            k_ft: device.value(&format!("k_ft.{}", ch.name()), self.k_ft),
        });
        self.recorder =
            Recorder::new(4, self.noise_sigma, self.noise_corner, self.adc_bits, self.adc_range, self.seed)?;
        self.rng = Rng::new(self.seed as u64);
        self.draw_noise();
        Ok(())
    }

    fn calculate(&mut self) -> Result<(), String> {
        self.evaluate().map(|_| ())
    }

    fn do_step(&mut self, _t: f64, h: f64, _n: u64) -> Result<(), String> {
        self.check_domain()?; // before anything changes: a refused step loses nothing
        self.recorder.check_step(h)?;
        self.draw_noise(); // the sample of t + h
        self.recorder.add_flicker(h, &mut self.noise)?;
        let clipped = self.evaluate()?;
        self.recorder.count_clipped(clipped);
        Ok(())
    }

    fn take_warning(&mut self) -> Option<String> {
        self.recorder.take_warning("a channel's y")
    }

    /// Memoryless but for the noise: the electrode limits are the geometry's and the held
    /// noise samples finite (0 without noise).
    fn accept_state(&mut self, fresh: &Self, _info: &StateInfo) -> Result<(), String> {
        mems_core::state_check::same_bits("the electrode limits", &self.limits, &fresh.limits)?;
        mems_core::state_check::same_bits("the device's channels", &self.channels, &fresh.channels)?;
        self.recorder.check_restored(&fresh.recorder)?;
        mems_core::state_check::all_finite("the held noise samples", &self.noise)?;
        mems_core::state_check::ensure(self.noise_sigma > 0.0 || self.noise == [0.0; 4], || {
            format!("the held noise samples are {:?} V without noise", self.noise)
        })
    }
}
