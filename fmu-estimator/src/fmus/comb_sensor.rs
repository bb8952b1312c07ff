//! `CombSensor` — the case B sensing circuit (SPEC §3.2, §5.2; dissertation §4.3.1, Eq. 71–75).
//!
//! The comb-finger sensing capacitance C_s(θ) peaks at the threshold angle θ_th; a DC
//! transimpedance stage (R_s, bias V_bias) reads the motion current:
//!
//! - `y_cap = −R_s·V_bias·dC_s/dθ·ω + k_ft·dv_drive + noise` (Eq. 71 plus the drive feedthrough
//!   and white Gaussian noise of `noise_sigma`, a new seeded sample per communication step);
//! - `profile = 1`: Gaussian `C_s = C0·exp(−((θ − θ_th)/θ0)²) + Cb`;
//!   `profile = 2`: logistic gain `ĥ = N_g·(σ(N_θ·(θ − θ_th)) − ½)` with C_s its integral
//!   (Eq. 74–75), `C_s(θ_th) = C0 + Cb` (see `mems_core::profile`).
//!
//! `device_seed` (SPEC §3.9): 0 the parameters as given (the design); any other value draws one
//! fabricated comb from `mems_core::device::SCANNER_CH4` (mjcf/scanner_ch4/README.md, the
//! `sense_*` rows, the same numbers as MicroScannerPlant's sensing-comb torque of that seed):
//! amplitude C0, width θ0 (the logistic's N_g·(C0 factor / θ0 factor) and N_θ / (θ0 factor)),
//! threshold angle, base Cb, feedthrough k_ft, and for the Gaussian an asymmetry (a shoulder
//! term, `GaussianSum::with_shoulder`).
//!
//! Memoryless: the outputs follow the inputs directly (a get after a set reflects it).
//! The default C0, θ0 (and N_g, N_θ) are a plausible device; the case B issue identifies the
//! values its plant needs and passes them as parameters.
use serde::{Deserialize, Serialize};

use crate::sensing::comb::comb_readout;
use crate::sensing::recorder::Recorder;
use fmu_export::vars::{int_output, int_param, real_input, real_output, real_param, Var};
use fmu_export::{Context, DefaultExperiment, Model, StateInfo};
use mems_core::device::Device;
use mems_core::noise::Rng;
use mems_core::profile::{CapacitanceProfile, GaussianTerm};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CombSensor {
    theta: f64,
    omega: f64,
    v_drive: f64,
    dv_drive: f64,
    profile: i32,
    c0: f64,
    theta0: f64,
    cb: f64,
    theta_th: f64,
    n_g: f64,
    n_theta: f64,
    r_s: f64,
    v_bias: f64,
    k_ft: f64,
    noise_sigma: f64,
    noise_corner: f64,
    adc_bits: i32,
    adc_range: f64,
    seed: i32,
    device_seed: i32,
    y_cap: f64,
    c_s: f64,
    shape: CapacitanceProfile,
    /// The device's feedthrough gain \[s\] (`k_ft` at device_seed 0).
    k_ft_device: f64,
    noise: f64,
    rng: Rng,
    /// the 1/f noise and the DAQ converter
    recorder: Recorder,
}

impl CombSensor {
    /// y_cap as recorded, and whether the converter clipped it.
    fn evaluate(&mut self) -> bool {
        let (c, dc) = self.shape.eval(self.theta);
        self.c_s = c;
        let y = comb_readout(dc, self.omega, self.r_s, self.v_bias) + self.k_ft_device * self.dv_drive + self.noise;
        let (q, clipped) = self.recorder.record(y);
        self.y_cap = q;
        clipped
    }

    /// The comb profile and feedthrough of the device `device_seed` of this design.
    fn device_from_parameters(&self) -> Result<(CapacitanceProfile, f64), String> {
        let dev = Device::new("scanner_ch4", self.device_seed)?;
        let k_ft = dev.value("sense_k_ft", self.k_ft);
        let (c0, theta0, cb, theta_th) = (self.c0, self.theta0, self.cb, self.theta_th);
        let shape = match (self.profile, dev.is_nominal()) {
            (1, true) => CapacitanceProfile::Gaussian { c0, theta0, cb, theta_th },
            (1, false) => {
                let design = GaussianTerm { amplitude: c0, center: theta_th, width: theta0 };
                CapacitanceProfile::Sum(dev.gaussian_sum("sense", &[design], cb)?)
            }
            _ => {
                let (f_c, f_w) = (dev.value("sense_C[0]", 1.0), dev.value("sense_width[0]", 1.0));
                CapacitanceProfile::Logistic {
                    n_g: self.n_g * (f_c / f_w),
                    n_theta: self.n_theta / f_w,
                    theta_th: dev.value("sense_center[0]", theta_th),
                    c0: c0 * f_c,
                    cb: dev.value("sense_Cb", cb),
                    r_s: self.r_s,
                    v_bias: self.v_bias,
                }
            }
        };
        Ok((shape, k_ft))
    }
}

