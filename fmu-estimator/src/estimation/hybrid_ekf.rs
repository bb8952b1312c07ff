//! Hybrid EKF of case B: continuous capacitive sensing fused with intermittent threshold-crossing
//! angle measurements (dissertation §4.3, Eq. 66–71, Table 4.1; SPEC §5.1–5.4). Pure math, static
//! sizes, no allocation per step.
//!
//! # Process model (Eq. 66–70)
//!
//! ```text
//! J·θ̈ + b·θ̇ + k·θ = τ(θ, V) = ½·dC_dr/dθ·V²,    C_dr(θ) = Cdr0·exp(−(θ/θ0_dr)²)
//! θ̈ = −ωn²·θ − 2ζωn·θ̇ + a(θ, V),    a = τ/J = −θ·Cdr0·e^{−(θ/θ0_dr)²}·V² / (J·θ0_dr²)
//! ```
//!
//! discretised per sample, with the drive acceleration a evaluated at the posterior angle and the
//! drive voltage of the sample held over it, in one of two ways ([`Discretisation`]):
//!
//! ```text
//! x_{k+1} = Φ·x_k + Γ·a(θ_k, V_k) + w_k,    G = ∂x_{k+1}/∂x_k = Φ + Γ·[∂a/∂θ, 0]
//! ForwardEuler (Eq. 70, the default, SPEC §7):  Φ = [[1, Ts], [−ωn²·Ts, 1 − 2ζωn·Ts]],  Γ = [0, Ts]ᵀ
//! ExactLinear:  Φ = e^{A·Ts},  Γ = ∫₀^Ts e^{A·s} ds·[0, 1]ᵀ   (A = [[0, 1], [−ωn², −2ζωn]])
//! ```
//!
//! w_k ~ N(0, diag(Q_θ, Q_ω)) per sample. Forward Euler is what the dissertation wrote; note that
//! its transition has det Φ = 1 − 2ζωn·Ts + ωn²·Ts², i.e. a numerical *anti*-damping of ωn²·Ts/2
//! (15.4 /s at ωn = 2π·624.6, Ts = 2 µs) against the physical ζωn = 25.9 /s: free decay in the
//! model is 2.5× slower than in the device. `ExactLinear` (via [`super::stage_ekf::zoh`], the
//! same Van Loan exponential as case A) is exact for the free oscillation after the power cut-off
//! at the same cost per step. The tests quantify both.
//!
//! # Measurements (Eq. 71, Table 4.1)
//!
//! ```text
//! y_cap = h_cap(θ)·ω + v,   h_cap(θ) = −R_s·V_bias·dC_s/dθ,   v ~ N(0, R_cap)
//! no detection:  Y = y_cap,          H = [0, h_cap(θ̂⁻)],                  R = R_cap
//! detection:     Y = [θ_th, y_cap],  H = [[1, 0], [0, h_cap(θ̂⁻)]],       R = diag(R_θ,th, R_cap)
//! ```
//!
//! (the pseudo-linear H of Table 4.1: `H·x̂⁻` is the predicted measurement). The two rows are
//! fused as sequential scalar Joseph updates, both linearised at x̂⁻ — algebraically the joint
//! update of Table 4.1 (tested). [`CrossingFusion::SubSample`] optionally uses the detector's
//! sub-sample fraction: the crossing is at t_c = (k + frac)·Ts, so θ(t_c) ≈ θ_k + ω_k·frac·Ts =
//! θ_th, i.e. the angle row becomes H = \[1, frac·Ts\] (still linear and exact to first order).
//!
//! # The angle a detection measures ([`CrossingModel`])
//!
//! Table 4.1 takes the detected instant to be the instant θ = θ_th ([`CrossingModel::Threshold`]).
//! The DOG detector finds the steepest rise of y_cap, which lies at θ_th only for a symmetric
//! edge (module doc of [`super::dog`]): along a free oscillation of amplitude A,
//! θ̇² = ωn²·(A² − θ²) and θ̈ = −ωn²·θ, so
//!
//! ```text
//! ẏ = h′(θ)·θ̇² + h(θ)·θ̈ = ωn²·[h′(θ)·(A² − θ²) − h(θ)·θ]      (the same in both directions)
//! ```
//!
//! whose maximum near θ_th is the root of F(θ) = h″·(A² − θ²) − 3θ·h′ − h — for the Gaussian
//! profile and θ_th ≠ 0 it is θ_th − 3θ_th/(4 + 6A²/θ0²) to first order (−0.63 mrad at A = 0.15
//! rad, θ0 = 0.1 rad; −2.6 mrad at 0.02 rad). [`CrossingModel::PeakSlope`] fuses that angle,
//! computed from the estimator's own sensor model at the a-priori amplitude
//! A = √(θ̂⁻² + (ω̂⁻/ωn)²) (a model-based correction of the bias, not a fitted constant; the
//! residual — the smoothing of the kernel, the drive-free assumption — is what R_θ,th from
//! detection-error statistics then contains). The angle row is still H = \[1, 0\] (or
//! \[1, frac·Ts\]): the amplitude dependence of the predicted angle is weak and is not
//! linearised.
//!
//! A NaN y_cap is missing: its row is skipped (a detection in that sample is still fused) and
//! counted. A non-finite drive or an infinite y_cap is an error value.
//!
//! # One sample
//!
//! Sample k consumes v_k and y_k at t_k: `x̂⁻(t_k) ──update(y_k [, θ_th])──► x̂⁺(t_k)
//! ──predict(v_k)──► x̂⁻(t_{k+1})` (as in case A; Table 4.1 writes the prediction first).
//!
//! # Late detections, fused at the crossing instant ([`HybridEkf`])
//!
//! The causal detector ([`super::dog::StreamingDog`]) reports the crossing at sample c when it
//! consumes sample k = c + L (L = ⌊w/2⌋, fixed). The filter keeps a ring of the last L + 1
//! samples — drive, y_cap and the a-priori estimate — and on a detection re-runs the filter from
//! x̂⁻(t_c): the update at c now includes θ_th, then c + 1 … k − 1 with their stored inputs, then
//! sample k as usual, overwriting the stored a-priori estimates. Every Jacobian is re-evaluated
//! along the new trajectory, so the result is exactly (bit for bit, tested to 1e-12) what a filter
//! that had been told the detection at sample c in advance computes ([`filter_offline`]). Cost:
//! L extra steps per detection (two per period of motion: at w = 400 and 800 samples per period,
//! ≈ ½ extra step per sample on average); the ring and a scratch buffer of the same size are
//! allocated once. `hybrid = false` runs the same detector (its detections are reported, not
//! fused) and is the plain EKF on the same data.
//!
//! # What the tests find on synthetic power-cut-off records (80 ms free decay from 0.15 rad)
//!
//! With the model known to the filter, fusing the DOG detections changes θ RMSE by 0–1 % (at σ_n
//! and 10·σ_n, either discretisation): their angle error (2.8 mrad rms at σ_n, mostly the bias
//! described in [`super::dog`]) is several times the plain EKF's own θ error (0.24 mrad with
//! `ExactLinear`, 0.52 mrad with Eq. 70), so the optimal gain all but ignores them. With accurate
//! crossings (the true instants, sub-sample fusion) HYB gains 7–19 % at σ_n and 14–43 % at
//! 10·σ_n overall, 60–86 % in the 50 samples after each crossing. Forward Euler costs 2–7× in θ
//! RMSE against `ExactLinear` on the same data.
//!
//! # Errors
//!
//! Constructors return `Err(String)` naming the value. A step returns [`EkfError`]: an invalid
//! input (non-finite drive, infinite y_cap) changes nothing; a numerical failure (innovation
//! variance, non-finite or non-positive-definite covariance) happens after the detector consumed
//! the sample, so the filter then refuses every further step with the same error until
//! [`HybridEkf::reset`] (the FMU treats it as terminal).
#![allow(non_snake_case)]

use nalgebra::{Matrix2, RowVector2, Vector2};
use serde::{Deserialize, Serialize};

use super::dog::{Detection, DogDesign, StreamingDog};
use super::stage_ekf::{zoh, StageParams};
use super::{check_estimate, scalar_update_joseph, EkfError, StateAndCovariance};
use crate::sensing::comb::CombProfile;

/// State \[θ rad, ω rad/s\] and its covariance.
pub type Estimate = StateAndCovariance<2>;

// ---------------------------------------------------------------------------------------------
// Process model
// ---------------------------------------------------------------------------------------------

/// The scanner's tilt mode and its electrostatic drive (SPEC §3.5, §5.1). SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerParams {
    /// natural frequency ωn \[rad/s\] (2π·624.6 identified)
    pub omega_n: f64,
    /// damping ratio ζ (0.0066 identified)
    pub zeta: f64,
    /// moment of inertia J \[kg·m²\]
    pub J: f64,
    /// peak drive capacitance Cdr0 \[F\]
    pub cdr0: f64,
    /// angular width of the drive capacitance θ0_dr \[rad\]
    pub theta0_dr: f64,
}

impl ScannerParams {
    fn validate(&self) -> Result<(), String> {
        if !(self.omega_n > 0.0 && self.omega_n.is_finite()) {
            return Err(format!(
                "omega_n = {:e} rad/s must be positive and finite",
                self.omega_n
            ));
        }
        if !(self.zeta >= 0.0 && self.zeta.is_finite()) {
            return Err(format!(
                "zeta = {:e} must be non-negative and finite",
                self.zeta
            ));
        }
        if !(self.J > 0.0 && self.J.is_finite()) {
            return Err(format!(
                "J = {:e} kg.m2 must be positive and finite",
                self.J
            ));
        }
        if !self.cdr0.is_finite() {
            return Err(format!("Cdr0 = {:e} F must be finite", self.cdr0));
        }
        if !(self.theta0_dr > 0.0 && self.theta0_dr.is_finite()) {
            return Err(format!(
                "theta0_dr = {:e} rad must be positive and finite",
                self.theta0_dr
            ));
        }
        Ok(())
    }

