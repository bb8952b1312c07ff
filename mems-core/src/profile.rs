//! Capacitance profiles C(θ) of the comb electrodes, with their first and second derivative:
//! the one model of the electrodes that the sensing circuits, the estimators and the MuJoCo
//! plants evaluate ([`CapacitanceProfile`]).
//!
//! - **Gaussian** (the dissertation's fit, §4.4.2, §5.3.2, Eq. 67, 105; centred at the threshold
//!   angle θ_th for the case-B comb, SPEC §5.2):
//!
//!   ```text
//!   C(θ) = C0·exp(−((θ − θ_th)/θ0)²) + Cb
//!   C′(θ) = −2·(θ − θ_th)/θ0² · C0·exp(−((θ − θ_th)/θ0)²)
//!   C″(θ) = (4u² − 2)/θ0² · C0·exp(−u²),   u = (θ − θ_th)/θ0
//!   ```
//!
//! - **Logistic gain** of the case-B comb (Eq. 74–75, the CombSensor's `profile = 2`): the readout
//!   gain ĥ = N_g·(σ(N_θ·(θ − θ_th)) − ½) and C its integral with C(θ_th) = C0 + Cb
//!   ([`logistic`]);
//! - **Gaussian sums** with centres, `C = Cb + Σᵢ Cᵢ·exp(−((θ − cᵢ)/wᵢ)²)` ([`GaussianSum`]: the
//!   plants' MJCF profiles, the AMDM circuit's truth profile with a second, narrower Gaussian);
//! - **Quadratic** `C = a_s·θ² + b_s` (Eq. 85, the AMDM circuit's `profile = 2`).
//!
//! The case-C scanner filters evaluate their centred Gaussian through the prepared form
//! [`CentredGaussian`] (1/θ0² precomputed, the kernel moved between nearby angles without a libm
//! call).
//!
//! Each caller's floating-point order is kept (see [`gaussian`]): the FMU outputs are bit for bit
//! those the five separate implementations gave before this module replaced them.
use serde::{Deserialize, Serialize};

pub mod gaussian;
pub mod logistic;

pub use gaussian::{
    exp_poly, exp_poly_with, exp_series, exp_series_with, CentredGaussian, GaussianSum, GaussianTerm, EXP_POLY_RANGE,
    EXP_SERIES_RANGE, MAX_TERMS,
};
pub use logistic::{ln_cosh, logistic_gain, logistic_gain_integral, logistic_gain_slope};

/// A capacitance profile C(θ) of comb electrodes (module doc). All fields SI.
///
/// The first two variants are the case-B comb profiles with a maximum at the threshold angle (a
/// serialized state of this type from before the other variants existed reads back unchanged).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum CapacitanceProfile {
    /// C = C0·exp(−((θ − θ_th)/θ0)²) + Cb.
    Gaussian {
        /// Peak capacitance above the bias, C0 \[F\].
        c0: f64,
        /// Angular width θ0 \[rad\] (> 0).
        theta0: f64,
        /// Capacitance bias Cb \[F\].
        cb: f64,
        /// Threshold angle θ_th \[rad\] (the maximum).
        theta_th: f64,
    },
    /// Logistic gain ĥ = N_g·(σ(N_θ·(θ − θ_th)) − ½) of Eq. 74, C from its integral (Eq. 75)
    /// with C(θ_th) = C0 + Cb.
    Logistic {
        /// Gain normalisation N_g \[V·s/rad\]; ĥ saturates at ±N_g/2.
        n_g: f64,
        /// Angle normalisation N_θ \[1/rad\] (absolute; see [`logistic`]).
        n_theta: f64,
        /// Threshold angle θ_th \[rad\].
        theta_th: f64,
        /// C0 \[F\]: with Cb, the peak capacitance C0 + Cb at θ_th.
        c0: f64,
        /// Cb \[F\].
        cb: f64,
        /// Transimpedance feedback resistance R_s \[Ω\] (10 MΩ in Table 4.2).
        r_s: f64,
        /// Electrode bias V_bias \[V\] (10 V in Table 4.2).
        v_bias: f64,
    },
    /// Cb + a sum of Gaussians with centres.
    Sum(GaussianSum),
    /// C = a_s·θ² + b_s.
    Quadratic {
        /// Curvature a_s \[F/rad²\].
        a_s: f64,
        /// Value at θ = 0, b_s \[F\].
        b_s: f64,
    },
}