fn vars() -> Vec<Var<CombSensor>> {
    type M = CombSensor;
    vec![
        real_input("theta", 0.0, "rad", "mirror tilt angle", |m: &M| m.theta, |m, x| m.theta = x),
        real_input("omega", 0.0, "rad/s", "mirror angular velocity", |m: &M| m.omega, |m, x| m.omega = x),
        real_input(
            "v_drive",
            0.0,
            "V",
            "comb drive voltage (informational; the feedthrough uses dv_drive)",
            |m: &M| m.v_drive,
            |m, x| m.v_drive = x,
        ),
        real_input(
            "dv_drive",
            0.0,
            "V/s",
            "rate of the drive voltage, source of the feedthrough k_ft*dv_drive",
            |m: &M| m.dv_drive,
            |m, x| m.dv_drive = x,
        ),
        int_param(
            "profile",
            1,
            Some(1),
            Some(2),
            "capacitance profile: 1 Gaussian, 2 logistic gain (Eq. 74-75)",
            |m: &M| m.profile,
            |m, x| m.profile = x,
        ),
        real_param(
            "C0",
            1e-12,
            "F",
            "peak capacitance above Cb (Gaussian amplitude; logistic: C(theta_th) = C0 + Cb)",
            |m: &M| m.c0,
            |m, x| m.c0 = x,
        ),
        real_param("theta0", 0.05, "rad", "Gaussian width", |m: &M| m.theta0, |m, x| m.theta0 = x)
            .bounds(Some(1e-9), None),
        real_param("Cb", 5e-12, "F", "capacitance bias", |m: &M| m.cb, |m, x| m.cb = x),
        real_param(
            "theta_th",
            0.0037,
            "rad",
            "threshold angle: maximum of C_s (0.0037 rad identified, section 4.4.2)",
            |m: &M| m.theta_th,
            |m, x| m.theta_th = x,
        ),
        real_param(
            "N_g",
            3.4e-3,
            "V.s/rad",
            "logistic gain normalisation (gain saturates at +-N_g/2)",
            |m: &M| m.n_g,
            |m, x| m.n_g = x,
        ),
        real_param(
            "N_theta",
            200.0,
            "1/rad",
            "logistic angle normalisation (slope at theta_th: N_g*N_theta/4)",
            |m: &M| m.n_theta,
            |m, x| m.n_theta = x,
        ),
        real_param(
            "R_s",
            10e6,
            "Ohm",
            "transimpedance feedback resistance (Table 4.2)",
            |m: &M| m.r_s,
            |m, x| m.r_s = x,
        )
        .bounds(Some(0.0), None),
        real_param("V_bias", 10.0, "V", "sensing bias (Table 4.2)", |m: &M| m.v_bias, |m, x| m.v_bias = x),
        real_param("k_ft", 0.0, "s", "drive feedthrough gain: y_ft = k_ft*dv_drive", |m: &M| m.k_ft, |m, x| m.k_ft = x),
        real_param(
            "noise_sigma",
            0.0435,
            "V",
            "standard deviation of the white output noise (Table 4.2)",
            |m: &M| m.noise_sigma,
            |m, x| m.noise_sigma = x,
        )
        .bounds(Some(0.0), None),
        real_param(
            "noise_corner",
            10.0,
            "Hz",
            "1/f corner of the output noise: one-sided PSD 2*noise_sigma^2*h*(1 + noise_corner/f) (0: white only; default 10 Hz, our choice: the dissertation gives no noise spectrum)",
            |m: &M| m.noise_corner,
            |m, x| m.noise_corner = x,
        )
        .bounds(Some(0.0), None),
        int_param(
            "adc_bits",
            16,
            Some(0),
            Some(32),
            "DAQ resolution: y_cap is quantised to LSB = 2*adc_range/2^adc_bits (0: no converter; default 16, the NI PCIe-6251 of section 4.4.1)",
            |m: &M| m.adc_bits,
            |m, x| m.adc_bits = x,
        ),
        real_param(
            "adc_range",
            2.0,
            "V",
            "DAQ full scale +-adc_range (default 2 V: the PCIe-6251's smallest range holding case B's y_cap, about +-1.1 V with noise)",
            |m: &M| m.adc_range,
            |m, x| m.adc_range = x,
        )
        .bounds(Some(0.0), None),
        int_param("seed", 1, Some(0), None, "seed of the noise generator", |m: &M| m.seed, |m, x| m.seed = x),
        int_param("device_seed", 0, Some(0), None, "fabricated device: 0 the parameters as given; any other value draws the comb's amplitude, width, threshold angle, base, asymmetry and feedthrough from the sense_* tolerances of mjcf/scanner_ch4/README.md (the same comb as MicroScannerPlant's of that seed)", |m: &M| m.device_seed, |m, x| m.device_seed = x),
        real_output("y_cap", "V", "sensing voltage", |m: &M| m.y_cap),
        real_output("C_s", "F", "sensing capacitance", |m: &M| m.c_s),
        int_output("adc_clipped", "samples the converter clipped so far (the first is logged as a warning)", |m: &M| m.recorder.clipped()),
    ]
}