    /// Drive acceleration a = τ/J = dC_dr/dθ·V²/(2J) \[rad/s²\] and ∂a/∂θ \[1/s²\] at (θ, V):
    /// with u = θ/θ0_dr, e = Cdr0·e^{−u²}: dC_dr/dθ = −2u·e/θ0_dr, d²C_dr/dθ² = (4u² − 2)·e/θ0_dr².
    #[inline]
    pub fn drive_acceleration(&self, theta: f64, v: f64) -> (f64, f64) {
        if v == 0.0 {
            return (0.0, 0.0);
        }
        let t0 = self.theta0_dr;
        let u = theta / t0;
        let e = self.cdr0 * (-u * u).exp();
        let k = v * v / (2.0 * self.J);
        (
            k * (-2.0 * u * e / t0),
            k * ((4.0 * u * u - 2.0) * e / (t0 * t0)),
        )
    }
}

/// How the tilt dynamics are discretised per sample (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Discretisation {
    /// Eq. 70 literally (explicit Euler), as SPEC §7 prescribes for case B.
    #[default]
    ForwardEuler,
    /// Exact exponential of the linear part; drive acceleration held over the sample.
    ExactLinear,
}

/// The discrete process model `x_{k+1} = Φ·x_k + Γ·a(θ_k, V_k) + w_k`. The parameters that Φ
/// and Γ are computed from are fixed at construction; the process noise may be retuned (≥ 0).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProcessModel {
    params: ScannerParams,
    Ts: f64,
    scheme: Discretisation,
    /// process noise variance of θ per sample \[rad²\] (≥ 0)
    pub Q_theta: f64,
    /// process noise variance of ω per sample \[(rad/s)²\] (≥ 0)
    pub Q_omega: f64,
    Phi: Matrix2<f64>,
    Gamma: Vector2<f64>,
}

impl ProcessModel {
    pub fn new(
        params: ScannerParams,
        Ts: f64,
        Q_theta: f64,
        Q_omega: f64,
        scheme: Discretisation,
    ) -> Result<Self, String> {
        params.validate()?;
        if !(Ts > 0.0 && Ts.is_finite()) {
            return Err(format!("Ts = {Ts:e} s must be positive and finite"));
        }
        for (name, q) in [("Q_theta", Q_theta), ("Q_omega", Q_omega)] {
            if !(q >= 0.0 && q.is_finite()) {
                return Err(format!("{name} = {q:e} must be non-negative and finite"));
            }
        }
        let (w, z) = (params.omega_n, params.zeta);
        let (Phi, Gamma) = match scheme {
            Discretisation::ForwardEuler => (
                Matrix2::new(1.0, Ts, -w * w * Ts, 1.0 - 2.0 * z * w * Ts),
                Vector2::new(0.0, Ts),
            ),
            Discretisation::ExactLinear => {
                let d = zoh(
                    &StageParams {
                        omega_n: w,
                        zeta: z,
                        b_c: 1.0,
                    },
                    Ts,
                )?;
                (d.Phi, d.Gamma)
            }
        };
        Ok(ProcessModel {
            params,
            Ts,
            Q_theta,
            Q_omega,
            scheme,
            Phi,
            Gamma,
        })
    }

    pub fn params(&self) -> &ScannerParams {
        &self.params
    }
    /// Sample period \[s\].
    pub fn Ts(&self) -> f64 {
        self.Ts
    }
    pub fn scheme(&self) -> Discretisation {
        self.scheme
    }
    /// Φ of the linear part.
    pub fn Phi(&self) -> &Matrix2<f64> {
        &self.Phi
    }
    /// Γ (response to a unit acceleration held over the sample).
    pub fn Gamma(&self) -> &Vector2<f64> {
        &self.Gamma
    }

    /// `g(x, V)` and its Jacobian `G = ∂g/∂x`.
    #[inline]
    pub fn transition(&self, x: &Vector2<f64>, v: f64) -> (Vector2<f64>, Matrix2<f64>) {
        let (a, da) = self.params.drive_acceleration(x[0], v);
        let g = self.Phi * x + self.Gamma * a;
        let mut G = self.Phi;
        G[(0, 0)] += self.Gamma[0] * da;
        G[(1, 0)] += self.Gamma[1] * da;
        (g, G)
    }

    /// `x⁻ = g(x̂⁺, V)`, `P⁻ = G·P⁺·Gᵀ + diag(Q_θ, Q_ω)` (Table 4.1 step 1).
    #[inline]
    pub fn predict(&self, est: &Estimate, v: f64) -> Estimate {
        let (x, G) = self.transition(&est.x, v);
        let mut P = G * est.P * G.transpose();
        P[(0, 0)] += self.Q_theta;
        P[(1, 1)] += self.Q_omega;
        let off = 0.5 * (P[(0, 1)] + P[(1, 0)]);
        P[(0, 1)] = off;
        P[(1, 0)] = off;
        Estimate { x, P }
    }
}

// ---------------------------------------------------------------------------------------------
// Measurement model
// ---------------------------------------------------------------------------------------------

/// The comb sensor as the estimator models it (SPEC §3.5: same names as CombSensor).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CombSensorModel {
    pub profile: CombProfile,
    /// feedback resistance R_s \[Ω\]
    pub r_s: f64,
    /// electrode bias V_bias \[V\]
    pub v_bias: f64,
    /// variance of the y_cap noise \[V²\]
    pub R_cap: f64,
    /// variance of the threshold-angle measurement \[rad²\]
    pub R_theta_th: f64,
}

impl CombSensorModel {
    pub fn new(
        profile: CombProfile,
        r_s: f64,
        v_bias: f64,
        R_cap: f64,
        R_theta_th: f64,
    ) -> Result<Self, String> {
        profile.validate()?;
        if !((r_s * v_bias).is_finite() && r_s * v_bias != 0.0) {
            return Err(format!(
                "R_s = {r_s:e} ohm and V_bias = {v_bias:e} V must be finite and non-zero"
            ));
        }
        for (name, r) in [("R_cap", R_cap), ("R_theta_th", R_theta_th)] {
            if !(r > 0.0 && r.is_finite()) {
                return Err(format!("{name} = {r:e} must be positive and finite"));
            }
        }
        Ok(CombSensorModel {
            profile,
            r_s,
            v_bias,
            R_cap,
            R_theta_th,
        })
    }

    /// h_cap(θ) = −R_s·V_bias·dC_s/dθ \[V·s/rad\] (Eq. 71).
    #[inline]
    pub fn h_cap(&self, theta: f64) -> f64 {
        -self.r_s * self.v_bias * self.profile.eval(theta).1
    }

    /// The threshold angle θ_th \[rad\] (the value of the angle measurement).
    pub fn theta_th(&self) -> f64 {
        self.profile.theta_th()
    }

    /// The angle at which the noise-free y_cap of a free oscillation of amplitude `amp` has its
    /// steepest rise (module doc): the root near θ_th of
    /// `F(θ) = h″(θ)·(A² − θ²) − 3θ·h′(θ) − h(θ)` (the derivative of ẏ/ωn² = h′·(A² − θ²) − h·θ),
    /// by the secant method from θ_th and 0.75·θ_th (h″ by a central difference of h′ with
    /// δ = 1e-7 rad). Returns θ_th if A ≤ 2|θ_th|, if the iteration does not converge to a point
    /// within A/2 of θ_th, or if anything is not finite. O(1), no allocation.
    pub fn detection_angle(&self, amp: f64) -> f64 {
        let th = self.theta_th();
        if !(amp.is_finite() && amp > 2.0 * th.abs()) {
            return th;
        }
        let k = -self.r_s * self.v_bias;
        let a2 = amp * amp;
        let d = 1e-7;
        let F = |t: f64| {
            let (_, c1, c2) = self.profile.eval2(t);
            let h2 = k * (self.profile.eval2(t + d).2 - self.profile.eval2(t - d).2) / (2.0 * d);
            h2 * (a2 - t * t) - 3.0 * t * k * c2 - k * c1
        };
        let (mut t0, mut t1) = (th, if th != 0.0 { 0.75 * th } else { 1e-6 });
        let (mut f0, mut f1) = (F(t0), F(t1));
        for _ in 0..30 {
            if f1 == f0 || !(f0.is_finite() && f1.is_finite()) {
                break;
            }
            let t2 = t1 - f1 * (t1 - t0) / (f1 - f0);
            t0 = t1;
            f0 = f1;
            t1 = t2;
            f1 = F(t1);
            if (t1 - t0).abs() <= 1e-13 + 1e-10 * t1.abs() {
                break;
            }
        }
        if t1.is_finite() && (t1 - th).abs() < 0.5 * amp {
            t1
        } else {
            th
        }
    }
}

/// Which angle row a detection contributes (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum CrossingFusion {
    /// Table 4.1: θ_k = θ_th at the crossing's sample, H = \[1, 0\].
    #[default]
    AtSample,
    /// θ_k + ω_k·frac·Ts = θ_th with the detector's sub-sample fraction, H = \[1, frac·Ts\].
    SubSample,
}

