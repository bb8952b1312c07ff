//! Scanner EKF/UKF of case C: the parameters (SPEC §3.6, Table 5.2), the filter and the Euler step.
#![allow(non_snake_case)]

use serde::{Deserialize, Serialize};

use super::{Estimate, MAX_LAG, MIN_TS, N};
use crate::estimation::InitialState;

/// Which filter (the FMU's Integer `filter`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum FilterKind {
    /// 1: extended Kalman filter (Algorithm 1)
    Ekf,
    /// 2: unscented Kalman filter (Algorithm 2)
    Ukf,
}

impl FilterKind {
    /// From the FMU parameter: 1 EKF, 2 UKF.
    pub fn from_code(code: i32) -> Result<Self, String> {
        match code {
            1 => Ok(FilterKind::Ekf),
            2 => Ok(FilterKind::Ukf),
            _ => Err(format!("filter = {code}: must be 1 (EKF) or 2 (UKF)")),
        }
    }

    pub fn code(self) -> i32 {
        match self {
            FilterKind::Ekf => 1,
            FilterKind::Ukf => 2,
        }
    }
}

/// The first-order Euler step of the process model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Euler {
    /// Eq. 82: θ_{k+1} = θ_k + Ts·ω_k (both rates at the start of the interval)
    Explicit,
    /// symplectic (semi-implicit) Euler: ω_{k+1} first, then θ_{k+1} = θ_k + Ts·ω_{k+1}
    SemiImplicit,
}

impl Euler {
    /// From an Integer parameter: 1 explicit (Eq. 82), 2 semi-implicit.
    pub fn from_code(code: i32) -> Result<Self, String> {
        match code {
            1 => Ok(Euler::Explicit),
            2 => Ok(Euler::SemiImplicit),
            _ => Err(format!("euler = {code}: must be 1 (explicit, Eq. 82) or 2 (semi-implicit)")),
        }
    }
}

/// Parameters of [`ScannerFilter`](super::ScannerFilter), the core of the ScannerEstimator FMU (SPEC §3.6, §3
/// intro). SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerFilterParams {
    /// sample period \[s\]
    pub Ts: f64,
    /// moment of inertia [kg·m²]
    pub J: f64,
    /// torsional stiffness [N·m/rad]
    pub k: f64,
    /// viscous damping [N·m·s/rad]
    pub b: f64,
    /// Gaussian capacitance profile (Eq. 105): C0 \[F\], θ0 \[rad\], Cb \[F\]
    pub C0: f64,
    pub theta0: f64,
    pub Cb: f64,
    /// lumped circuit gain \[V/F\] and offset \[V\] (Eq. 104)
    pub a_cir: f64,
    pub b_cir: f64,
    /// process noise: variance of the angular acceleration per sample [rad²/s⁴] (Eq. 84)
    pub Q_theta: f64,
    /// measurement noise variance \[V²\]
    pub R: f64,
    pub filter: FilterKind,
    /// which first-order Euler step (Eq. 82 is [`Euler::Explicit`])
    pub euler: Euler,
    /// sigma-point scaling α (> 0), prior-knowledge β, secondary scaling κ (α²·(2 + κ) > 0)
    pub ukf_alpha: f64,
    pub ukf_beta: f64,
    pub ukf_kappa: f64,
    /// calibrated circuit delay d ≥ 0 \[s\]: y at t reflects θ(t − d)
    pub delay: f64,
    /// initial state at the first sample and its variances
    pub initial: InitialState,
}

impl Default for ScannerFilterParams {
    /// SPEC §3.6 / Table 5.2: Ts 1e-7 s, J 1.15e-14 kg·m², k 1.10e-4 N·m, b 5.95e-12 N·m·s,
    /// C0 5.71 pF, θ0 0.2 rad, Cb 9.79 pF, a_cir −0.3574 V/pF, b_cir 6.3945 V,
    /// Q_θ 1e11 rad²/s⁴, R 1.92e-4 V², UKF, α 1, β 2, κ 0, no delay; initial state
    /// θ 0.05 rad (a typical amplitude: the sign is the user's choice, SPEC §6.6), ω 0, with
    /// standard deviations 0.02 rad and 0.02 rad·ωn.
    fn default() -> Self {
        let wn = (1.10e-4f64 / 1.15e-14).sqrt();
        ScannerFilterParams {
            Ts: 1e-7,
            J: 1.15e-14,
            k: 1.10e-4,
            b: 5.95e-12,
            C0: 5.71e-12,
            theta0: 0.2,
            Cb: 9.79e-12,
            a_cir: -0.3574e12,
            b_cir: 6.3945,
            Q_theta: 1e11,
            R: 1.92e-4,
            filter: FilterKind::Ukf,
            euler: Euler::Explicit,
            ukf_alpha: 1.0,
            ukf_beta: 2.0,
            ukf_kappa: 0.0,
            delay: 0.0,
            initial: InitialState { theta: 0.05, omega: 0.0, P_theta: 0.02 * 0.02, P_omega: (0.02 * wn) * (0.02 * wn) },
        }
    }
}