impl Model for CombSensor {
    const MODEL_IDENTIFIER: &'static str = "CombSensor";
    const DESCRIPTION: &'static str =
        "Case B sensing circuit: comb-finger capacitance with a maximum at the threshold angle (Gaussian or logistic-gain profile), DC transimpedance readout, feedthrough and seeded noise";
    const DOCUMENTATION: &'static str = include_str!("comb_sensor.md");
    const DEFAULT_EXPERIMENT: Option<DefaultExperiment> =
        Some(DefaultExperiment { start_time: 0.0, stop_time: 0.01, step_size: 2e-6 });

    fmu_export::variable_table!(CombSensor, vars);

    fn new(_ctx: &Context) -> Result<Self, String> {
        let shape = CapacitanceProfile::Gaussian { c0: 1e-12, theta0: 0.05, cb: 5e-12, theta_th: 0.0037 };
        Ok(CombSensor {
            theta: 0.0,
            omega: 0.0,
            v_drive: 0.0,
            dv_drive: 0.0,
            profile: 1,
            c0: 0.0,
            theta0: 1.0,
            cb: 0.0,
            theta_th: 0.0,
            n_g: 0.0,
            n_theta: 0.0,
            r_s: 0.0,
            v_bias: 0.0,
            k_ft: 0.0,
            noise_sigma: 0.0,
            noise_corner: 0.0,
            adc_bits: 0,
            adc_range: 0.0,
            seed: 1,
            device_seed: 0,
            y_cap: 0.0,
            c_s: 0.0,
            shape,
            k_ft_device: 0.0,
            noise: 0.0,
            rng: Rng::new(1),
            recorder: Recorder::new(1, 0.0, 0.0, 0, 0.0, 1)?,
        })
    }

    fn initialize(&mut self) -> Result<(), String> {
        let (shape, k_ft) = self.device_from_parameters()?;
        shape.validate()?;
        self.shape = shape;
        self.k_ft_device = k_ft;
        self.recorder =
            Recorder::new(1, self.noise_sigma, self.noise_corner, self.adc_bits, self.adc_range, self.seed)?;
        self.rng = Rng::new(self.seed as u64);
        self.noise = self.rng.gaussian(self.noise_sigma);
        Ok(())
    }

    fn calculate(&mut self) -> Result<(), String> {
        self.evaluate();
        Ok(())
    }

    fn do_step(&mut self, _t: f64, h: f64, _n: u64) -> Result<(), String> {
        self.recorder.check_step(h)?; // before anything changes
        self.noise = self.rng.gaussian(self.noise_sigma);
        self.recorder.add_flicker(h, std::slice::from_mut(&mut self.noise))?;
        let clipped = self.evaluate();
        self.recorder.count_clipped(clipped as u64);
        Ok(())
    }

    fn take_warning(&mut self) -> Option<String> {
        self.recorder.take_warning("y_cap")
    }

    /// Memoryless but for the noise: the profile is the parameters' and the held noise sample
    /// finite (0 without noise).
    fn accept_state(&mut self, fresh: &Self, _info: &StateInfo) -> Result<(), String> {
        mems_core::state_check::same_bits("the comb profile", &self.shape, &fresh.shape)?;
        mems_core::state_check::same_bits("the device's feedthrough", &self.k_ft_device, &fresh.k_ft_device)?;
        self.recorder.check_restored(&fresh.recorder)?;
        mems_core::state_check::finite("the held noise sample", self.noise)?;
        mems_core::state_check::ensure(self.noise_sigma > 0.0 || self.noise == 0.0, || {
            format!("the held noise sample is {:e} V without noise", self.noise)
        })
    }
}