/// What one measurement update did.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct UpdateInfo {
    /// NIS summed over the fused rows (= νᵀ·S⁻¹·ν of the joint update)
    pub nis: f64,
    /// the y_cap row was fused
    pub fused_y: bool,
    /// a threshold crossing was fused
    pub fused_theta: bool,
    /// y_cap was NaN (skipped)
    pub skipped_nan: bool,
}

/// Which angle a detection is taken to measure (module doc, "The angle a detection measures").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum CrossingModel {
    /// Table 4.1: the detected instant is the instant the angle equals θ_th.
    #[default]
    Threshold,
    /// The detected instant is where the noise-free dy_cap/dt of a free oscillation of the
    /// a-priori amplitude peaks ([`CombSensorModel::detection_angle`]); = θ_th for a symmetric edge.
    PeakSlope,
}

/// Process and measurement model; no state of its own.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThresholdModel {
    pub process: ProcessModel,
    pub sensor: CombSensorModel,
    pub fusion: CrossingFusion,
    #[serde(default)]
    pub crossing: CrossingModel,
}

impl ThresholdModel {
    /// The model with Table 4.1's crossing angle θ_th ([`CrossingModel::Threshold`]).
    pub fn new(process: ProcessModel, sensor: CombSensorModel, fusion: CrossingFusion) -> Self {
        ThresholdModel {
            process,
            sensor,
            fusion,
            crossing: CrossingModel::Threshold,
        }
    }

    /// The same model with another crossing-angle model.
    pub fn with_crossing(mut self, crossing: CrossingModel) -> Self {
        self.crossing = crossing;
        self
    }

    /// The angle a detection at the a-priori state `x` measures \[rad\].
    #[inline]
    pub fn crossing_angle(&self, x: &Vector2<f64>) -> f64 {
        match self.crossing {
            CrossingModel::Threshold => self.sensor.theta_th(),
            CrossingModel::PeakSlope => {
                let wn = self.process.params().omega_n;
                let a2 = x[0] * x[0] + (x[1] / wn) * (x[1] / wn);
                self.sensor.detection_angle(a2.sqrt())
            }
        }
    }

    /// Table 4.1 steps 2–4 at one sample: `crossing = Some(frac)` if a threshold crossing is
    /// fused here (at `index + frac`). Returns the posterior, checked finite and positive definite.
    #[inline]
    pub fn update(
        &self,
        prior: &Estimate,
        y: f64,
        crossing: Option<f64>,
    ) -> Result<(Estimate, UpdateInfo), EkfError> {
        if y.is_infinite() {
            return Err(EkfError::InfiniteMeasurement {
                what: "y_cap",
                value: y,
            });
        }
        let x0 = prior.x;
        let mut est = *prior;
        let mut info = UpdateInfo::default();
        if let Some(frac) = crossing {
            let H = match self.fusion {
                CrossingFusion::AtSample => RowVector2::new(1.0, 0.0),
                CrossingFusion::SubSample => RowVector2::new(1.0, frac * self.process.Ts),
            };
            let nu = self.crossing_angle(&x0) - (H * x0)[(0, 0)];
            let (e, nis) =
                scalar_update_joseph(&est, &H, nu, self.sensor.R_theta_th, "threshold crossing")?;
            est = e;
            info.nis += nis;
            info.fused_theta = true;
        }
        if y.is_nan() {
            info.skipped_nan = true;
        } else {
            let h = self.sensor.h_cap(x0[0]);
            if !h.is_finite() {
                return Err(EkfError::OutsideMeasurementDomain {
                    what: "y_cap",
                    value: x0[0],
                });
            }
            let H = RowVector2::new(0.0, h);
            // innovation of the row linearised at x̂⁻, evaluated at the running estimate
            let nu = y - h * x0[1] - (H * (est.x - x0))[(0, 0)];
            let (e, nis) = scalar_update_joseph(&est, &H, nu, self.sensor.R_cap, "y_cap")?;
            est = e;
            info.nis += nis;
            info.fused_y = true;
        }
        if info.fused_y || info.fused_theta {
            check_estimate(&est, "the measurement update")?;
        }
        Ok((est, info))
    }

    /// One sample: update at t_k, then predict to t_{k+1} with the drive `v` held. Returns
    /// (x̂⁺(t_k), x̂⁻(t_{k+1}), what the update did).
    #[inline]
    pub fn step(
        &self,
        prior: &Estimate,
        v: f64,
        y: f64,
        crossing: Option<f64>,
    ) -> Result<(Estimate, Estimate, UpdateInfo), EkfError> {
        if !v.is_finite() {
            return Err(EkfError::InfiniteMeasurement {
                what: "v_drive",
                value: v,
            });
        }
        let (post, info) = self.update(prior, y, crossing)?;
        let next = self.process.predict(&post, v);
        check_estimate(&next, "the prediction")?;
        Ok((post, next, info))
    }
}

/// The reference: the filter run over a whole record, told every crossing (sorted by index) at
/// its sample in advance. Element k is (x̂⁺(t_k), x̂⁻(t_{k+1})).
pub fn filter_offline(
    model: &ThresholdModel,
    init: &Estimate,
    v: &[f64],
    y: &[f64],
    crossings: &[Detection],
) -> Result<Vec<(Estimate, Estimate)>, EkfError> {
    let n = v.len().min(y.len());
    let mut out = Vec::with_capacity(n);
    let mut est = *init;
    let mut next_c = 0;
    for k in 0..n {
        while next_c < crossings.len() && crossings[next_c].index < k as u64 {
            next_c += 1; // a crossing before the record (or a duplicate) is ignored
        }
        let fix = if next_c < crossings.len() && crossings[next_c].index == k as u64 {
            next_c += 1;
            Some(crossings[next_c - 1].frac)
        } else {
            None
        };
        let (post, next, _) = model.step(&est, v[k], y[k], fix)?;
        out.push((post, next));
        est = next;
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// The streaming hybrid filter
// ---------------------------------------------------------------------------------------------

/// What one [`HybridEkf::step`] produced.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepOutput {
    /// x̂⁺(t_k): every measurement up to sample k and every crossing known by now
    pub posterior: Estimate,
    /// x̂⁻(t_{k+1}): the prediction to the next sample (a co-simulation output "at t + h")
    pub prior_next: Estimate,
    /// the crossing the detector reported at this sample (at sample `index` = k − latency)
    pub detection: Option<Detection>,
    /// the detection was fused (re-filtered from its crossing sample); false if `hybrid = false`
    pub fused: bool,
    /// the update at sample k
    pub info: UpdateInfo,
    /// samples re-filtered in this step (0 or the latency)
    pub refiltered: usize,
}

/// Counters since construction or [`HybridEkf::reset`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Counters {
    /// samples consumed
    pub samples: u64,
    /// NaN y_cap samples (skipped by the filter, held by the detector)
    pub missing_y: u64,
    /// crossings reported by the detector
    pub detections: u64,
    /// crossings fused
    pub fused: u64,
    /// filter steps re-run for late fusion
    pub refiltered_steps: u64,
}

/// Detector + hybrid EKF with late fusion at the crossing instant (module doc).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HybridEkf {
    model: ThresholdModel,
    hybrid: bool,
    detector: StreamingDog,
    init: Estimate,
    /// x̂⁻ at the next sample to consume
    prior: Estimate,
    /// ring of the last L + 1 samples: drive, y_cap, a-priori estimate (index k & mask)
    hist_v: Box<[f64]>,
    hist_y: Box<[f64]>,
    hist_prior: Box<[Estimate]>,
    mask: u64,
    /// re-filtered a-priori estimates before they are committed
    scratch: Box<[Estimate]>,
    counters: Counters,
    /// a numerical failure: further steps are refused until reset (part of a saved state: a
    /// restored failed filter refuses them with the same error)
    #[serde(with = "fault_serde")]
    fault: Option<EkfError>,
}

impl HybridEkf {
    /// The filter from `init` (x̂⁻ at the first sample), with a detector of `design`.
    pub fn new(
        model: ThresholdModel,
        design: DogDesign,
        init: Estimate,
        hybrid: bool,
    ) -> Result<Self, String> {
        check_estimate(&init, "initialisation").map_err(|e| format!("initial estimate: {e}"))?;
        let cap = (design.latency() + 1).next_power_of_two();
        let zero = Estimate::new(Vector2::zeros(), Matrix2::zeros());
        Ok(HybridEkf {
            model,
            hybrid,
            detector: StreamingDog::new(design),
            init,
            prior: init,
            hist_v: vec![0.0; cap].into_boxed_slice(),
            hist_y: vec![0.0; cap].into_boxed_slice(),
            hist_prior: vec![zero; cap].into_boxed_slice(),
            mask: (cap - 1) as u64,
            scratch: vec![zero; design.latency()].into_boxed_slice(),
            counters: Counters::default(),
            fault: None,
        })
    }

    /// Back to `init` (or the construction's initial estimate), detector and history cleared (the
    /// filter equals a new one).
    pub fn reset(&mut self, init: Option<Estimate>) -> Result<(), String> {
        if let Some(e) = init {
            check_estimate(&e, "initialisation").map_err(|e| format!("initial estimate: {e}"))?;
            self.init = e;
        }
        self.prior = self.init;
        self.detector.reset();
        let zero = Estimate::new(Vector2::zeros(), Matrix2::zeros());
        self.hist_v.fill(0.0);
        self.hist_y.fill(0.0);
        self.hist_prior.fill(zero);
        self.scratch.fill(zero);
        self.counters = Counters::default();
        self.fault = None;
        Ok(())
    }