impl CapacitanceProfile {
    /// (C \[F\], dC/dθ \[F/rad\]) at θ, as [`eval2`](Self::eval2) computes them.
    #[inline]
    pub fn eval(&self, theta: f64) -> (f64, f64) {
        match *self {
            CapacitanceProfile::Gaussian { c0, theta0, cb, theta_th } => {
                let (g, d1) = GaussianTerm { amplitude: c0, center: theta_th, width: theta0 }.eval(theta);
                (g + cb, d1)
            }
            CapacitanceProfile::Logistic { n_g, n_theta, theta_th, c0, cb, r_s, v_bias } => {
                let (x, k) = (theta - theta_th, 1.0 / (r_s * v_bias));
                (c0 + cb - k * logistic_gain_integral(n_g, n_theta, x), -k * logistic_gain(n_g, n_theta, x))
            }
            CapacitanceProfile::Sum(ref s) => s.eval(theta),
            CapacitanceProfile::Quadratic { a_s, b_s } => (a_s * theta * theta + b_s, 2.0 * a_s * theta),
        }
    }

    /// (C, dC/dθ, d²C/dθ²) at θ — the curvature is what a full EKF Jacobian of
    /// y = h_cap(θ)·ω needs (∂y/∂θ = −R_s·V_bias·C″·ω).
    ///
    /// Gaussian: [`GaussianTerm::eval2`] plus Cb. Logistic: C = C0 + Cb − ∫ĥ/(R_s·V_bias),
    /// C′ = −ĥ/(R_s·V_bias), C″ = −ĥ′/(R_s·V_bias). Sum: [`GaussianSum::eval2`]. Quadratic:
    /// `((a_s·θ)·θ + b_s, (2a_s)·θ, 2a_s)`.
    #[inline]
    pub fn eval2(&self, theta: f64) -> (f64, f64, f64) {
        match *self {
            CapacitanceProfile::Gaussian { c0, theta0, cb, theta_th } => {
                let (g, d1, d2) = GaussianTerm { amplitude: c0, center: theta_th, width: theta0 }.eval2(theta);
                (g + cb, d1, d2)
            }
            CapacitanceProfile::Logistic { n_g, n_theta, theta_th, r_s, v_bias, .. } => {
                let (c, d1) = self.eval(theta);
                (c, d1, -(1.0 / (r_s * v_bias)) * logistic_gain_slope(n_g, n_theta, theta - theta_th))
            }
            CapacitanceProfile::Sum(ref s) => s.eval2(theta),
            CapacitanceProfile::Quadratic { a_s, .. } => {
                let (c, d1) = self.eval(theta);
                (c, d1, 2.0 * a_s)
            }
        }
    }

    /// The threshold angle θ_th of a comb profile, where C is maximal and dC/dθ = 0; NaN for the
    /// sums and the quadratic, which have none.
    pub fn theta_th(&self) -> f64 {
        match *self {
            CapacitanceProfile::Gaussian { theta_th, .. } | CapacitanceProfile::Logistic { theta_th, .. } => theta_th,
            CapacitanceProfile::Sum(_) | CapacitanceProfile::Quadratic { .. } => f64::NAN,
        }
    }

    /// Checks that every field is finite and the profile is well posed (θ0 > 0; R_s·V_bias ≠ 0;
    /// a sum's terms as [`GaussianSum::new`] requires). A comb profile has its maximum at θ_th
    /// when C0 > 0 (Gaussian) or N_g·N_θ > 0 (logistic); other signs are accepted (a minimum at
    /// θ_th).
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            CapacitanceProfile::Gaussian { c0, theta0, cb, theta_th } => {
                if ![c0, theta0, cb, theta_th].iter().all(|v| v.is_finite()) {
                    return Err(format!(
                        "Gaussian comb profile needs finite C0, theta0, Cb, theta_th; got {c0}, {theta0}, {cb}, {theta_th}"
                    ));
                }
                if theta0 <= 0.0 {
                    return Err(format!("Gaussian comb profile needs theta0 > 0, got {theta0}"));
                }
                Ok(())
            }
            CapacitanceProfile::Logistic { n_g, n_theta, theta_th, c0, cb, r_s, v_bias } => {
                if ![n_g, n_theta, theta_th, c0, cb, r_s, v_bias].iter().all(|v| v.is_finite()) {
                    return Err(format!(
                        "logistic comb profile needs finite N_g, N_theta, theta_th, C0, Cb, R_s, V_bias; got {n_g}, {n_theta}, {theta_th}, {c0}, {cb}, {r_s}, {v_bias}"
                    ));
                }
                if r_s * v_bias == 0.0 {
                    return Err(format!(
                        "logistic comb profile needs R_s·V_bias ≠ 0, got R_s = {r_s}, V_bias = {v_bias}"
                    ));
                }
                Ok(())
            }
            CapacitanceProfile::Sum(ref s) => GaussianSum::new(s.cb(), s.terms()).map(|_| ()),
            CapacitanceProfile::Quadratic { a_s, b_s } => {
                if a_s.is_finite() && b_s.is_finite() {
                    Ok(())
                } else {
                    Err(format!("quadratic profile needs finite a_s, b_s; got {a_s}, {b_s}"))
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