impl ScannerFilterParams {
    /// Checks every parameter; the message names the first bad one and its value.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64, unit: &str| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(format!("{name} = {v:e} {unit} must be positive and finite"))
            }
        };
        pos("Ts", self.Ts, "s")?;
        if self.Ts < MIN_TS {
            return Err(format!(
                "Ts = {:e} s is below the smallest sample period {MIN_TS:e} s (a step of h costs h/Ts samples)",
                self.Ts
            ));
        }
        pos("J", self.J, "kg.m2")?;
        pos("k", self.k, "N.m/rad")?;
        pos("C0", self.C0, "F")?;
        pos("theta0", self.theta0, "rad")?;
        pos("R", self.R, "V2")?;
        pos("ukf_alpha", self.ukf_alpha, "")?;
        pos("P_theta_init", self.initial.P_theta, "rad2")?;
        pos("P_omega_init", self.initial.P_omega, "rad2/s2")?;
        // the initial covariance is tested as every posterior is (P₀₀ > 0, det P > 0 in double
        // precision): variances whose product underflows would be refused as a restored state
        let det = self.initial.P_theta * self.initial.P_omega;
        if !(det > 0.0 && det.is_finite()) {
            return Err(format!(
                "P_theta_init * P_omega_init = {:e} * {:e} = {det:e} is not a positive finite number: the initial \
                 covariance is not positive definite in double precision",
                self.initial.P_theta, self.initial.P_omega
            ));
        }
        if !(self.b >= 0.0 && self.b.is_finite()) {
            return Err(format!("b = {:e} N.m.s/rad must be non-negative and finite", self.b));
        }
        if !(self.Cb >= 0.0 && self.Cb.is_finite()) {
            return Err(format!("Cb = {:e} F must be non-negative and finite", self.Cb));
        }
        if !(self.a_cir != 0.0 && self.a_cir.is_finite()) {
            return Err(format!("a_cir = {:e} V/F must be finite and non-zero", self.a_cir));
        }
        if !self.b_cir.is_finite() {
            return Err(format!("b_cir = {:e} V must be finite", self.b_cir));
        }
        if !(self.Q_theta >= 0.0 && self.Q_theta.is_finite()) {
            return Err(format!("Q_theta = {:e} rad2/s4 must be non-negative and finite", self.Q_theta));
        }
        if !self.ukf_beta.is_finite() || !self.ukf_kappa.is_finite() {
            return Err(format!("ukf_beta = {}, ukf_kappa = {} must be finite", self.ukf_beta, self.ukf_kappa));
        }
        let npl = self.ukf_alpha * self.ukf_alpha * (N + self.ukf_kappa);
        if !(npl > 0.0 && npl.is_finite()) {
            return Err(format!(
                "ukf_alpha^2*(2 + ukf_kappa) = {npl:e} must be positive (alpha {}, kappa {})",
                self.ukf_alpha, self.ukf_kappa
            ));
        }
        if !(self.delay >= 0.0 && self.delay.is_finite()) {
            return Err(format!("delay = {:e} s must be non-negative and finite", self.delay));
        }
        if self.delay / self.Ts > MAX_LAG as f64 {
            return Err(format!("delay/Ts = {:e} exceeds {MAX_LAG} samples", self.delay / self.Ts));
        }
        if !(self.initial.theta.is_finite() && self.initial.omega.is_finite()) {
            return Err(format!(
                "theta_init = {}, omega_init = {} must be finite",
                self.initial.theta, self.initial.omega
            ));
        }
        if self.initial.theta == 0.0 && self.initial.omega == 0.0 {
            return Err("theta_init = omega_init = 0 is a fixed point of both filters: the sign of theta is not \
                        observable (SPEC 6.6); start from the reference angle"
                .to_owned());
        }
        Ok(())
    }

    /// The initial estimate (at the first sample).
    pub fn initial_estimate(&self) -> Estimate {
        self.initial.estimate()
    }
}