    pub fn model(&self) -> &ThresholdModel {
        &self.model
    }
    pub fn hybrid(&self) -> bool {
        self.hybrid
    }
    pub fn detector(&self) -> &StreamingDog {
        &self.detector
    }
    /// x̂⁻ at the next sample.
    pub fn prior(&self) -> &Estimate {
        &self.prior
    }
    pub fn counters(&self) -> &Counters {
        &self.counters
    }
    /// Samples between a crossing and its fusion (⌊w/2⌋).
    pub fn latency(&self) -> usize {
        self.detector.design().latency()
    }
    /// The stored a-priori estimate of sample j, if it is still in the history ring.
    pub fn history_prior(&self, j: u64) -> Option<Estimate> {
        let k = self.counters.samples;
        (j < k && k - j <= self.mask).then(|| self.hist_prior[(j & self.mask) as usize])
    }

    /// The latched numerical failure, if any (every further step is refused with it).
    pub fn fault(&self) -> Option<EkfError> {
        self.fault
    }

    /// Crossing sample of the last detection that [`HybridEkf::step`] reported, if there was one
    /// and the detector still knows it (after a numerical failure at a sample with a detection,
    /// the detector has moved on to the unreported one: `None`).
    pub fn last_reported_crossing(&self) -> Option<u64> {
        self.detector.last_crossing().filter(|_| !self.unreported_detection())
    }

    /// A numerical failure happened at a sample at which the detector reported a crossing: the
    /// detector counts it, the counters do not.
    fn unreported_detection(&self) -> bool {
        let newest = self.detector.samples().checked_sub(1 + self.latency() as u64);
        self.fault.is_some() && newest.is_some() && self.detector.last_crossing() == newest
    }

    /// Accepts a filter read back from untrusted bytes (a serialized FMU state), or says which
    /// field is wrong. `fresh` is the filter the parameters give (just constructed): the model,
    /// `hybrid`, the initial estimate, the detector's design and every size and mask must equal
    /// its. What evolves must be what [`HybridEkf::step`] can have left: the detector as
    /// [`StreamingDog::check_restored`] requires and one sample ahead of the counters exactly
    /// when a fault is latched (it consumed the failing sample); the prior a finite positive
    /// definite estimate; the history finite (y NaN only where counted as missing), zero where
    /// nothing has been written yet, its a-priori estimates positive definite, its y the
    /// detector's inputs where the detector still holds them; the scratch the estimates the
    /// last fusion committed to the history (zero before the first); the counters consistent
    /// with each other and with the detector (every detection fused if `hybrid`, `latency`
    /// re-filtered steps each, no more detections than the refractory time allows).
    pub fn check_restored(&self, fresh: &HybridEkf) -> Result<(), String> {
        use mems_core::state_check::{all_finite, ensure, same};
        same("model", &self.model, &fresh.model)?;
        same("hybrid", &self.hybrid, &fresh.hybrid)?;
        same("init", &self.init, &fresh.init)?;
        same("hist_v length", &self.hist_v.len(), &fresh.hist_v.len())?;
        same("hist_y length", &self.hist_y.len(), &fresh.hist_y.len())?;
        same("hist_prior length", &self.hist_prior.len(), &fresh.hist_prior.len())?;
        same("mask", &self.mask, &fresh.mask)?;
        same("scratch length", &self.scratch.len(), &fresh.scratch.len())?;
        self.detector.check_restored(&fresh.detector).map_err(|e| format!("detector: {e}"))?;
        self.prior.check_restored("prior")?;
        check_estimate(&self.prior, "restoring").map_err(|e| format!("prior: {e}"))?;
        let c = &self.counters;
        let (k, faulted) = (c.samples, self.fault.is_some());
        let n = self.detector.samples();
        ensure(n.checked_sub(faulted as u64) == Some(k), || {
            format!("counters.samples = {k} does not match the detector's {n} samples ({})", if faulted { "a fault is latched: one more" } else { "no fault: as many" })
        })?;
        // history: slots of samples k − cap … k − 1, zero before the first cap samples
        let cap = self.hist_v.len() as u64;
        let zero = Estimate::new(Vector2::zeros(), Matrix2::zeros());
        all_finite("hist_v", self.hist_v.iter())?;
        let mut nan_y = 0;
        for (i, ((&v, &y), e)) in self.hist_v.iter().zip(self.hist_y.iter()).zip(self.hist_prior.iter()).enumerate() {
            if (i as u64) < k {
                ensure(!y.is_infinite(), || format!("hist_y[{i}] = {y} is infinite"))?;
                nan_y += y.is_nan() as u64;
                e.check_restored(&format!("hist_prior[{i}]"))?;
                check_estimate(e, "restoring").map_err(|err| format!("hist_prior[{i}]: {err}"))?;
            } else {
                ensure(v == 0.0 && y.to_bits() == 0 && *e == zero, || {
                    format!("history slot {i} (v {v:e}, y {y:e}, prior {:?}) is not empty after {k} samples", e.x)
                })?;
            }
        }
        // counters
        let missing = self.detector.missing();
        ensure(c.missing_y <= missing && missing - c.missing_y <= faulted as u64 && nan_y <= c.missing_y, || {
            format!("counters.missing_y = {} does not match the detector's {missing} missing samples or the {nan_y} NaN in the history", c.missing_y)
        })?;
        let made = c.detections.checked_add(self.unreported_detection() as u64);
        ensure(made.is_some_and(|m| m <= self.detector.max_detections() && (m > 0) == self.detector.last_crossing().is_some()), || {
            format!("counters.detections = {} is not possible after {n} samples (at most {}; the detector's last crossing {:?})", c.detections, self.detector.max_detections(), self.detector.last_crossing())
        })?;
        let fused = if self.hybrid { c.detections } else { 0 };
        ensure(c.fused == fused, || format!("counters.fused = {} is not {fused} (hybrid = {}: every detection or none)", c.fused, self.hybrid))?;
        let steps = fused.checked_mul(self.latency() as u64);
        ensure(Some(c.refiltered_steps) == steps, || {
            format!("counters.refiltered_steps = {} is not the latency {} times counters.fused = {fused}", c.refiltered_steps, self.latency())
        })?;
        // the y of the history as the detector quantised it, while its first ring holds them
        for j in k.saturating_sub(cap)..k {
            let (y, q) = (self.hist_y[(j & self.mask) as usize], self.detector.input(j));
            if let Some(q) = q.filter(|_| !y.is_nan()) {
                let want = self.detector.quantised(y) as i128;
                ensure(q == want, || format!("hist_y[{}] = {y:e} (sample {j}) is not the detector's input {q} (it quantises to {want})", j & self.mask))?;
            }
        }
        // the scratch: the a-priori estimates the last fusion re-filtered (samples c + 1 … c + L),
        // committed to the history, which still holds those of samples k − cap … (all zero
        // before the first fusion; unknown after a failure in a re-filtering)
        let refiltering_failed = self.hybrid && self.unreported_detection();
        let last_fused = self.detector.last_crossing().filter(|_| c.fused > 0 && !refiltering_failed);
        for (i, e) in self.scratch.iter().enumerate() {
            e.check_restored(&format!("scratch[{i}]"))?;
            let want = match last_fused {
                Some(cf) => (cf + 1 + i as u64 + cap >= k).then(|| self.hist_prior[((cf + 1 + i as u64) & self.mask) as usize]),
                None => (!refiltering_failed).then_some(zero),
            };
            ensure(want.is_none_or(|w| w == *e), || format!("scratch[{i}] (x {:?}) is not the re-filtered estimate the history holds ({:?})", e.x, want.map(|w| w.x)))?;
        }
        Ok(())
    }

    /// Consumes sample k (drive `v` \[V\], `y` = y_cap \[V\]; NaN y is missing). See the module doc.
    pub fn step(&mut self, v: f64, y: f64) -> Result<StepOutput, EkfError> {
        if let Some(e) = self.fault {
            return Err(e);
        }
        if !v.is_finite() {
            return Err(EkfError::InfiniteMeasurement {
                what: "v_drive",
                value: v,
            });
        }
        if y.is_infinite() {
            return Err(EkfError::InfiniteMeasurement {
                what: "y_cap",
                value: y,
            });
        }
        let r = self.advance(v, y);
        if let Err(e) = r {
            self.fault = Some(e);
        }
        r
    }

    #[inline]
    fn advance(&mut self, v: f64, y: f64) -> Result<StepOutput, EkfError> {
        let k = self.counters.samples;
        let mask = self.mask;
        let detection = self.detector.push(y);
        let mut prior_k = self.prior;
        let mut refiltered = 0;
        let mut from = 0;
        // d.index = k − L by construction of the detector (the ring holds k − L … k − 1; the
        // check only fails for a corrupted state, which `check_restored` rejects); the
        // re-filtering runs L < the history's capacity steps, whatever the state says
        let late = detection.filter(|d| {
            self.hybrid && k.checked_sub(d.index) == Some(self.scratch.len() as u64) && (self.scratch.len() as u64) <= mask
        });
        debug_assert!(!self.hybrid || detection.is_none() || late.is_some());
        if let Some(d) = late {
            let c = d.index;
            let mut e = self.hist_prior[(c & mask) as usize];
            for (i, j) in (c..k).enumerate() {
                let at = (j & mask) as usize;
                let fix = if j == c { Some(d.frac) } else { None };
                let (_, next, _) = self.model.step(&e, self.hist_v[at], self.hist_y[at], fix)?;
                self.scratch[i] = next;
                e = next;
            }
            prior_k = e;
            refiltered = (k - c) as usize;
            from = c;
        }
        let (post, next, info) = self.model.step(&prior_k, v, y, None)?;
        // commit
        for i in 0..refiltered {
            self.hist_prior[((from + 1 + i as u64) & mask) as usize] = self.scratch[i];
        }
        let at = (k & mask) as usize;
        self.hist_v[at] = v;
        self.hist_y[at] = y;
        self.hist_prior[at] = prior_k;
        self.prior = next;
        let c = &mut self.counters;
        c.samples += 1;
        c.missing_y += info.skipped_nan as u64;
        c.detections += detection.is_some() as u64;
        c.fused += (refiltered > 0) as u64;
        c.refiltered_steps += refiltered as u64;
        Ok(StepOutput {
            posterior: post,
            prior_next: next,
            detection,
            fused: refiltered > 0,
            info,
            refiltered,
        })
    }
}

/// The latched fault of a saved state ([`EkfError`] holds `&'static str`s: they are saved by
/// name and read back as the names this module's steps use; any other name is refused).
mod fault_serde {
    use super::EkfError;
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Every name the steps of this module put into an error.
    const NAMES: [&str; 5] = ["v_drive", "y_cap", "threshold crossing", "the measurement update", "the prediction"];

    #[derive(Serialize, Deserialize)]
    enum Saved {
        InnovationVariance(String, f64),
        NonFinite(String),
        NotPositiveDefinite(String, f64, f64),
        OutsideMeasurementDomain(String, f64),
        InfiniteMeasurement(String, f64),
    }

    pub fn serialize<S: Serializer>(f: &Option<EkfError>, s: S) -> Result<S::Ok, S::Error> {
        f.map(|e| match e {
            EkfError::InnovationVariance { what, S } => Saved::InnovationVariance(what.into(), S),
            EkfError::NonFinite { after } => Saved::NonFinite(after.into()),
            EkfError::NotPositiveDefinite { after, min_diag, det } => Saved::NotPositiveDefinite(after.into(), min_diag, det),
            EkfError::OutsideMeasurementDomain { what, value } => Saved::OutsideMeasurementDomain(what.into(), value),
            EkfError::InfiniteMeasurement { what, value } => Saved::InfiniteMeasurement(what.into(), value),
        })
        .serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<EkfError>, D::Error> {
        let name = |s: String| {
            NAMES.iter().copied().find(|n| *n == s).ok_or_else(|| D::Error::custom(format!("fault: unknown name {s:?}")))
        };
        Option::<Saved>::deserialize(d)?
            .map(|f| {
                Ok(match f {
                    Saved::InnovationVariance(w, S) => EkfError::InnovationVariance { what: name(w)?, S },
                    Saved::NonFinite(a) => EkfError::NonFinite { after: name(a)? },
                    Saved::NotPositiveDefinite(a, min_diag, det) => EkfError::NotPositiveDefinite { after: name(a)?, min_diag, det },
                    Saved::OutsideMeasurementDomain(w, value) => EkfError::OutsideMeasurementDomain { what: name(w)?, value },
                    Saved::InfiniteMeasurement(w, value) => EkfError::InfiniteMeasurement { what: name(w)?, value },
                })
            })
            .transpose()
    }
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::synthetic::{self, R_S, SIGMA_N, THETA_TH, TS, V_BIAS};
    use crate::estimation::dog::{noise_gain, DogConfig};
    use mems_core::noise::Rng;
    use std::f64::consts::PI;

    const WN: f64 = 2.0 * PI * 624.6;
    const ZETA: f64 = 0.0066;
    /// Truth's torque disturbance per sample \[(rad/s)²\]: 0.88 mrad rms of driven motion in the
    /// stationary state (σ_θ² = Q_ω/Ts/(4ζωn³)); the filters are told this value.
    const Q_OMEGA: f64 = 2.5e-3;

    fn params() -> ScannerParams {
        // SPEC §5.1 feasible point: J = 1e-12 kg·m², 30 pF, θ0_dr = 0.2 rad
        ScannerParams {
            omega_n: WN,
            zeta: ZETA,
            J: 1e-12,
            cdr0: 30e-12,
            theta0_dr: 0.2,
        }
    }

    fn model(
        scheme: Discretisation,
        fusion: CrossingFusion,
        sigma_n: f64,
        R_th: f64,
    ) -> ThresholdModel {
        let p = ProcessModel::new(params(), TS, 0.0, Q_OMEGA, scheme).expect("process");
        let s = CombSensorModel::new(synthetic::profile(), R_S, V_BIAS, sigma_n * sigma_n, R_th)
            .expect("sensor");
        ThresholdModel::new(p, s, fusion)
    }

    fn dog(sigma_n: f64) -> DogDesign {
        let d0 = DogDesign::new(&DogConfig::new(400, 15.0, 0.0)).expect("design");
        let floor = 5.0 * sigma_n * noise_gain(&d0.effective_kernel());
        DogDesign::new(&DogConfig::new(400, 15.0, floor)).expect("design")
    }

    /// Closed-form Φ of the free oscillation (independent of `zoh`).
    fn phi_exact(Ts: f64) -> Matrix2<f64> {
        let s = ZETA * WN;
        let wd = WN * (1.0 - ZETA * ZETA).sqrt();
        let e = (-s * Ts).exp();
        let (sn, cs) = (wd * Ts).sin_cos();
        Matrix2::new(
            e * (cs + s * sn / wd),
            e * sn / wd,
            -WN * WN * e * sn / wd,
            e * (cs - s * sn / wd),
        )
    }

    /// Free oscillation after the cut-off: exact transition plus the torque disturbance.
    struct Record {
        theta: Vec<f64>,
        omega: Vec<f64>,
        v: Vec<f64>,
        y: Vec<f64>,
    }

    fn free_decay(n: usize, theta0: f64, sigma_n: f64, seed: u64) -> Record {
        let mut rng = Rng::new(seed);
        let F = phi_exact(TS);
        let mut x = Vector2::new(theta0, 0.0);
        let (mut th, mut om) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for _ in 0..n {
            th.push(x[0]);
            om.push(x[1]);
            x = F * x + Vector2::new(0.0, rng.gaussian(Q_OMEGA.sqrt()));
        }
        let (_, y) = synthetic::readout(&synthetic::profile(), &th, &om, sigma_n, &mut rng);
        Record {
            theta: th,
            omega: om,
            v: vec![0.0; n],
            y,
        }
    }

    fn initial(rec: &Record, seed: u64) -> Estimate {
        // from the reference at the start of the record (SPEC §6.6), with its uncertainty
        let mut rng = Rng::new(seed ^ 0x5EED);
        let P0 = Matrix2::new(1e-6, 0.0, 0.0, 1.0);
        Estimate::new(
            Vector2::new(
                rec.theta[0] + 1e-3 * rng.normal(),
                rec.omega[0] + rng.normal(),
            ),
            P0,
        )
    }

    fn run(f: &mut HybridEkf, rec: &Record) -> Vec<StepOutput> {
        rec.v
            .iter()
            .zip(&rec.y)
            .map(|(&v, &y)| f.step(v, y).expect("step"))
            .collect()
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for scheme in [Discretisation::ForwardEuler, Discretisation::ExactLinear] {
            let p = ProcessModel::new(params(), TS, 0.0, 0.0, scheme).expect("process");
            for &(th, om, v) in &[
                (0.05, 100.0, 40.0),
                (-0.13, -300.0, 60.0),
                (0.0, 10.0, 0.0),
                (0.3, 0.0, 25.0),
            ] {
                let x = Vector2::new(th, om);
                let (_, G) = p.transition(&x, v);
                for j in 0..2 {
                    let h = if j == 0 { 1e-6 } else { 1e-3 };
                    let mut dx = Vector2::zeros();
                    dx[j] = h;
                    let fd =
                        (p.transition(&(x + dx), v).0 - p.transition(&(x - dx), v).0) / (2.0 * h);
                    for i in 0..2 {
                        let scale = G.column(j).abs().max().max(1e-300);
                        assert!(
                            (fd[i] - G[(i, j)]).abs() <= 1e-7 * scale,
                            "{scheme:?} ({th},{om},{v}) G[{i}{j}] {} vs {}",
                            G[(i, j)],
                            fd[i]
                        );
                    }
                }
            }
            // the drive torque matches ½·dC/dθ·V² by a finite difference of C_dr
            let pr = params();
            let c = |t: f64| pr.cdr0 * (-(t / pr.theta0_dr).powi(2)).exp();
            let (a, _) = pr.drive_acceleration(0.07, 50.0);
            let fd = (c(0.07 + 1e-7) - c(0.07 - 1e-7)) / 2e-7 * 2500.0 / (2.0 * pr.J);
            assert!((a - fd).abs() < 1e-6 * a.abs(), "{a} vs {fd}");
        }
    }

    /// Over 80 ms of free decay from 0.15 rad: `ExactLinear` follows the closed form to 1e-9;
    /// forward Euler (Eq. 70) ends too large by the predicted factor e^{ωn²·Ts·t/2} (to 1 %):
    /// the numerical anti-damping of the module doc.
    #[test]
    fn discretisation_decay() {
        let n = 40_000;
        let exact = phi_exact(TS);
        let x0 = Vector2::new(0.15, 0.0);
        let energy = |x: &Vector2<f64>| (x[0] * x[0] + x[1] * x[1] / (WN * WN)).sqrt();
        let mut xe = x0;
        for _ in 0..n {
            xe = exact * xe;
        }
        for scheme in [Discretisation::ExactLinear, Discretisation::ForwardEuler] {
            let p = ProcessModel::new(params(), TS, 0.0, 0.0, scheme).expect("process");
            let mut x = x0;
            for _ in 0..n {
                x = p.transition(&x, 0.0).0;
            }
            let ratio = energy(&x) / energy(&xe);
            let t = n as f64 * TS;
            println!(
                "{scheme:?}: amplitude after {t} s = {:.5} rad, exact {:.5} rad, ratio {ratio:.4}",
                energy(&x),
                energy(&xe)
            );
            match scheme {
                Discretisation::ExactLinear => {
                    assert!((x - xe).abs().max() < 1e-9 * energy(&xe) * WN)
                }
                Discretisation::ForwardEuler => {
                    let predicted = (WN * WN * TS * t / 2.0).exp();
                    assert!(
                        (ratio / predicted - 1.0).abs() < 0.01,
                        "ratio {ratio} vs predicted {predicted}"
                    );
                }
            }
        }
    }

    /// The sequential scalar updates equal the joint update of Table 4.1 (K = P⁻Hᵀ(HP⁻Hᵀ + R)⁻¹,
    /// Joseph form) to 1e-12 relative, for both fusion modes; NaN y leaves only the angle row.
    #[test]
    fn sequential_update_is_table_4_1() {
        for fusion in [CrossingFusion::AtSample, CrossingFusion::SubSample] {
            let m = model(Discretisation::ForwardEuler, fusion, SIGMA_N, 2e-7);
            let prior = Estimate::new(
                Vector2::new(0.004, 350.0),
                Matrix2::new(3e-6, 1e-4, 1e-4, 40.0),
            );
            let (y, frac) = (0.31, -0.27);
            let (post, info) = m.update(&prior, y, Some(frac)).expect("update");
            assert!(info.fused_theta && info.fused_y);
            let h = m.sensor.h_cap(prior.x[0]);
            let h01 = if fusion == CrossingFusion::SubSample {
                frac * TS
            } else {
                0.0
            };
            let H = Matrix2::new(1.0, h01, 0.0, h);
            let R = Matrix2::new(m.sensor.R_theta_th, 0.0, 0.0, m.sensor.R_cap);
            let Y = Vector2::new(THETA_TH, y);
            let S = H * prior.P * H.transpose() + R;
            let K = prior.P * H.transpose() * S.try_inverse().expect("S invertible");
            let x = prior.x + K * (Y - H * prior.x);
            let A = Matrix2::identity() - K * H;
            let P = A * prior.P * A.transpose() + K * R * K.transpose();
            let nis = ((Y - H * prior.x).transpose()
                * S.try_inverse().expect("inv")
                * (Y - H * prior.x))[(0, 0)];
            for i in 0..2 {
                assert!(
                    (post.x[i] - x[i]).abs() <= 1e-12 * x[i].abs().max(1e-3),
                    "{fusion:?} x{i}: {} vs {}",
                    post.x[i],
                    x[i]
                );
                for j in 0..2 {
                    let sc = (P[(i, i)] * P[(j, j)]).sqrt();
                    assert!(
                        (post.P[(i, j)] - P[(i, j)]).abs() <= 1e-12 * sc,
                        "{fusion:?} P{i}{j}"
                    );
                }
            }
            assert!((info.nis - nis).abs() <= 1e-10 * nis);
            let (p2, i2) = m.update(&prior, f64::NAN, Some(frac)).expect("update");
            assert!(i2.skipped_nan && i2.fused_theta && !i2.fused_y);
            assert!(p2.P[(0, 0)] < prior.P[(0, 0)]);
        }
    }

    /// The streaming filter, which learns each crossing `latency` samples late and re-filters, is
    /// exactly the offline filter told the same crossings at their samples in advance (to 1e-12
    /// of the scale, both discretisations and fusion modes): every step's output where no
    /// crossing is pending, and the whole history ring at the end. Fusing one sample too late
    /// (what the check would catch) differs by far more.
    #[test]
    fn late_fusion_equals_filter_told_in_advance() {
        let rec = free_decay(20_000, 0.15, SIGMA_N, 31);
        let d = dog(SIGMA_N);
        let L = d.latency() as u64;
        for (scheme, fusion) in [
            (Discretisation::ForwardEuler, CrossingFusion::AtSample),
            (Discretisation::ExactLinear, CrossingFusion::SubSample),
        ] {
            let m = model(scheme, fusion, SIGMA_N, 1e-6);
            let init = initial(&rec, 31);
            let mut f = HybridEkf::new(m, d, init, true).expect("filter");
            let out = run(&mut f, &rec);
            let dets: Vec<Detection> = out.iter().filter_map(|o| o.detection).collect();
            assert!(dets.len() > 40, "{} detections", dets.len());
            assert_eq!(f.counters().fused, dets.len() as u64);
            let off = filter_offline(&m, &init, &rec.v, &rec.y, &dets).expect("offline");
            let close = |a: &Estimate, b: &Estimate| {
                (a.x[0] - b.x[0]).abs() <= 1e-12 * 0.15
                    && (a.x[1] - b.x[1]).abs() <= 1e-12 * 600.0
                    && (a.P - b.P).abs().max() <= 1e-12 * b.P.abs().max()
            };
            let mut compared = 0;
            for (k, o) in out.iter().enumerate() {
                let pending = dets
                    .iter()
                    .any(|c| c.index <= k as u64 && k as u64 - c.index < L);
                if !pending {
                    assert!(
                        close(&o.posterior, &off[k].0),
                        "{scheme:?} k {k}: {:?} vs {:?}",
                        o.posterior,
                        off[k].0
                    );
                    assert!(close(&o.prior_next, &off[k].1));
                    compared += 1;
                }
            }
            assert!(compared > rec.y.len() / 2, "{compared}");
            let n = rec.y.len() as u64;
            for j in n - L..n {
                let hp = f.history_prior(j).expect("in the ring");
                assert!(close(&hp, &off[j as usize - 1].1), "history {j}");
            }
            // the check has teeth: one sample late is far off, so is the plain filter
            let late: Vec<Detection> = dets
                .iter()
                .map(|c| Detection {
                    index: c.index + 1,
                    ..*c
                })
                .collect();
            let off_late = filter_offline(&m, &init, &rec.v, &rec.y, &late).expect("offline");
            let plain = filter_offline(&m, &init, &rec.v, &rec.y, &[]).expect("offline");
            let dmax = |o: &[(Estimate, Estimate)]| {
                o.iter()
                    .zip(&off)
                    .map(|(a, b)| (a.0.x[0] - b.0.x[0]).abs())
                    .fold(0.0, f64::max)
            };
            println!("{scheme:?} {fusion:?}: {compared} steps identical; max |Δθ| if fused one sample late {:.2e}, if never {:.2e}", dmax(&off_late), dmax(&plain));
            assert!(dmax(&off_late) > 1e-6 && dmax(&plain) > 1e-5);
        }
    }

    /// The peak-slope crossing angle: the first-order formula of the module doc, and where the
    /// noise-free DOG detector (σ = 15 kernel) actually fires on an undamped oscillation at ωn.
    #[test]
    fn detection_angle_predicts_the_noise_free_detector() {
        let m = model(
            Discretisation::ExactLinear,
            CrossingFusion::SubSample,
            SIGMA_N,
            1e-6,
        )
        .with_crossing(CrossingModel::PeakSlope);
        let d = DogDesign::new(&DogConfig::new(400, 15.0, 0.0)).expect("design");
        for amp in [0.15, 0.05, 0.02] {
            let pred = m.sensor.detection_angle(amp);
            let first = THETA_TH - 3.0 * THETA_TH / (4.0 + 6.0 * amp * amp / 0.01);
            let x = Vector2::new(0.0, amp * WN);
            assert_eq!(m.crossing_angle(&x), pred);
            let n = 8000;
            let (th, om): (Vec<f64>, Vec<f64>) = (0..n)
                .map(|k| {
                    let p = WN * TS * k as f64 + 0.3;
                    (amp * p.sin(), amp * WN * p.cos())
                })
                .unzip();
            let y: Vec<f64> = th
                .iter()
                .zip(&om)
                .map(|(&t, &w)| m.sensor.h_cap(t) * w)
                .collect();
            let det = d.detect_offline(&y, crate::estimation::dog::OfflineKernel::Effective);
            assert!(det.len() >= 8, "{} detections", det.len());
            let mut worst: f64 = 0.0;
            for x in &det {
                let (j, f) = if x.frac >= 0.0 {
                    (x.index as usize, x.frac)
                } else {
                    (x.index as usize - 1, 1.0 + x.frac)
                };
                let at = th[j] + f * (th[j + 1] - th[j]);
                worst = worst.max((at - pred).abs());
            }
            println!(
                "A = {amp}: peak-slope angle {:+.4} mrad (first order {:+.4}), noise-free detections within {:.4} mrad of it; θ_th = {:+.4} mrad",
                pred * 1e3,
                first * 1e3,
                worst * 1e3,
                THETA_TH * 1e3
            );
            assert!((pred - first).abs() < 0.15 * (first - THETA_TH).abs());
            // the kernel's smoothing (σ = 15 samples) leaves less than a sixth of the bias removed
            assert!(worst < 0.16 * (pred - THETA_TH).abs(), "{worst}");
        }
        // degenerate amplitudes fall back to θ_th
        assert_eq!(m.sensor.detection_angle(0.001), THETA_TH);
        assert_eq!(m.sensor.detection_angle(f64::NAN), THETA_TH);
    }

    /// `hybrid = false` is the plain EKF: identical to the offline filter told no crossing.
    #[test]
    fn plain_mode_is_the_ekf_without_crossings() {
        let rec = free_decay(5_000, 0.15, SIGMA_N, 4);
        let m = model(
            Discretisation::ForwardEuler,
            CrossingFusion::AtSample,
            SIGMA_N,
            1e-6,
        );
        let init = initial(&rec, 4);
        let mut f = HybridEkf::new(m, dog(SIGMA_N), init, false).expect("filter");
        let out = run(&mut f, &rec);
        let off = filter_offline(&m, &init, &rec.v, &rec.y, &[]).expect("offline");
        assert!(out.iter().any(|o| o.detection.is_some()));
        assert!(out.iter().all(|o| !o.fused && o.refiltered == 0));
        for (o, r) in out.iter().zip(&off) {
            assert_eq!(o.posterior, r.0);
            assert_eq!(o.prior_next, r.1);
        }
    }

    /// R_θ,th from detection-error statistics on an independent calibration record (seed 1000),
    /// as the dissertation did: the mean square of θ(t_c) − θ_th at the fused instant (bias
    /// included). Returns (R_θ,th, mean error, detections).
    fn calibrate_R_theta_th(sigma_n: f64, fusion: CrossingFusion) -> (f64, f64, usize) {
        let cal = free_decay(40_000, 0.15, sigma_n, 1000);
        let mut det = crate::estimation::dog::StreamingDog::new(dog(sigma_n));
        let mut e = Vec::new();
        for &y in &cal.y {
            if let Some(dd) = det.push(y) {
                let c = dd.index as usize;
                let th = match fusion {
                    CrossingFusion::AtSample => cal.theta[c],
                    CrossingFusion::SubSample => {
                        let (j, f) = if dd.frac >= 0.0 {
                            (c, dd.frac)
                        } else {
                            (c - 1, 1.0 + dd.frac)
                        };
                        cal.theta[j] + f * (cal.theta[j + 1] - cal.theta[j])
                    }
                };
                e.push(th - THETA_TH);
            }
        }
        let n = e.len();
        (
            e.iter().map(|v| v * v).sum::<f64>() / n as f64,
            e.iter().sum::<f64>() / n as f64,
            n,
        )
    }

    /// θ RMSE per segment (4 × 20 ms) and overall, and θ_RMSE,th (50 samples from each fusion).
    fn rmse_table(outs: &[Vec<(f64, bool)>; 2], theta: &[Vec<f64>]) -> ([[f64; 5]; 2], [f64; 2]) {
        let mut se = [[0.0f64; 5]; 2];
        let mut cnt = [0usize; 5];
        let mut se_th = [0.0f64; 2];
        let mut n_th = 0usize;
        for (t, th) in theta.iter().enumerate() {
            let n = th.len();
            for k in 0..n {
                for (i, o) in outs.iter().enumerate() {
                    let e = (o[t * n + k].0 - th[k]).powi(2);
                    se[i][k * 4 / n] += e;
                    se[i][4] += e;
                }
                cnt[k * 4 / n] += 1;
                cnt[4] += 1;
                if outs[1][t * n + k].1 {
                    for j in k..(k + 50).min(n) {
                        for (i, o) in outs.iter().enumerate() {
                            se_th[i] += (o[t * n + j].0 - th[j]).powi(2);
                        }
                        n_th += 1;
                    }
                }
            }
        }
        let mut r = [[0.0; 5]; 2];
        for i in 0..2 {
            for s in 0..5 {
                r[i][s] = (se[i][s] / cnt[s] as f64).sqrt();
            }
        }
        (
            r,
            [
                (se_th[0] / n_th.max(1) as f64).sqrt(),
                (se_th[1] / n_th.max(1) as f64).sqrt(),
            ],
        )
    }

    fn print_table(title: &str, r: &[[f64; 5]; 2], th: &[f64; 2]) -> f64 {
        let red: Vec<f64> = (0..5)
            .map(|s| 100.0 * (r[0][s] - r[1][s]) / r[0][s])
            .collect();
        println!(
            "{title}\n            seg 1    seg 2    seg 3    seg 4  | overall  | θ_RMSE,th\n  EKF     {:.5}  {:.5}  {:.5}  {:.5}  | {:.5}  | {:.5}\n  HYB     {:.5}  {:.5}  {:.5}  {:.5}  | {:.5}  | {:.5}\n  red. %  {:+6.1}   {:+6.1}   {:+6.1}   {:+6.1}   | {:+6.1}   | {:+6.1}",
            r[0][0], r[0][1], r[0][2], r[0][3], r[0][4], th[0],
            r[1][0], r[1][1], r[1][2], r[1][3], r[1][4], th[1],
            red[0], red[1], red[2], red[3], red[4], 100.0 * (th[0] - th[1]) / th[0]
        );
        red[4]
    }

    /// HYB (DOG detections, late fusion) against the plain EKF on 4 synthetic power-cut-off
    /// records (the dissertation used 10; 4 keep the debug build quick): 80 ms of free decay from
    /// 0.15 rad (SNR max|y|/σ_n ≈ 100 → 10 over the four segments), at σ_n and at 10·σ_n (the
    /// dissertation's noise factors, §4.5.1), both discretisations, Table 4.1 fusion; causal
    /// outputs x̂⁺(t_k) as the filter emits them. R_cap = σ_n², Q = the truth's, R_θ,th calibrated
    /// on an independent record; nothing tuned.
    ///
    /// What it shows (printed): on data whose model the filter knows, the gain is small
    /// (≈ 0–1 %): the DOG detections' angle error (≈ 2.8 mrad rms at σ_n, dominated by the bias of
    /// the maximum of dy/dt when θ_th ≠ 0, module doc of `dog`) is 5–12× the plain EKF's own θ
    /// error at σ_n (5.7 mrad against 0.5–3.5 mrad at 10·σ_n), so Kalman weighting all but
    /// ignores them. Asserted: fusing them never costs more
    /// than 1 % of θ RMSE (calibrated R). The oracle test below shows when threshold fusion pays.
    #[test]
    fn hybrid_vs_plain_ekf_on_free_decay() {
        let trials = 4u64;
        let fusion = CrossingFusion::AtSample;
        for scheme in [Discretisation::ForwardEuler, Discretisation::ExactLinear] {
            for (label, sigma_n) in [("σ_n", SIGMA_N), ("10·σ_n", 10.0 * SIGMA_N)] {
                let (R_th, bias, ncal) = calibrate_R_theta_th(sigma_n, fusion);
                let m = model(scheme, fusion, sigma_n, R_th);
                let mut outs: [Vec<(f64, bool)>; 2] = [Vec::new(), Vec::new()];
                let mut theta = Vec::new();
                for t in 0..trials {
                    let rec = free_decay(40_000, 0.15, sigma_n, 7 + t);
                    let init = initial(&rec, 7 + t);
                    // the plain EKF (`hybrid = false` is this filter: see the test above)
                    let plain = filter_offline(&m, &init, &rec.v, &rec.y, &[]).expect("offline");
                    outs[0].extend(plain.iter().map(|o| (o.0.x[0], false)));
                    let mut f = HybridEkf::new(m, dog(sigma_n), init, true).expect("filter");
                    outs[1].extend(
                        run(&mut f, &rec)
                            .iter()
                            .map(|o| (o.posterior.x[0], o.fused)),
                    );
                    theta.push(rec.theta);
                }
                let (r, th) = rmse_table(&outs, &theta);
                let red = print_table(
                    &format!("{scheme:?} {label}: R_θ,th = {R_th:.2e} rad² (rms {:.2e}, bias {bias:+.2e} rad, {ncal} calibration detections)", R_th.sqrt()),
                    &r,
                    &th,
                );
                assert!(
                    red > -1.0,
                    "{scheme:?} {label}: HYB costs {:.1} % of θ RMSE",
                    -red
                );
            }
        }
    }

    /// The fusion path with accurate crossings (an oracle: the true crossing instants from the
    /// truth, fused with the sub-sample row, R_θ,th = 1e-10 rad²) on 3 records per case: HYB
    /// beats the plain EKF overall at σ_n and at 10·σ_n, and by more at 10·σ_n, for both
    /// discretisations. Together with the test above: threshold sensing pays when the detections
    /// are more accurate than the continuous channel's estimate — more so at low SNR.
    #[test]
    fn fusion_of_accurate_crossings_pays_more_at_low_snr() {
        for scheme in [Discretisation::ForwardEuler, Discretisation::ExactLinear] {
            let mut red = Vec::new();
            for (label, sigma_n) in [("σ_n", SIGMA_N), ("10·σ_n", 10.0 * SIGMA_N)] {
                let m = model(scheme, CrossingFusion::SubSample, sigma_n, 1e-10);
                let mut outs: [Vec<(f64, bool)>; 2] = [Vec::new(), Vec::new()];
                let mut theta = Vec::new();
                for t in 0..2u64 {
                    let rec = free_decay(40_000, 0.15, sigma_n, 50 + t);
                    let init = initial(&rec, 50 + t);
                    let oracle: Vec<Detection> = synthetic::true_crossings(&rec.theta, THETA_TH)
                        .into_iter()
                        .map(|tc| {
                            let i = tc.round();
                            Detection {
                                index: i as u64,
                                frac: tc - i,
                                response: f64::NAN,
                            }
                        })
                        .collect();
                    for (i, c) in [&[][..], &oracle[..]].into_iter().enumerate() {
                        let o = filter_offline(&m, &init, &rec.v, &rec.y, c).expect("offline");
                        let fused: Vec<bool> = {
                            let mut f = vec![false; o.len()];
                            for d in c {
                                f[d.index as usize] = true;
                            }
                            f
                        };
                        outs[i].extend(o.iter().zip(fused).map(|(e, f)| (e.0.x[0], f)));
                    }
                    theta.push(rec.theta);
                }
                let (r, th) = rmse_table(&outs, &theta);
                red.push(print_table(
                    &format!("oracle crossings, {scheme:?} {label}"),
                    &r,
                    &th,
                ));
            }
            assert!(red[0] > 0.0 && red[1] > 0.0, "{scheme:?}: {red:?}");
            assert!(
                red[1] > red[0],
                "{scheme:?}: reduction at 10·σ_n {} not above σ_n {}",
                red[1],
                red[0]
            );
        }
    }

    /// NaN y is skipped and counted (the filter and the offline reference agree); invalid inputs
    /// are errors that change nothing; a numerical failure poisons the filter until reset; a
    /// serialised filter continues exactly like the original.
    #[test]
    fn errors_missing_samples_and_state() {
        let mut rec = free_decay(6_000, 0.15, SIGMA_N, 8);
        for k in (50..6_000).step_by(31) {
            rec.y[k] = f64::NAN;
        }
        let m = model(
            Discretisation::ForwardEuler,
            CrossingFusion::AtSample,
            SIGMA_N,
            1e-6,
        );
        let init = initial(&rec, 8);
        let mut f = HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter");
        let mut g = f.clone();
        for k in 0..3_000 {
            f.step(rec.v[k], rec.y[k]).expect("step");
            if k == 1_000 {
                // invalid inputs: errors, nothing changed
                assert!(matches!(
                    f.step(f64::NAN, 0.0),
                    Err(EkfError::InfiniteMeasurement {
                        what: "v_drive",
                        ..
                    })
                ));
                assert!(matches!(
                    f.step(0.0, f64::INFINITY),
                    Err(EkfError::InfiniteMeasurement { what: "y_cap", .. })
                ));
            }
        }
        for k in 0..3_000 {
            g.step(rec.v[k], rec.y[k]).expect("step");
        }
        // (== would fail on the NaN samples in the history: compare the encodings)
        let enc = |x: &HybridEkf| bincode::serialize(x).expect("serialize");
        assert_eq!(enc(&f), enc(&g));
        assert_eq!(
            f.counters().missing_y,
            (50..3_000).step_by(31).count() as u64
        );
        assert_eq!(f.detector().missing(), f.counters().missing_y);
        // save and restore mid-run
        let bytes = bincode::serialize(&f).expect("serialize");
        let mut h: HybridEkf = bincode::deserialize(&bytes).expect("deserialize");
        h.check_restored(&HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter")).expect("consistent");
        for k in 3_000..6_000 {
            assert_eq!(
                f.step(rec.v[k], rec.y[k]).expect("f"),
                h.step(rec.v[k], rec.y[k]).expect("h")
            );
        }
        let dets: Vec<Detection> = {
            let mut t = HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter");
            run(&mut t, &rec)
                .iter()
                .filter_map(|o| o.detection)
                .collect()
        };
        let off = filter_offline(&m, &init, &rec.v, &rec.y, &dets).expect("offline with NaN");
        assert!((off.last().expect("n > 0").1.x - f.prior().x).abs().max() <= 1e-12 * 600.0);
        // numerical failure: an absurd sample with a tiny R_cap overflows the state
        let ms = model(
            Discretisation::ForwardEuler,
            CrossingFusion::AtSample,
            1e-150,
            1e-6,
        );
        let mut p = HybridEkf::new(ms, dog(SIGMA_N), init, true).expect("filter");
        p.step(0.0, 1.0).expect("fine");
        let e = p.step(0.0, f64::MAX).expect_err("overflow");
        assert_eq!(p.step(0.0, 0.0).expect_err("poisoned"), e);
        p.reset(None).expect("reset");
        p.step(0.0, 0.0).expect("usable after reset");
        // constructors name the value
        assert!(
            CombSensorModel::new(synthetic::profile(), R_S, V_BIAS, 0.0, 1e-6)
                .expect_err("invalid")
                .contains("R_cap")
        );
        assert!(
            ProcessModel::new(params(), -1.0, 0.0, 0.0, Discretisation::ExactLinear)
                .expect_err("invalid")
                .contains("Ts")
        );
        assert!(ProcessModel::new(
            ScannerParams { J: 0.0, ..params() },
            TS,
            0.0,
            0.0,
            Discretisation::ForwardEuler
        )
        .expect_err("invalid")
        .contains("J"));
        let bad = Estimate::new(Vector2::zeros(), Matrix2::new(1.0, 0.0, 0.0, -1.0));
        assert!(HybridEkf::new(m, dog(SIGMA_N), bad, true).is_err());
    }

    /// A restored filter is checked against a new one from the same parameters: real states
    /// (early, wrapped, after fusions, hybrid or not, after a latched failure) pass and continue
    /// bit for bit (a failed one refuses with the same error); each forged field is named.
    #[test]
    fn restored_filter_is_checked() {
        let rec = free_decay(3_000, 0.15, SIGMA_N, 11);
        let m = model(Discretisation::ExactLinear, CrossingFusion::SubSample, SIGMA_N, 1e-6);
        let init = initial(&rec, 11);
        let enc = |x: &HybridEkf| bincode::serialize(x).expect("serialize");
        let mut early = None;
        for hybrid in [true, false] {
            let fresh = HybridEkf::new(m, dog(SIGMA_N), init, hybrid).expect("filter");
            let mut f = fresh.clone();
            for k in 0..rec.y.len() {
                if k < 300 || k % 101 == 0 {
                    f.check_restored(&fresh).unwrap_or_else(|e| panic!("after {k} samples: {e}"));
                }
                if k == 100 {
                    early = Some(f.clone());
                }
                f.step(rec.v[k], rec.y[k]).expect("step");
            }
            assert!(f.counters().detections >= 5 && f.counters().fused == hybrid as u64 * f.counters().detections);
            let mut g: HybridEkf = bincode::deserialize(&enc(&f)).expect("decode");
            g.check_restored(&fresh).expect("round trip");
            for k in 0..500 {
                assert_eq!(f.step(0.0, rec.y[k]), g.step(0.0, rec.y[k]));
            }
        }
        // a latched failure is part of the state
        let mf = model(Discretisation::ForwardEuler, CrossingFusion::AtSample, 1e-150, 1e-6);
        let fresh = HybridEkf::new(mf, dog(SIGMA_N), init, true).expect("filter");
        let mut p = fresh.clone();
        p.step(0.0, 1.0).expect("fine");
        let e = p.step(0.0, f64::MAX).expect_err("overflow");
        p.check_restored(&fresh).expect("a failed filter");
        let bytes = enc(&p);
        let mut q: HybridEkf = bincode::deserialize(&bytes).expect("decode");
        q.check_restored(&fresh).expect("a failed filter, restored");
        assert_eq!((q.fault(), q.step(0.0, 0.0)), (Some(e), Err(e)));
        let mut bad = bytes.clone();
        let names = ["v_drive", "y_cap", "threshold crossing", "the measurement update", "the prediction"];
        let at = names.iter().filter_map(|n| bytes.windows(n.len()).rposition(|w| w == n.as_bytes())).max();
        bad[at.expect("the fault's name is saved")] ^= 0x20; // a lower-case letter to upper case
        let err = bincode::deserialize::<HybridEkf>(&bad).expect_err("unknown name").to_string();
        assert!(err.contains("fault: unknown name"), "{err}");
        // forgeries
        let fresh = HybridEkf::new(m, dog(SIGMA_N), init, true).expect("filter");
        let mut f = fresh.clone();
        for k in 0..1_000 {
            f.step(rec.v[k], rec.y[k]).expect("step");
        }
        type Forge = (&'static str, fn(&mut HybridEkf));
        let cases: [Forge; 16] = [
            ("model", |f| f.model.process.Q_omega *= 2.0),
            ("hist_v length", |f| f.hist_v = vec![0.0; 3].into_boxed_slice()),
            ("mask", |f| f.mask = u64::MAX),
            ("detector: design", |f| f.detector = StreamingDog::new(DogDesign::new(&DogConfig::new(400, 15.0, 0.5)).expect("design"))),
            ("hist_v[7] = NaN", |f| f.hist_v[7] = f64::NAN),
            ("hist_y[9] = inf", |f| f.hist_y[9] = f64::INFINITY),
            ("hist_prior[3]: P is not symmetric", |f| f.hist_prior[3].P[(0, 1)] = 1.0),
            ("prior: covariance lost positive definiteness", |f| f.prior.P = Matrix2::new(1.0, 2.0, 2.0, 1.0)),
            ("scratch[4].x[1] = NaN", |f| f.scratch[4].x[1] = f64::NAN),
            ("scratch[199] (x", |f| f.scratch[199].x[0] += 1e-9),
            ("is not the detector's input", |f| f.hist_y[((f.counters.samples - 1) & f.mask) as usize] += 1e-3),
            ("counters.samples", |f| f.counters.samples += 1),
            ("counters.samples", |f| f.fault = Some(EkfError::NonFinite { after: "the prediction" })),
            ("counters.detections", |f| f.counters.detections += 100),
            ("counters.fused", |f| f.counters.fused -= 1),
            ("counters.refiltered_steps", |f| f.counters.refiltered_steps += 1),
        ];
        for (what, forge) in cases {
            let mut g = f.clone();
            forge(&mut g);
            let e = g.check_restored(&fresh).expect_err(what);
            assert!(e.contains(what), "{what}: {e}");
        }
        let mut g = early.expect("taken");
        g.hist_v[250] = 1.0;
        let e = g.check_restored(&HybridEkf::new(m, dog(SIGMA_N), init, false).expect("filter")).expect_err("slot");
        assert!(e.contains("history slot 250"), "{e}");
    }
}
