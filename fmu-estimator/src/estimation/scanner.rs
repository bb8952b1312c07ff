//! EKF and UKF of the case-C endomicroscope scanner with shared drive/sense electrodes
//! (SPEC §3.6, §6.1–6.4, §6.6; dissertation §5.3.2–5.3.4, Eq. 80–84, 105–107, Algorithms 1
//! and 2). Pure math, static sizes, no allocation per step.
//!
//! # Process model (Eq. 80–84)
//!
//! ```text
//! J·θ̈ + b·θ̇ + k·θ = ½·C′(θ)·V²,   x = [θ, ω]
//! C(θ) = C0·exp(−(θ/θ0)²) + Cb,   C′(θ) = −(2θ/θ0²)·C0·exp(−(θ/θ0)²)        (105)
//! ```
//!
//! discretised by first-order (explicit) Euler at Ts, Eq. 82 with its typo fixed (the dump's
//! "Ts·k²/J²" is Ts·k/J):
//!
//! ```text
//! θ_{k+1} = θ_k + Ts·ω_k
//! ω_{k+1} = −(Ts·k/J)·θ_k + (1 − Ts·b/J)·ω_k + (Ts/(2J))·C′(θ_k)·V_k²          (82)
//! G_k = ∂g/∂x = [[1, Ts], [−Ts·k/J + (Ts/(2J))·C″(θ_k)·V_k², 1 − Ts·b/J]]
//! Q   = Q_θ·[[Ts⁴/4, Ts³/2], [Ts³/2, Ts²]]                                       (84)
//! ```
//!
//! Eq. 82 subscripts C′ with k and V with k while θ is at k − 1; a first-order Taylor step
//! evaluates the derivative at the start of the interval, so both are read at the start
//! (C′(θ_k), V_k above). `Q_θ` is the variance of an angular acceleration held over one
//! sample [rad²/s⁴] (the piecewise-constant white-acceleration model that Eq. 84's matrix is;
//! Table 5.2's "Q_a = 10¹¹").
//!
//! Explicit Euler on this lightly damped oscillator is slightly *unstable* at Ts = 1e-7 s:
//! det G = 1 − Ts·b/J + Ts²·k/J = 1 + 4.4e-5, so the model's free oscillation grows by
//! ≈ 2.2e-5 per sample (1.4 % per motion period) where the physical one decays by 2.6e-5 per
//! sample (1.6 % per period). The filters live with that model error through Q and the
//! measurements (it is the dissertation's model). What it costs, measured in the tests on a
//! steady θ = 0.0625·sin(π·f_dr·t + ψ) at 10 MHz with R = 1.92e-4 V² and the 17.58 µs delay:
//! with Table 5.2's Q_θ = 1e11 the filters trust the growing model and lag (phase bias ≈ −22°,
//! amplitude +1.2°, EKF mean NIS ≈ 17); the smallest decade with a consistent EKF (mean NIS
//! ≤ 1.05 on a training record) is Q_θ = 1e14, where both filters track (θ RMSE 9.3e-4 rad,
//! amplitude RMSE 0.038°, phase RMSE 1.03° with a −0.98° lag bias). [`Euler::SemiImplicit`]
//! (θ advanced with the new ω: det G = 1 − Ts·b/J, no spurious growth) is offered beside it;
//! Eq. 82 stays the default.
//!
//! EKF and UKF give the same numbers to ≈ 1e-3 of their errors on such data: the sigma points
//! sit at ±γ·σ_θ ≈ ±1e-4 rad against θ0 = 0.2 rad, where C and C′ are linear to ≈ 1e-7, so the
//! unscented and the first-order linearisations coincide; the errors are model mismatch and
//! noise, common to both. The UKF's advantage of Table 5.3 needs a regime with σ_θ comparable to
//! θ0 (or an EKF that linearises badly); it does not come from this model at this operating point.
//!
//! # Measurement (Eq. 104–107) and the calibrated delay
//!
//! ```text
//! y_k = a_cir·C(θ(t_k − d)) + b_cir + v_k,   v_k ~ N(0, R)
//! ```
//!
//! with d the calibrated delay of the AMDM chain (≈ 17.6 µs = 176 samples at 10 MHz, more than
//! a quarter of a motion period: it cannot be ignored, see the tests). It is handled exactly,
//! without augmenting the state, by running the filter on the delayed time line:
//!
//! - d = (D + f)·Ts with the integer lag D = ⌊d/Ts⌋ and f ∈ [0, 1). The filter's state at
//!   step j is x(t_j); it is updated with y_{j+D} and propagated with the drive V_j, which is
//!   known (a ring of the last D + 2 drive samples, allocated once in `new`). The pair (V_j,
//!   y_{j+D}) obeys the model exactly, only shifted by D samples.
//! - The sub-sample rest f·Ts is a linear map of the state (the free dynamics to second
//!   order, δ = f·Ts ≤ Ts):
//!   `θ(t_j − δ) ≈ c·x(t_j)`, `c = [1 − ½δ²·k/J, −δ + ½δ²·b/J]`, so `ŷ = a_cir·C(c·x) + b_cir`
//!   and `H = a_cir·C′(c·x)·c`. The neglected terms are O(δ³·ω³·θ) ≈ 1e-8 rad (and the drive
//!   torque's share of θ̈, ≈ 0.2 %): far below the noise.
//! - The estimate at the present (what the FMU outputs as `theta` at t + h) is the delayed
//!   posterior propagated over the last D + 1 drive samples with the model:
//!   [`ScannerEstimator::predict_ahead`], O(D) on demand (once per communication step), not
//!   per sample. Amplitude and phase ([`super::period_metrics`]) are computed on the delayed
//!   time line, where estimate and drive are aligned exactly: they are reported D samples
//!   later, not biased.
//! - During the first D samples the measurements refer to times before the start: they are
//!   not used (counted as `warmup`); the initial state is the state at the first sample.
//!
//! # EKF (Algorithm 1)
//!
//! One step j: `x⁻ = g(x̂_{j−1}, V_{j−1})`, `P⁻ = G·P·Gᵀ + Q`; then the scalar update with
//! `H` above in Joseph form ([`super::scalar_update_joseph`]).
//!
//! # UKF (Algorithm 2), scaled sigma points (van der Merwe)
//!
//! n = 2, λ = α²·(n + κ) − n, γ = √(n + λ), and with L the Cholesky factor of P (P = L·Lᵀ):
//!
//! ```text
//! X₀ = x̂,  X_i = x̂ + γ·L_i,  X_{i+n} = x̂ − γ·L_i      (L_i column i of L, i = 1..n)
//! W₀ᵐ = λ/(n + λ),  W₀ᶜ = W₀ᵐ + 1 − α² + β,  W_iᵐ = W_iᶜ = 1/(2(n + λ))
//! X_i⁻ = g(X_i, V),  x⁻ = Σ W_iᵐ·X_i⁻,  P⁻ = Σ W_iᶜ·(X_i⁻ − x⁻)(X_i⁻ − x⁻)ᵀ + Q
//! Y_i = h(X_i⁻),  ŷ = Σ W_iᵐ·Y_i,  S = Σ W_iᶜ·(Y_i − ŷ)² + R,  P_xy = Σ W_iᶜ·(X_i⁻ − x⁻)(Y_i − ŷ)
//! K = P_xy/S,  x̂ = x⁻ + K·(y − ŷ),  P = P⁻ − K·S·Kᵀ
//! ```
//!
//! The propagated sigma points are reused for the measurement, as Algorithm 2 and filterpy's
//! `UnscentedKalmanFilter` do (so the two agree to rounding; see `tests/bench_scanner.py`).
//! Two typos of the dump's Algorithm 2 are fixed: P_xy has no "+ R", and the posterior is
//! P⁻ − K·P_y·Kᵀ (the dump has +). Since L is lower triangular, X₂ and X₄ share the angle of
//! X₀: the process model needs C′ at three angles only.
//!
//! Default weights α = 1, β = 2, κ = 0: λ = 0, γ = √2, W₀ᵐ = 0, W₀ᶜ = 2, W_i = ¼: all weights
//! non-negative, so P⁻ is a sum of positive semi-definite terms plus Q. (The often-quoted
//! α = 1e-3 or α = 0.1, κ = 1 give W₀ᶜ ≈ −1e6 or ≈ −63: P⁻ can turn indefinite; NOTES.md.)
//!
//! **Guard.** The UKF never panics on a bad covariance. (1) If P has no Cholesky factor, it is
//! symmetrised and a jitter ε·diag(P) is added, ε = 1e-12, 1e-9, 1e-6, 1e-3 in turn
//! (`cholesky_repairs`). (2) If S ≤ 0 or the posterior P is not positive definite (possible
//! with negative weights or rounding), the posterior covariance is recomputed in Joseph form
//! with the statistical linearisation H = P_xyᵀ·(P⁻)⁻¹ (`joseph_repairs`). (3) If that fails
//! too, or nothing is finite, this sample is done by the EKF step instead (`ekf_fallbacks`).
//! Only if the EKF step fails as well is an [`EkfError`] returned — and then nothing changed.
//!
//! # Sign (SPEC §6.6)
//!
//! h is even in θ and g is odd (C′ odd, V² even): x and −x give the same measurements, and a
//! filter started at −x̂₀ produces −x̂ (the EKF bit for bit). The sign of the estimate is that
//! of the initial state; initialise from the reference at the start of the record, as the
//! dissertation did. θ = ω = 0 is a fixed point of both filters (H = 0 there and the sigma
//! points are symmetric), so that start is refused.
//!
//! A NaN measurement is missing: the step predicts only, and it is counted. An infinite
//! measurement or a non-finite drive is an error.
#![allow(non_snake_case)]

use nalgebra::{Matrix2, RowVector2, Vector2};
use serde::{Deserialize, Serialize};

use super::period_metrics::{Period, PeriodMetrics, PeriodMetricsConfig};
use super::{check_estimate, scalar_update_joseph, symmetrize, EkfError, StateAndCovariance};
use mems_core::state_check::{all_finite, ensure, finite, same};

/// State [θ rad, ω rad/s] and its covariance.
pub type Estimate = StateAndCovariance<2>;

/// Largest lag ⌊delay/Ts⌋ accepted (the drive ring holds lag + 2 samples).
pub const MAX_LAG: usize = 1 << 20;

/// Smallest sample period accepted [s] (10 GHz, a thousand times the 10 MHz DAQ of case C).
/// A communication step of h costs h/Ts samples: without a floor a sample period mistyped or
/// forged in a serialized state (2.3e-17 s) turns one 0.1 µs step into 4.3e9 samples.
pub const MIN_TS: f64 = 1e-10;

/// State dimension of the UKF.
const N: f64 = 2.0;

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

/// Parameters of the ScannerEstimator (SPEC §3.6, §3 intro). SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerParams {
    /// sample period [s]
    pub Ts: f64,
    /// moment of inertia [kg·m²]
    pub J: f64,
    /// torsional stiffness [N·m/rad]
    pub k: f64,
    /// viscous damping [N·m·s/rad]
    pub b: f64,
    /// Gaussian capacitance profile (Eq. 105): C0 [F], θ0 [rad], Cb [F]
    pub C0: f64,
    pub theta0: f64,
    pub Cb: f64,
    /// lumped circuit gain [V/F] and offset [V] (Eq. 104)
    pub a_cir: f64,
    pub b_cir: f64,
    /// process noise: variance of the angular acceleration per sample [rad²/s⁴] (Eq. 84)
    pub Q_theta: f64,
    /// measurement noise variance [V²]
    pub R: f64,
    pub filter: FilterKind,
    /// which first-order Euler step (Eq. 82 is [`Euler::Explicit`])
    pub euler: Euler,
    /// sigma-point scaling α (> 0), prior-knowledge β, secondary scaling κ (α²·(2 + κ) > 0)
    pub ukf_alpha: f64,
    pub ukf_beta: f64,
    pub ukf_kappa: f64,
    /// calibrated circuit delay d ≥ 0 [s]: y at t reflects θ(t − d)
    pub delay: f64,
    /// initial state at the first sample and its variances
    pub theta_init: f64,
    pub omega_init: f64,
    pub P_theta_init: f64,
    pub P_omega_init: f64,
}

impl Default for ScannerParams {
    /// SPEC §3.6 / Table 5.2: Ts 1e-7 s, J 1.15e-14 kg·m², k 1.10e-4 N·m, b 5.95e-12 N·m·s,
    /// C0 5.71 pF, θ0 0.2 rad, Cb 9.79 pF, a_cir −0.3574 V/pF, b_cir 6.3945 V,
    /// Q_θ 1e11 rad²/s⁴, R 1.92e-4 V², UKF, α 1, β 2, κ 0, no delay; initial state
    /// θ 0.05 rad (a typical amplitude: the sign is the user's choice, SPEC §6.6), ω 0, with
    /// standard deviations 0.02 rad and 0.02 rad·ωn.
    fn default() -> Self {
        let wn = (1.10e-4f64 / 1.15e-14).sqrt();
        ScannerParams {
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
            theta_init: 0.05,
            omega_init: 0.0,
            P_theta_init: 0.02 * 0.02,
            P_omega_init: (0.02 * wn) * (0.02 * wn),
        }
    }
}

impl ScannerParams {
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
            return Err(format!("Ts = {:e} s is below the smallest sample period {MIN_TS:e} s (a step of h costs h/Ts samples)", self.Ts));
        }
        pos("J", self.J, "kg.m2")?;
        pos("k", self.k, "N.m/rad")?;
        pos("C0", self.C0, "F")?;
        pos("theta0", self.theta0, "rad")?;
        pos("R", self.R, "V2")?;
        pos("ukf_alpha", self.ukf_alpha, "")?;
        pos("P_theta_init", self.P_theta_init, "rad2")?;
        pos("P_omega_init", self.P_omega_init, "rad2/s2")?;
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
        if !(self.theta_init.is_finite() && self.omega_init.is_finite()) {
            return Err(format!("theta_init = {}, omega_init = {} must be finite", self.theta_init, self.omega_init));
        }
        if self.theta_init == 0.0 && self.omega_init == 0.0 {
            return Err("theta_init = omega_init = 0 is a fixed point of both filters: the sign of theta is not \
                        observable (SPEC 6.6); start from the reference angle"
                .to_owned());
        }
        Ok(())
    }

    /// The initial estimate (at the first sample).
    pub fn initial_estimate(&self) -> Estimate {
        Estimate::new(
            Vector2::new(self.theta_init, self.omega_init),
            Matrix2::new(self.P_theta_init, 0.0, 0.0, self.P_omega_init),
        )
    }
}

/// Scaled sigma-point weights (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UkfWeights {
    /// λ = α²(n + κ) − n
    pub lambda: f64,
    /// γ = √(n + λ): sigma points at x ± γ·L_i
    pub gamma: f64,
    /// W₀ᵐ, W₀ᶜ, and W_iᵐ = W_iᶜ for i ≥ 1
    pub wm0: f64,
    pub wc0: f64,
    pub wi: f64,
}

impl UkfWeights {
    /// van der Merwe's scaled weights for n = 2. None if α²(2 + κ) ≤ 0.
    pub fn merwe(alpha: f64, beta: f64, kappa: f64) -> Option<Self> {
        let npl = alpha * alpha * (N + kappa);
        if !(npl > 0.0 && npl.is_finite()) {
            return None;
        }
        let lambda = npl - N;
        let wm0 = lambda / npl;
        Some(UkfWeights { lambda, gamma: npl.sqrt(), wm0, wc0: wm0 + 1.0 - alpha * alpha + beta, wi: 0.5 / npl })
    }
}

/// What one filter step did.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct UpdateInfo {
    /// normalised innovation squared ν²/S of the update (0 if none)
    pub nis: f64,
    /// the measurement was fused
    pub fused: bool,
    /// the measurement was NaN (predict only)
    pub skipped_nan: bool,
    /// UKF: P needed symmetrising and jitter for its Cholesky factor
    pub cholesky_repair: bool,
    /// UKF: the posterior covariance was recomputed in Joseph form
    pub joseph_repair: bool,
    /// UKF: the sample was done by the EKF step
    pub ekf_fallback: bool,
}

/// The discrete process and measurement models with their precomputed constants. No state:
/// estimates go in, new estimates come out.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerModel {
    pub params: ScannerParams,
    /// −Ts·k/J, 1 − Ts·b/J, Ts/(2J)
    a21: f64,
    a22: f64,
    cT: f64,
    /// 1/θ0²
    inv_t0sq: f64,
    /// a_cir·C0 and a_cir·Cb + b_cir
    aC0: f64,
    y_bias: f64,
    /// process noise covariance (Eq. 84)
    pub Q: Matrix2<f64>,
    /// integer lag D and sub-sample rest f of the delay, d = (D + f)·Ts
    pub lag: usize,
    pub frac: f64,
    /// θ(t − f·Ts) ≈ c·x
    pub c_delay: RowVector2<f64>,
    pub weights: UkfWeights,
}

/// Jitter factors of the Cholesky repair, tried in turn.
const JITTER: [f64; 4] = [1e-12, 1e-9, 1e-6, 1e-3];

/// Cholesky factor (l00, l10, l11) of a 2×2 covariance, None if it is not positive definite.
#[inline]
fn chol2(P: &Matrix2<f64>) -> Option<(f64, f64, f64)> {
    let p00 = P[(0, 0)];
    if !(p00 > 0.0 && p00.is_finite()) {
        return None;
    }
    let l00 = p00.sqrt();
    let l10 = P[(1, 0)] / l00;
    let s = P[(1, 1)] - l10 * l10;
    if !(s > 0.0 && s.is_finite() && l10.is_finite()) {
        return None;
    }
    Some((l00, l10, s.sqrt()))
}

/// The two estimates are equal bit for bit (NaN included: for states whose outputs went
/// non-finite).
pub fn same_bits(a: &Estimate, b: &Estimate) -> bool {
    a.x.iter().chain(a.P.iter()).zip(b.x.iter().chain(b.P.iter())).all(|(p, q)| p.to_bits() == q.to_bits())
}

/// `value` equals what the parameters give (`expected`) bit for bit, as serialised (so 0.0 and
/// −0.0 differ, and NaN equals NaN).
pub fn same_encoding<T: Serialize + std::fmt::Debug>(what: &str, value: &T, expected: &T) -> Result<(), String> {
    let enc = |x: &T| bincode::serialize(x).map_err(|e| format!("{what}: {e}"));
    ensure(enc(value)? == enc(expected)?, || format!("{what} ({value:?}) is not what the parameters give ({expected:?})"))
}

/// Sylvester's criterion for a finite 2×2 matrix.
#[inline]
fn is_pd2(P: &Matrix2<f64>) -> bool {
    P.iter().all(|v| v.is_finite()) && P[(0, 0)] > 0.0 && P[(0, 0)] * P[(1, 1)] - P[(0, 1)] * P[(1, 0)] > 0.0
}

/// e^x for |x| ≤ 2⁻⁸ by a degree-6 Taylor polynomial in Estrin form (remainder
/// |x|⁷/7! ≤ 3e-21, far below one ulp), else `x.exp()`. The filters evaluate the Gaussian at
/// angles close to one whose exp(−(θ/θ0)²) they already have: exp(−(θ_b/θ0)²) =
/// exp(−(θ/θ0)²)·e^{−(θ_b − θ)(θ_b + θ)/θ0²} with a tiny exponent, which this evaluates in a
/// few multiply-adds instead of a libm call.
#[inline(always)]
fn exp_near_zero(x: f64) -> f64 {
    const C: [f64; 7] = [1.0, 1.0, 1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0];
    if x.abs() <= 1.0 / 256.0 {
        let x2 = x * x;
        let x4 = x2 * x2;
        (C[0] + C[1] * x) + x2 * (C[2] + C[3] * x) + x4 * ((C[4] + C[5] * x) + x2 * C[6])
    } else {
        x.exp()
    }
}

impl ScannerModel {
    pub fn new(params: ScannerParams) -> Result<Self, String> {
        params.validate()?;
        let p = &params;
        let Ts = p.Ts;
        let (T2, T3, T4) = (Ts * Ts, Ts * Ts * Ts, Ts * Ts * Ts * Ts);
        let Q = Matrix2::new(T4 / 4.0, T3 / 2.0, T3 / 2.0, T2) * p.Q_theta;
        // d = (D + f)·Ts; a delay within 1e-9 of a whole number of samples is that number
        let ratio = p.delay / Ts;
        let nearest = ratio.round();
        let (lag, frac) = if (ratio - nearest).abs() <= 1e-9 * ratio.max(1.0) {
            (nearest as usize, 0.0)
        } else {
            (ratio.floor() as usize, ratio - ratio.floor())
        };
        let d = frac * Ts;
        let c_delay = RowVector2::new(1.0 - 0.5 * d * d * p.k / p.J, -d + 0.5 * d * d * p.b / p.J);
        let weights = UkfWeights::merwe(p.ukf_alpha, p.ukf_beta, p.ukf_kappa)
            .ok_or_else(|| format!("invalid UKF weights alpha {}, kappa {}", p.ukf_alpha, p.ukf_kappa))?;
        Ok(ScannerModel {
            params,
            a21: -Ts * p.k / p.J,
            a22: 1.0 - Ts * p.b / p.J,
            cT: Ts / (2.0 * p.J),
            inv_t0sq: 1.0 / (p.theta0 * p.theta0),
            aC0: p.a_cir * p.C0,
            y_bias: p.a_cir * p.Cb + p.b_cir,
            Q,
            lag,
            frac,
            c_delay,
            weights,
        })
    }

    /// The rate that advances θ: ω_k (explicit, Eq. 82) or ω_{k+1} (semi-implicit).
    #[inline]
    fn theta_rate(&self, om: f64, om1: f64) -> f64 {
        match self.params.euler {
            Euler::Explicit => om,
            Euler::SemiImplicit => om1,
        }
    }

    /// exp(−(θ/θ0)²)
    #[inline]
    fn gauss(&self, theta: f64) -> f64 {
        (-(theta * theta) * self.inv_t0sq).exp()
    }

    /// C(θ) [F] (Eq. 105).
    #[inline]
    pub fn capacitance(&self, theta: f64) -> f64 {
        self.params.C0 * self.gauss(theta) + self.params.Cb
    }

    /// C′(θ) [F/rad].
    #[inline]
    pub fn dcapacitance(&self, theta: f64) -> f64 {
        -2.0 * theta * self.inv_t0sq * self.params.C0 * self.gauss(theta)
    }

    /// C″(θ) [F/rad²].
    #[inline]
    pub fn d2capacitance(&self, theta: f64) -> f64 {
        let s = theta * theta * self.inv_t0sq;
        -2.0 * self.inv_t0sq * self.params.C0 * (-s).exp() * (1.0 - 2.0 * s)
    }

    /// One Euler step g(x, V) (Eq. 82).
    #[inline]
    pub fn transition(&self, x: &Vector2<f64>, v: f64) -> Vector2<f64> {
        let (th, om) = (x[0], x[1]);
        let torque = self.cT * v * v * self.dcapacitance(th);
        let om1 = self.a21 * th + self.a22 * om + torque;
        Vector2::new(th + self.params.Ts * self.theta_rate(om, om1), om1)
    }

    /// g(x, V) and its Jacobian G.
    #[inline]
    pub fn transition_linearized(&self, x: &Vector2<f64>, v: f64) -> (Vector2<f64>, Matrix2<f64>) {
        self.transition_linearized_with(x, v, self.gauss(x[0]))
    }

    /// The same, given e = exp(−(θ/θ0)²) at x.
    #[inline]
    fn transition_linearized_with(&self, x: &Vector2<f64>, v: f64, e: f64) -> (Vector2<f64>, Matrix2<f64>) {
        let (th, om) = (x[0], x[1]);
        let s = th * th * self.inv_t0sq;
        let ce = self.params.C0 * e;
        let v2 = self.cT * v * v;
        let c1 = -2.0 * th * self.inv_t0sq * ce;
        let c2 = -2.0 * self.inv_t0sq * ce * (1.0 - 2.0 * s);
        let Ts = self.params.Ts;
        let om1 = self.a21 * th + self.a22 * om + v2 * c1;
        let g21 = self.a21 + v2 * c2;
        let G = match self.params.euler {
            Euler::Explicit => Matrix2::new(1.0, Ts, g21, self.a22),
            Euler::SemiImplicit => Matrix2::new(1.0 + Ts * g21, Ts * self.a22, g21, self.a22),
        };
        (Vector2::new(th + Ts * self.theta_rate(om, om1), om1), G)
    }

    /// Predicted measurement ŷ = a_cir·C(c·x) + b_cir of the state x at the filter's time.
    #[inline]
    pub fn measure(&self, x: &Vector2<f64>) -> f64 {
        let thb = (self.c_delay * x)[(0, 0)];
        self.aC0 * self.gauss(thb) + self.y_bias
    }

    /// ŷ and its Jacobian row H = a_cir·C′(c·x)·c.
    #[inline]
    pub fn measure_linearized(&self, x: &Vector2<f64>) -> (f64, RowVector2<f64>) {
        let thb = (self.c_delay * x)[(0, 0)];
        let e = self.aC0 * self.gauss(thb);
        let dh = -2.0 * thb * self.inv_t0sq * e;
        (e + self.y_bias, self.c_delay * dh)
    }

    /// EKF prediction over one sample with the drive V at its start (Algorithm 1, step 1).
    #[inline]
    pub fn ekf_predict(&self, est: &Estimate, v: f64) -> Estimate {
        let (x, G) = self.transition_linearized(&est.x, v);
        Estimate { x, P: symmetrize(&(G * est.P * G.transpose() + self.Q)) }
    }

    /// EKF update of the prior with y (Algorithm 1, steps 2–3), Joseph form. NaN y: the prior,
    /// `skipped_nan`.
    #[inline]
    pub fn ekf_update(&self, prior: &Estimate, y: f64) -> Result<(Estimate, UpdateInfo), EkfError> {
        let mut info = UpdateInfo::default();
        if y.is_nan() {
            info.skipped_nan = true;
            return Ok((*prior, info));
        }
        let (yhat, H) = self.measure_linearized(&prior.x);
        let (post, nis) = scalar_update_joseph(prior, &H, y - yhat, self.params.R, "y_cap")?;
        check_estimate(&post, "the EKF update")?;
        info.nis = nis;
        info.fused = true;
        Ok((post, info))
    }

    /// One EKF step from the posterior at t_{j−1}: predict with V_{j−1}, update with y (the
    /// measurement that reflects t_j).
    #[inline]
    pub fn ekf_step(&self, post: &Estimate, v: f64, y: f64) -> Result<(Estimate, UpdateInfo), EkfError> {
        let mut xi = Vector2::zeros();
        self.ekf_step_xi(post, v, y, &mut xi)
    }

    /// [`ekf_step`](Self::ekf_step) that also writes the prior mean g(x⁺, V) into `xi`.
    #[inline(always)]
    fn ekf_step_xi(&self, post: &Estimate, v: f64, y: f64, xi: &mut Vector2<f64>) -> Result<(Estimate, UpdateInfo), EkfError> {
        check_measurement(y)?;
        // = ekf_predict then ekf_update, sharing exp(−(θ/θ0)²) between them
        let th = post.x[0];
        let e = self.gauss(th);
        let (x, G) = self.transition_linearized_with(&post.x, v, e);
        *xi = x;
        let prior = Estimate { x, P: symmetrize(&(G * post.P * G.transpose() + self.Q)) };
        let mut info = UpdateInfo::default();
        if y.is_nan() {
            check_estimate(&prior, "the EKF prediction")?;
            info.skipped_nan = true;
            return Ok((prior, info));
        }
        // (with a measurement, a bad prior shows as S ≤ 0 or in the posterior's check)
        let thb = (self.c_delay * x)[(0, 0)];
        let eb = self.aC0 * e * exp_near_zero(-(thb - th) * (thb + th) * self.inv_t0sq);
        let H = self.c_delay * (-2.0 * thb * self.inv_t0sq * eb);
        let (post, nis) = scalar_update_joseph(&prior, &H, y - (eb + self.y_bias), self.params.R, "y_cap")?;
        check_estimate(&post, "the EKF update")?;
        info.nis = nis;
        info.fused = true;
        Ok((post, info))
    }

    /// Cholesky factor of P for the sigma points, repaired if needed (module docs, guard 1).
    #[inline]
    fn sigma_factor(&self, P: &Matrix2<f64>) -> Option<((f64, f64, f64), bool)> {
        if let Some(l) = chol2(P) {
            return Some((l, false));
        }
        let Ps = symmetrize(P);
        let d = Matrix2::new(Ps[(0, 0)].abs(), 0.0, 0.0, Ps[(1, 1)].abs());
        JITTER.iter().find_map(|&eps| chol2(&(Ps + d * eps))).map(|l| (l, true))
    }

    /// One UKF step from the posterior at t_{j−1} (module docs), with the guard. Errors only if
    /// the EKF fallback fails too.
    #[inline]
    pub fn ukf_step(&self, post: &Estimate, v: f64, y: f64) -> Result<(Estimate, UpdateInfo), EkfError> {
        let mut xi = Vector2::zeros();
        self.ukf_step_xi(post, v, y, &mut xi)
    }

    /// [`ukf_step`](Self::ukf_step) that also writes g(x⁺, V) (the central sigma point
    /// propagated) into `xi`.
    #[inline]
    fn ukf_step_xi(&self, post: &Estimate, v: f64, y: f64, xi: &mut Vector2<f64>) -> Result<(Estimate, UpdateInfo), EkfError> {
        check_measurement(y)?;
        let mut info = UpdateInfo::default();
        if let Some((l, repaired)) = self.sigma_factor(&post.P) {
            info.cholesky_repair = repaired;
            if let Some(est) = self.ukf_core(&post.x, l, v, y, &mut info, xi) {
                return Ok((est, info));
            }
        }
        let (est, mut fb) = self.ekf_step_xi(post, v, y, xi)?;
        fb.cholesky_repair = info.cholesky_repair;
        fb.joseph_repair = info.joseph_repair;
        fb.ekf_fallback = true;
        Ok((est, fb))
    }

    /// The unscented predict + update from mean x and Cholesky factor l of P. None: the result
    /// is unusable even after the Joseph repair (the caller falls back to the EKF).
    #[inline]
    fn ukf_core(&self, x: &Vector2<f64>, l: (f64, f64, f64), v: f64, y: f64, info: &mut UpdateInfo, xi: &mut Vector2<f64>) -> Option<Estimate> {
        let w = &self.weights;
        let Ts = self.params.Ts;
        let (th, om) = (x[0], x[1]);
        let (u, d1, d2) = (w.gamma * l.0, w.gamma * l.1, w.gamma * l.2);
        // sigma points (θ, ω): 0 (θ, ω), 1 (θ+u, ω+d1), 2 (θ, ω+d2), 3 (θ−u, ω−d1), 4 (θ, ω−d2);
        // the torque term at the three distinct angles
        // exp(−(θ/θ0)²) once; at θ ± u through the factor e^{−(±2θu + u²)/θ0²}
        let inv = self.inv_t0sq;
        let e0 = self.gauss(th);
        let (tp, tm) = (th + u, th - u);
        let ep = e0 * exp_near_zero(-(2.0 * th + u) * u * inv);
        let em = e0 * exp_near_zero((2.0 * th - u) * u * inv);
        // torque: (Ts/2J)·V²·C′(θ), C′(θ) = −2θ/θ0²·C0·e
        let kv = self.cT * v * v * (-2.0 * inv * self.params.C0);
        let (f0, fp, fm) = (kv * th * e0, kv * tp * ep, kv * tm * em);
        let sig = [(th, om, f0, e0), (tp, om + d1, fp, ep), (th, om + d2, f0, e0), (tm, om - d1, fm, em), (th, om - d2, f0, e0)];
        let mut X = [Vector2::zeros(); 5];
        let mut Y = [0.0; 5];
        for ((Xi, Yi), &(t, o, f, e)) in X.iter_mut().zip(Y.iter_mut()).zip(sig.iter()) {
            let o1 = self.a21 * t + self.a22 * o + f;
            *Xi = Vector2::new(t + Ts * self.theta_rate(o, o1), o1);
            // measured angle and its Gaussian from the sigma point's own
            let tb = (self.c_delay * *Xi)[(0, 0)];
            *Yi = self.aC0 * e * exp_near_zero(-(tb - t) * (tb + t) * inv) + self.y_bias;
        }
        *xi = X[0];
        let xm = X[0] * w.wm0 + (X[1] + X[2] + X[3] + X[4]) * w.wi;
        let ym = w.wm0 * Y[0] + w.wi * (Y[1] + Y[2] + Y[3] + Y[4]);
        let mut Pm = self.Q;
        let mut Pxy = Vector2::zeros();
        let mut S = self.params.R;
        for i in 0..5 {
            let wc = if i == 0 { w.wc0 } else { w.wi };
            let dx = X[i] - xm;
            let dy = Y[i] - ym;
            Pm += dx * dx.transpose() * wc;
            Pxy += dx * (wc * dy);
            S += wc * dy * dy;
        }
        let Pm = symmetrize(&Pm);
        if y.is_nan() {
            info.skipped_nan = true;
            let prior = Estimate { x: xm, P: Pm };
            return if is_pd2(&Pm) && xm.iter().all(|v| v.is_finite()) { Some(prior) } else { None };
        }
        let nu = y - ym;
        let mut est = None;
        if S > 0.0 && S.is_finite() {
            let K = Pxy / S;
            let P = symmetrize(&(Pm - K * K.transpose() * S));
            let xp = xm + K * nu;
            if is_pd2(&P) && xp.iter().all(|v| v.is_finite()) {
                est = Some(Estimate { x: xp, P });
            }
        }
        if est.is_none() {
            info.joseph_repair = true;
            let (e, S2) = self.joseph_posterior(&xm, &Pm, &Pxy, nu)?;
            S = S2;
            est = Some(e);
        }
        info.fused = true;
        info.nis = nu * nu / S;
        est
    }

    /// Guard 2: the posterior in Joseph form with the statistical linearisation
    /// H = P_xyᵀ·(P⁻)⁻¹ (equal to P⁻ − K·S·Kᵀ in exact arithmetic for a consistent P_xy, and
    /// positive definite by construction for a positive definite P⁻). Returns it and its S;
    /// None if P⁻ is singular or the result is not positive definite and finite.
    fn joseph_posterior(&self, xm: &Vector2<f64>, Pm: &Matrix2<f64>, Pxy: &Vector2<f64>, nu: f64) -> Option<(Estimate, f64)> {
        let R = self.params.R;
        let H = Pxy.transpose() * Pm.try_inverse()?;
        let S = (H * Pm * H.transpose())[(0, 0)] + R;
        if !(S > 0.0 && S.is_finite()) {
            return None;
        }
        let K = Pm * H.transpose() / S;
        let A = Matrix2::identity() - K * H;
        let P = symmetrize(&(A * Pm * A.transpose() + K * K.transpose() * R));
        let x = xm + K * nu;
        if is_pd2(&P) && x.iter().all(|v| v.is_finite()) {
            Some((Estimate { x, P }, S))
        } else {
            None
        }
    }

    /// One step of the filter `kind`.
    #[inline]
    pub fn step(&self, kind: FilterKind, post: &Estimate, v: f64, y: f64) -> Result<(Estimate, UpdateInfo), EkfError> {
        match kind {
            FilterKind::Ekf => self.ekf_step(post, v, y),
            FilterKind::Ukf => self.ukf_step(post, v, y),
        }
    }
}

/// NaN is missing (fine), ±∞ is a fault upstream.
#[inline]
fn check_measurement(y: f64) -> Result<(), EkfError> {
    if y.is_infinite() {
        Err(EkfError::InfiniteMeasurement { what: "y_cap", value: y })
    } else {
        Ok(())
    }
}

/// Counters over a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FilterStats {
    /// samples consumed
    pub samples: u64,
    /// samples whose measurement refers to a time before the start (the first `lag`)
    pub warmup: u64,
    /// measurements fused
    pub updates: u64,
    /// NaN measurements skipped
    pub skipped_nan: u64,
    /// UKF guard events (module docs)
    pub cholesky_repairs: u64,
    pub joseph_repairs: u64,
    pub ekf_fallbacks: u64,
}

/// What [`ScannerEstimator::step`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// the filter step (None during the warm-up)
    pub info: Option<UpdateInfo>,
    /// a motion period completed on the delayed time line at this sample
    pub period: Option<Period>,
}

/// The streaming present-time estimate is recomputed exactly every this many windows (lag + 1
/// samples): the amortised cost of the exact loop is 1/PRESENT_RESYNC model steps per sample,
/// and the first-order error of the slide accumulates in between (`streaming_present_…` test).
const PRESENT_RESYNC: u64 = 4;

/// The streaming estimator: the model, the delayed posterior, the drive ring and the period
/// metrics of the estimate. One call of [`step`](Self::step) per sample; allocation-free after
/// `new`; serialisable (FMU state).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScannerEstimator {
    model: ScannerModel,
    /// posterior at the delayed sample `j_est()` (the initial estimate before the first update)
    est: Estimate,
    /// samples consumed
    n: u64,
    /// time of sample 0 [s]
    t_start: f64,
    /// drive samples, sample i at index i mod len (len = lag + 2)
    drive: Vec<f64>,
    /// n mod len: the slot of the next sample
    head: usize,
    stats: FilterStats,
    metrics: PeriodMetrics,
    /// The present-time estimate at t_n (what [`predict_ahead`](Self::predict_ahead) computes),
    /// maintained incrementally ([`present`](Self::present)).
    present: Estimate,
    /// Jacobian of the window's propagation, ∂x_n/∂x_j, and its accumulated process noise W
    /// (P_present = Φ·P_j·Φᵀ + W).
    phi: Matrix2<f64>,
    w: Matrix2<f64>,
    /// G_i of the window's step with drive i, in the drive ring's slots.
    jac: Vec<Matrix2<f64>>,
    /// incremental steps since the last exact recomputation
    since_sync: u64,
}

impl ScannerEstimator {
    /// An estimator whose sample 0 is at `t_start`, with the default period metrics.
    pub fn new(params: ScannerParams, t_start: f64) -> Result<Self, String> {
        Self::with_metrics(params, t_start, PeriodMetricsConfig::for_sampling(params.Ts))
    }

    pub fn with_metrics(params: ScannerParams, t_start: f64, metrics: PeriodMetricsConfig) -> Result<Self, String> {
        if !t_start.is_finite() {
            return Err(format!("start time {t_start} must be finite"));
        }
        let model = ScannerModel::new(params)?;
        Ok(ScannerEstimator {
            est: params.initial_estimate(),
            n: 0,
            t_start,
            drive: vec![f64::NAN; model.lag + 2],
            head: 0,
            stats: FilterStats::default(),
            metrics: PeriodMetrics::new(metrics)?,
            present: params.initial_estimate(),
            phi: Matrix2::identity(),
            w: Matrix2::zeros(),
            jac: vec![Matrix2::identity(); model.lag + 2],
            since_sync: 0,
            model,
        })
    }

    /// Becomes a copy of `src` (an estimator with the same parameters) without allocating:
    /// the FMU keeps a copy to roll a multi-sample step back when one of its samples fails.
    pub fn copy_from(&mut self, src: &ScannerEstimator) {
        self.model = src.model;
        self.est = src.est;
        self.n = src.n;
        self.t_start = src.t_start;
        self.drive.clear();
        self.drive.extend_from_slice(&src.drive);
        self.head = src.head;
        self.stats = src.stats;
        self.metrics.copy_from(&src.metrics);
        self.present = src.present;
        self.phi = src.phi;
        self.w = src.w;
        self.jac.clear();
        self.jac.extend_from_slice(&src.jac);
        self.since_sync = src.since_sync;
    }

    /// Moves sample 0 to `t_start`; only before the first sample.
    pub fn set_start_time(&mut self, t_start: f64) -> Result<(), String> {
        if self.n != 0 {
            return Err(format!("the start time cannot change after {} samples", self.n));
        }
        if !t_start.is_finite() {
            return Err(format!("start time {t_start} must be finite"));
        }
        self.t_start = t_start;
        Ok(())
    }

    /// Replaces the filter's posterior (tests of failure handling only).
    #[cfg(test)]
    pub fn force_estimate_for_tests(&mut self, e: Estimate) {
        self.est = e;
    }

    /// Back to the initial state (allocations kept).
    pub fn reset(&mut self) {
        self.est = self.model.params.initial_estimate();
        self.n = 0;
        self.head = 0;
        self.drive.iter_mut().for_each(|v| *v = f64::NAN);
        self.stats = FilterStats::default();
        self.metrics.reset();
        self.present = self.est;
        self.phi = Matrix2::identity();
        self.w = Matrix2::zeros();
        self.jac.iter_mut().for_each(|g| *g = Matrix2::identity());
        self.since_sync = 0;
    }

    /// An estimator read back from untrusted bytes (an FMU state) is one that `fresh` (built
    /// by [`with_metrics`](Self::with_metrics) from the same parameters and metrics
    /// configuration) can have become through [`step`](Self::step)s from some start time:
    /// - the model (every constant derived from the parameters) and the window lengths equal
    ///   `fresh`'s;
    /// - `head` is n mod the window length; the drive samples of the last lag + 2 samples are
    ///   finite, slots not written yet NaN;
    /// - the counters agree with n: samples = n, warmup = min(n, lag), updates + skipped_nan =
    ///   n − warmup, no guard event beyond that (none for the EKF), since_sync at most the
    ///   resync period 4·(lag + 1) and the samples since the warm-up;
    /// - the posterior is finite, symmetric and positive definite (the initial estimate until
    ///   the first update); the present estimate, Φ, W and the window's Jacobians finite
    ///   unless `outputs_finite` is false (a state saved after an output went non-finite);
    /// - the period metrics were fed the n − warmup delayed samples, the last at t_j;
    /// - before the first sample, everything but the start time is `fresh`'s.
    pub fn check_restored(&self, fresh: &Self, outputs_finite: bool) -> Result<(), String> {
        let m = &self.model;
        same("lag", &m.lag, &fresh.model.lag)?;
        same_encoding("the model's constants", m, &fresh.model)?;
        let (n, lag) = (self.n, m.lag as u64);
        finite("t_start", self.t_start)?;
        finite("the time of sample n", self.sample_time(n))?;
        let len = self.drive.len();
        same("drive window length", &len, &fresh.drive.len())?;
        same("jac window length", &self.jac.len(), &fresh.jac.len())?;
        ensure(self.head as u64 == n % len as u64, || format!("head = {} is not n mod the drive window length (n = {n}, length {len})", self.head))?;
        for (s, v) in self.drive.iter().enumerate() {
            let written = n >= len as u64 || (s as u64) < n;
            ensure(if written { v.is_finite() } else { v.is_nan() }, || {
                format!("drive[{s}] = {v} {} (n = {n})", if written { "is not finite" } else { "is written, but no sample went there yet" })
            })?;
        }
        let st = &self.stats;
        ensure(st.samples == n, || format!("stats.samples = {} is not n = {n}", st.samples))?;
        let warmup = n.min(lag);
        ensure(st.warmup == warmup, || format!("stats.warmup = {} is not min(n, lag) = {warmup}", st.warmup))?;
        let filtered = n - warmup;
        ensure(st.updates.checked_add(st.skipped_nan) == Some(filtered), || {
            format!("stats.updates + stats.skipped_nan = {} + {} is not the {filtered} samples after the warm-up", st.updates, st.skipped_nan)
        })?;
        let ukf = m.params.filter == FilterKind::Ukf;
        for (name, c) in [("cholesky_repairs", st.cholesky_repairs), ("joseph_repairs", st.joseph_repairs), ("ekf_fallbacks", st.ekf_fallbacks)] {
            ensure(c <= filtered && (ukf || c == 0), || format!("stats.{name} = {c} exceeds the {} UKF samples after the warm-up", if ukf { filtered } else { 0 }))?;
        }
        self.est.check_restored("est")?;
        ensure(is_pd2(&self.est.P), || format!("est: P = {:?} is not positive definite", self.est.P))?;
        if n <= lag {
            ensure(same_bits(&self.est, &fresh.est), || format!("est = {:?} differs from the initial estimate before the first update (n = {n}, lag {lag})", self.est))?;
        }
        if outputs_finite {
            all_finite("present.x", self.present.x.iter())?;
            all_finite("present.P", self.present.P.iter())?;
            all_finite("phi", self.phi.iter())?;
            all_finite("w", self.w.iter())?;
            all_finite("jac", self.jac.iter().flat_map(|g| g.iter()))?;
        }
        let resync = (PRESENT_RESYNC * (lag + 1)).min(n.saturating_sub(lag + 2));
        ensure(self.since_sync <= resync, || format!("since_sync = {} exceeds {resync} (resync period {}, n = {n})", self.since_sync, PRESENT_RESYNC * (lag + 1)))?;
        // the metrics' sample i is the delayed sample j = i
        self.metrics.check_restored(&fresh.metrics, filtered, &|i| self.sample_time(i)).map_err(|e| format!("period metrics: {e}"))?;
        if n == 0 {
            // nothing happened yet but (perhaps) the choice of the start time
            let new = ScannerEstimator { t_start: self.t_start, ..fresh.clone() };
            let enc = |x: &Self| bincode::serialize(x).map_err(|e| e.to_string());
            ensure(enc(self)? == enc(&new)?, || {
                format!("before the first sample the estimator is not a new one (present {:?}, phi {:?}, w {:?}, window Jacobians or metrics changed)", self.present, self.phi, self.w)
            })?;
        }
        Ok(())
    }

    pub fn model(&self) -> &ScannerModel {
        &self.model
    }

    pub fn params(&self) -> &ScannerParams {
        &self.model.params
    }

    pub fn stats(&self) -> &FilterStats {
        &self.stats
    }

    /// Samples consumed.
    pub fn samples(&self) -> u64 {
        self.n
    }

    /// Time of sample 0 [s].
    pub fn t_start(&self) -> f64 {
        self.t_start
    }

    /// The period metrics of the estimate (delayed time line).
    pub fn metrics(&self) -> &PeriodMetrics {
        &self.metrics
    }

    /// Time of sample i.
    #[inline]
    pub fn sample_time(&self, i: u64) -> f64 {
        self.t_start + i as f64 * self.model.params.Ts
    }

    /// Delayed sample index of `est`: n − 1 − lag once the filter runs, else 0.
    #[inline]
    fn j_est(&self) -> u64 {
        self.n.saturating_sub(self.model.lag as u64 + 1)
    }

    /// First sample of the window [j, n) that the present estimate propagates over: `j_est()`,
    /// and never more than the drive ring holds (lag + 1 samples, also for a state whose
    /// counters were not checked: the loops over the window are bounded by the ring's size).
    #[inline]
    fn window_start(&self) -> u64 {
        self.j_est().max(self.n.saturating_sub(self.drive.len().saturating_sub(1) as u64))
    }

    /// Slot of sample i, n − len ≤ i < n (no division: one conditional subtraction).
    #[inline]
    fn slot(&self, i: u64) -> usize {
        let len = self.drive.len();
        let s = self.head + len - (self.n - i) as usize;
        if s >= len {
            s - len
        } else {
            s
        }
    }

    #[inline]
    fn drive_at(&self, i: u64) -> f64 {
        self.drive[self.slot(i)]
    }

    /// Stores the drive of sample n and advances n.
    #[inline]
    fn push_drive(&mut self, v: f64) {
        self.drive[self.head] = v;
        self.head += 1;
        if self.head == self.drive.len() {
            self.head = 0;
        }
        self.n += 1;
    }

    /// The filter's posterior and its time t_j (delayed by the lag), None before the first
    /// update (the first `lag` samples).
    pub fn delayed_estimate(&self) -> Option<(f64, &Estimate)> {
        if self.n > self.model.lag as u64 {
            Some((self.sample_time(self.j_est()), &self.est))
        } else {
            None
        }
    }

    /// The last complete motion period of the estimate (delayed time line).
    pub fn last_period(&self) -> Option<&Period> {
        self.metrics.last()
    }

    /// The estimate at the next sample instant t_n given every sample so far: the delayed
    /// posterior propagated with the stored drive (EKF prediction: mean through g, covariance
    /// through G·P·Gᵀ + Q, for both filters) — the FMU's output at t + h. Costs lag + 1 model
    /// steps; before any update it is the initial state propagated open loop. The streaming
    /// [`present`](Self::present) is the same estimate maintained at O(1) per sample.
    pub fn predict_ahead(&self) -> Estimate {
        let mut e = self.est;
        for i in self.window_start()..self.n {
            e = self.model.ekf_predict(&e, self.drive_at(i));
        }
        e
    }

    /// [`predict_ahead`](Self::predict_ahead), maintained incrementally by [`step`](Self::step):
    /// when the window [j, n) slides by one sample and the filter moves the delayed estimate
    /// from ξ_j = g(x_{j−1}⁺) to x_j⁺, the exact answer is F(x_j⁺) with F the window's
    /// propagation, and F(ξ_j) is the previous present estimate propagated one more step; so
    ///
    /// ```text
    /// x_n ≈ g(x_{n−1}, V_{n−1}) + Φ·(x_j⁺ − ξ_j),      Φ ← G_{n−1}·Φ·G_{j−1}⁻¹
    /// P_n = Φ·P_j⁺·Φᵀ + W,                           W ← G_{n−1}·W·G_{n−1}ᵀ + Q − Φ·Q·Φᵀ
    /// ```
    ///
    /// (first order in the correction x_j⁺ − ξ_j, which is one Kalman gain times an innovation;
    /// Φ and W slide by one Jacobian in and one out). Every 4·(lag + 1) samples, during the warm-up,
    /// and whenever an update is not a plain slide, it is recomputed exactly (the loop of
    /// `predict_ahead`, which also refills the Jacobians). Cost: two model steps, a 2×2 inverse
    /// and a few 2×2 products per sample, plus one amortised exact step; a test bounds its
    /// distance to `predict_ahead`.
    #[inline]
    pub fn present(&self) -> &Estimate {
        &self.present
    }

    /// The exact recomputation of [`present`](Self::present) (and of Φ, W and the window's
    /// Jacobians).
    fn resync_present(&mut self) {
        let mut e = self.est;
        let mut phi = Matrix2::identity();
        let mut w = Matrix2::zeros();
        let Q = self.model.Q;
        for i in self.window_start()..self.n {
            let (x, G) = self.model.transition_linearized(&e.x, self.drive_at(i));
            e = Estimate { x, P: symmetrize(&(G * e.P * G.transpose() + Q)) };
            phi = G * phi;
            w = G * w * G.transpose() + Q;
            let s = self.slot(i);
            self.jac[s] = G;
        }
        self.present = e;
        self.phi = phi;
        self.w = symmetrize(&w);
        self.since_sync = 0;
    }

    /// Advances `present` after a committed sample; `xi`: ξ_j = g(x_{j−1}⁺, V_{j−1}) when the
    /// sample slid the window by one (None: recompute exactly).
    #[inline]
    fn advance_present(&mut self, xi: Option<Vector2<f64>>) {
        let lag = self.model.lag as u64;
        let Some(xi) = xi else { return self.resync_present() };
        if self.since_sync >= PRESENT_RESYNC * (lag + 1) || self.n < lag + 3 {
            return self.resync_present();
        }
        let j = self.j_est();
        let g_out = self.jac[self.slot(j - 1)];
        let det = g_out[(0, 0)] * g_out[(1, 1)] - g_out[(0, 1)] * g_out[(1, 0)];
        if !(det.abs() > 1e-12) {
            return self.resync_present();
        }
        let g_out_inv = Matrix2::new(g_out[(1, 1)], -g_out[(0, 1)], -g_out[(1, 0)], g_out[(0, 0)]) / det;
        let v_front = self.drive_at(self.n - 1);
        let (x_front, g_in) = self.model.transition_linearized(&self.present.x, v_front);
        let s = self.slot(self.n - 1);
        self.jac[s] = g_in;
        self.phi = g_in * self.phi * g_out_inv;
        // Q = Q_theta·b·bᵀ (Eq. 84, rank one): Φ·Q·Φᵀ = Q_theta·(Φb)(Φb)ᵀ
        let Ts = self.model.params.Ts;
        let pb = self.phi * Vector2::new(0.5 * Ts * Ts, Ts);
        self.w = g_in * self.w * g_in.transpose() + self.model.Q - pb * pb.transpose() * self.model.params.Q_theta;
        let x = x_front + self.phi * (self.est.x - xi);
        let P = symmetrize(&(self.phi * self.est.P * self.phi.transpose() + self.w));
        self.present = Estimate { x, P };
        self.since_sync += 1;
    }

    /// One sample: the drive `v` [V] and the measurement `y` [V] at t_n (both as set at the
    /// start of the communication step). An error (infinite y, non-finite v, or a filter step
    /// that failed, [`EkfError`]) leaves the estimator unchanged.
    #[inline]
    pub fn step(&mut self, v: f64, y: f64) -> Result<StepReport, EkfError> {
        if !v.is_finite() {
            return Err(EkfError::InfiniteMeasurement { what: "v_drive", value: v });
        }
        check_measurement(y)?;
        let lag = self.model.lag as u64;
        let k = self.n;
        if k < lag {
            self.push_drive(v);
            self.stats.samples += 1;
            self.stats.warmup += 1;
            self.resync_present();
            return Ok(StepReport { info: None, period: None });
        }
        let j = k - lag;
        let (est, info, xi) = if j == 0 {
            // the initial estimate is at t_0: nothing to predict yet, only the update
            let (e, i) = match self.model.params.filter {
                FilterKind::Ekf => self.model.ekf_update(&self.est, y)?,
                FilterKind::Ukf => self.ukf_update_only(y)?,
            };
            (e, i, None)
        } else {
            let v_prev = self.drive_at(j - 1);
            let mut xi = Vector2::zeros();
            let (e, i) = match self.model.params.filter {
                FilterKind::Ekf => self.model.ekf_step_xi(&self.est, v_prev, y, &mut xi)?,
                FilterKind::Ukf => self.model.ukf_step_xi(&self.est, v_prev, y, &mut xi)?,
            };
            (e, i, Some(xi))
        };
        // commit
        self.push_drive(v);
        self.est = est;
        self.advance_present(xi);
        let s = &mut self.stats;
        s.samples += 1;
        s.updates += info.fused as u64;
        s.skipped_nan += info.skipped_nan as u64;
        s.cholesky_repairs += info.cholesky_repair as u64;
        s.joseph_repairs += info.joseph_repair as u64;
        s.ekf_fallbacks += info.ekf_fallback as u64;
        let period = self.metrics.push(self.sample_time(j), self.drive_at(j), est.x[0]);
        Ok(StepReport { info: Some(info), period })
    }

    /// Unscented update of the initial estimate at the first delayed sample (nothing to predict
    /// yet): sigma points drawn from the prior and measured directly; the EKF update if that
    /// fails (counted as a fallback).
    fn ukf_update_only(&self, y: f64) -> Result<(Estimate, UpdateInfo), EkfError> {
        let m = &self.model;
        let prior = &self.est;
        let mut info = UpdateInfo::default();
        if y.is_nan() {
            info.skipped_nan = true;
            return Ok((*prior, info));
        }
        let Some(((l00, l10, l11), repaired)) = m.sigma_factor(&prior.P) else {
            let (e, mut i) = m.ekf_update(prior, y)?;
            i.ekf_fallback = true;
            return Ok((e, i));
        };
        info.cholesky_repair = repaired;
        let w = &m.weights;
        let x = prior.x;
        let g = w.gamma;
        let dX = [
            Vector2::zeros(),
            Vector2::new(g * l00, g * l10),
            Vector2::new(0.0, g * l11),
            Vector2::new(-g * l00, -g * l10),
            Vector2::new(0.0, -g * l11),
        ];
        let mut Y = [0.0; 5];
        for (Yi, d) in Y.iter_mut().zip(dX.iter()) {
            *Yi = m.measure(&(x + d));
        }
        let ym = w.wm0 * Y[0] + w.wi * (Y[1] + Y[2] + Y[3] + Y[4]);
        // the sample mean of the sigma points is x (symmetric set), so dx = dX
        let (mut S, mut Pxy) = (m.params.R, Vector2::zeros());
        for i in 0..5 {
            let wc = if i == 0 { w.wc0 } else { w.wi };
            let dy = Y[i] - ym;
            S += wc * dy * dy;
            Pxy += dX[i] * (wc * dy);
        }
        let K = Pxy / S;
        let P = symmetrize(&(prior.P - K * K.transpose() * S));
        let xp = x + K * (y - ym);
        if S > 0.0 && is_pd2(&P) && xp.iter().all(|v| v.is_finite()) {
            info.fused = true;
            info.nis = (y - ym) * (y - ym) / S;
            Ok((Estimate { x: xp, P }, info))
        } else {
            let (e, mut i) = m.ekf_update(prior, y)?;
            i.cholesky_repair = repaired;
            i.ekf_fallback = true;
            Ok((e, i))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::period_metrics::{score_periods, PeriodScore};
    use mems_core::noise::Rng;
    use std::f64::consts::PI;

    const F_DR: f64 = 31.12e3;
    /// the AMDM chain's calibrated phase delay with its default components (sensing::amdm)
    const DELAY: f64 = 17.58e-6;

    /// θ(t) = A·sin(π·f_dr·t + ψ): a steady parametric resonance at half the drive frequency.
    #[derive(Clone, Copy)]
    struct Truth {
        A: f64,
        psi: f64,
    }

    impl Truth {
        fn x(&self, t: f64) -> Vector2<f64> {
            let w = PI * F_DR;
            let (s, c) = (w * t + self.psi).sin_cos();
            Vector2::new(self.A * s, self.A * w * c)
        }
    }

    fn drive(t: f64) -> f64 {
        30.0 + 30.0 * (2.0 * PI * F_DR * t).sin()
    }

    /// Samples t_k = k·Ts: drive v_k, measurement y_k = a_cir·C(θ(t_k − d)) + b_cir + N(0, R).
    struct Record {
        t: Vec<f64>,
        v: Vec<f64>,
        y: Vec<f64>,
        truth: Vec<Vector2<f64>>,
    }

    fn record(p: &ScannerParams, tr: Truth, delay: f64, secs: f64, seed: u64) -> Record {
        let m = ScannerModel::new(*p).expect("params");
        let n = (secs / p.Ts).round() as usize;
        let mut rng = Rng::new(seed);
        let sr = p.R.sqrt();
        let mut r = Record { t: Vec::with_capacity(n), v: Vec::with_capacity(n), y: Vec::with_capacity(n), truth: Vec::with_capacity(n) };
        for k in 0..n {
            let t = k as f64 * p.Ts;
            r.t.push(t);
            r.v.push(drive(t));
            r.y.push(p.a_cir * m.capacitance(tr.x(t - delay)[0]) + p.b_cir + rng.gaussian(sr));
            r.truth.push(tr.x(t));
        }
        r
    }

    /// Everything a run produced: the delayed posteriors (index = delayed sample j), the
    /// estimate's periods, the stats, the present-time estimates at the end.
    struct Run {
        est: Vec<Estimate>,
        periods: Vec<Period>,
        stats: FilterStats,
        ahead: Estimate,
    }

    fn run(p: &ScannerParams, r: &Record) -> Run {
        let mut f = ScannerEstimator::new(*p, 0.0).expect("estimator");
        let mut out = Run { est: Vec::with_capacity(r.v.len()), periods: Vec::new(), stats: FilterStats::default(), ahead: f.predict_ahead() };
        for k in 0..r.v.len() {
            let rep = f.step(r.v[k], r.y[k]).expect("step");
            if rep.info.is_some() {
                out.est.push(*f.delayed_estimate().expect("running").1);
            }
            if let Some(q) = rep.period {
                out.periods.push(q);
            }
        }
        out.stats = *f.stats();
        out.ahead = f.predict_ahead();
        out
    }

    /// The same metrics on the truth, sign-aligned: `sign` = −1 feeds −θ.
    fn truth_periods(r: &Record, Ts: f64, sign: f64) -> Vec<Period> {
        let mut m = PeriodMetrics::new(PeriodMetricsConfig::for_sampling(Ts)).expect("config");
        r.t.iter()
            .zip(r.v.iter())
            .zip(r.truth.iter())
            .filter_map(|((&t, &v), x)| m.push(t, v, sign * x[0]))
            .collect()
    }

    /// θ RMSE of the delayed posteriors against sign·truth after `skip` samples.
    fn theta_rmse(run: &Run, r: &Record, sign: f64, skip: usize) -> f64 {
        let e2: f64 = run.est.iter().zip(r.truth.iter()).skip(skip).map(|(e, x)| (e.x[0] - sign * x[0]).powi(2)).sum();
        (e2 / (run.est.len() - skip) as f64).sqrt()
    }

    /// Scores over the periods after `t_skip` (the convergence), paired within ¼ drive period.
    fn score(run: &Run, truth: &[Period], t_skip: f64) -> PeriodScore {
        let est: Vec<Period> = run.periods.iter().filter(|q| q.t_peak > t_skip).copied().collect();
        score_periods(&est, truth, 0.25 / F_DR)
    }

    /// Q_θ of the tests that need a tracking filter: the value the NIS-consistency rule selects
    /// on a training record (`both_filters_track_and_are_compared` re-derives and checks it).
    /// Table 5.2's 1e11 leaves the filters trusting a model that grows 1.4 % per period
    /// (explicit Euler) against a steady motion: they lag by ≈ 21° (printed there).
    const Q_TEST: f64 = 1e14;

    fn params(filter: FilterKind, delay: f64, tr: Truth, err: f64) -> ScannerParams {
        let x0 = tr.x(0.0);
        let wn = (1.10e-4f64 / 1.15e-14).sqrt();
        ScannerParams {
            filter,
            delay,
            // initialised from the reference at the start of the record (as the dissertation),
            // with an error of `err` (relative) in both components
            theta_init: x0[0] + err * tr.A,
            omega_init: x0[1] - err * tr.A * wn,
            P_theta_init: (0.1 * tr.A).powi(2),
            P_omega_init: (0.1 * tr.A * wn).powi(2),
            Q_theta: Q_TEST,
            ..ScannerParams::default()
        }
    }

    /// The streaming present-time estimate equals `predict_ahead` (the exact propagation of the
    /// delayed posterior over the window) at every sample, for both filters, from a start 20 %
    /// off (large corrections while converging) through 3 ms of tracking: |Δθ| and |Δω| within
    /// 1 % of the estimate's σ, P within 1e-3 relative (measured 2.4e-3 σ, 1.8e-3 σ, 3.4e-4 for
    /// the EKF: the first-order error of the slide between the exact recomputations).
    /// Also across an FMU-style rollback (copy_from) and a NaN measurement (skipped update).
    #[test]
    fn streaming_present_equals_predict_ahead() {
        let tr = Truth { A: 0.0625, psi: 0.9 };
        for filter in [FilterKind::Ekf, FilterKind::Ukf] {
            let p = params(filter, DELAY, tr, 0.2);
            let r = record(&p, tr, DELAY, 3e-3, 11);
            let mut f = ScannerEstimator::new(p, 0.0).expect("estimator");
            let mut backup = f.clone();
            let (mut dth, mut dom, mut dp) = (0.0f64, 0.0f64, 0.0f64);
            for k in 0..r.v.len() {
                let y = if k == 20_000 { f64::NAN } else { r.y[k] };
                if k == 15_000 {
                    // a rolled-back step: the state is restored and the sample replayed
                    backup.copy_from(&f);
                    f.step(r.v[k], r.y[k] + 1.0).expect("step");
                    f.copy_from(&backup);
                }
                f.step(r.v[k], y).expect("step");
                let (a, b) = (*f.present(), f.predict_ahead());
                dth = dth.max((a.x[0] - b.x[0]).abs() / b.P[(0, 0)].sqrt());
                dom = dom.max((a.x[1] - b.x[1]).abs() / b.P[(1, 1)].sqrt());
                dp = dp.max(((a.P - b.P).abs().max() / b.P.abs().max()).abs());
            }
            println!("{filter:?}: streaming present vs predict_ahead: max |dtheta|/sigma {dth:.2e}, |domega|/sigma {dom:.2e}, |dP|/|P| {dp:.2e}");
            assert!(dth < 1e-2 && dom < 1e-2 && dp < 1e-3, "{filter:?}: {dth} {dom} {dp}");
        }
    }

    /// Mean NIS of the EKF over `r` after `t_skip`.
    fn mean_nis(p: &ScannerParams, r: &Record, t_skip: f64) -> f64 {
        let mut f = ScannerEstimator::new(*p, 0.0).expect("estimator");
        let (mut s, mut n) = (0.0, 0u64);
        for k in 0..r.v.len() {
            let rep = f.step(r.v[k], r.y[k]).expect("step");
            if let Some(i) = rep.info {
                if i.fused && r.t[k] > t_skip {
                    s += i.nis;
                    n += 1;
                }
            }
        }
        s / n as f64
    }

    const TRUTH: Truth = Truth { A: 0.0625, psi: 0.9 };

    // ---- model -------------------------------------------------------------------------------

    #[test]
    fn model_is_eq82_and_jacobians_match_finite_differences() {
        let p = ScannerParams { delay: 17.58e-6, ..ScannerParams::default() };
        let m = ScannerModel::new(p).expect("model");
        let (Ts, J, k, b) = (p.Ts, p.J, p.k, p.b);
        let x = Vector2::new(0.043, -3100.0);
        let v = 47.0;
        let c1 = -2.0 * x[0] / (p.theta0 * p.theta0) * p.C0 * (-(x[0] / p.theta0).powi(2)).exp();
        let want = Vector2::new(x[0] + Ts * x[1], -Ts * k / J * x[0] + (1.0 - Ts * b / J) * x[1] + Ts * c1 * v * v / (2.0 * J));
        let g = m.transition(&x, v);
        assert!((g - want).abs().max() < 1e-15 * want.abs().max(), "{g} vs {want}");
        let (g2, G) = m.transition_linearized(&x, v);
        assert_eq!(g, g2);
        // C′, C″ by central differences of C
        let hth = 1e-5;
        let dc = (m.capacitance(x[0] + hth) - m.capacitance(x[0] - hth)) / (2.0 * hth);
        assert!((m.dcapacitance(x[0]) - dc).abs() < 1e-8 * dc.abs(), "{} vs {dc}", m.dcapacitance(x[0]));
        let d2 = (m.dcapacitance(x[0] + hth) - m.dcapacitance(x[0] - hth)) / (2.0 * hth);
        assert!((m.d2capacitance(x[0]) - d2).abs() < 1e-8 * d2.abs());
        // G and H by central differences
        for (i, h) in [(0usize, 1e-6), (1, 1e-2)] {
            let mut e = Vector2::zeros();
            e[i] = h;
            let dg = (m.transition(&(x + e), v) - m.transition(&(x - e), v)) / (2.0 * h);
            assert!((G.column(i) - dg).abs().max() < 1e-7 * dg.abs().max(), "G col {i}: {} vs {dg}", G.column(i));
            let (_, H) = m.measure_linearized(&x);
            let dh = (m.measure(&(x + e)) - m.measure(&(x - e))) / (2.0 * h);
            assert!((H[i] - dh).abs() < 1e-6 * dh.abs(), "H[{i}] = {} vs {dh}", H[i]);
        }
        // the semi-implicit step: ω first, θ with the new ω; its Jacobian by differences too
        let ms = ScannerModel::new(ScannerParams { euler: Euler::SemiImplicit, ..p }).expect("model");
        let gs = ms.transition(&x, v);
        assert_eq!(gs[1], g[1]);
        assert!((gs[0] - (x[0] + Ts * g[1])).abs() < 1e-18);
        let (_, Gs) = ms.transition_linearized(&x, v);
        for (i, h) in [(0usize, 1e-6), (1, 1e-2)] {
            let mut e = Vector2::zeros();
            e[i] = h;
            let dg = (ms.transition(&(x + e), v) - ms.transition(&(x - e), v)) / (2.0 * h);
            assert!((Gs.column(i) - dg).abs().max() < 1e-7 * dg.abs().max(), "Gs col {i}: {} vs {dg}", Gs.column(i));
        }
        // Eq. 84
        let Q = m.Q;
        let Qw = Matrix2::new(Ts.powi(4) / 4.0, Ts.powi(3) / 2.0, Ts.powi(3) / 2.0, Ts * Ts) * 1e11;
        for (a, b) in Q.iter().zip(Qw.iter()) {
            assert!((a - b).abs() <= 1e-15 * b.abs(), "{Q} vs {Qw}");
        }
        assert!(Q.determinant().abs() <= 1e-12 * Q.norm_squared()); // rank one
        // explicit Euler: det G = 1 − Ts·b/J + Ts²·k/J (> 1 here: the model's growth)
        let (_, G0) = m.transition_linearized(&x, 0.0);
        let det = 1.0 - Ts * b / J + Ts * Ts * k / J;
        assert!((G0.determinant() - det).abs() < 1e-15);
        eprintln!("explicit Euler det G = 1 + {:.3e} per sample (free-oscillation growth {:.2e}/sample)", det - 1.0, det.sqrt() - 1.0);
        assert!(det > 1.0);
    }

    #[test]
    fn fused_steps_equal_the_reference_compositions() {
        // ekf_step shares exp(−(θ/θ0)²) between prediction and update (exp_near_zero); the
        // UKF evaluates its Gaussians the same way: both against the plain formulas
        for x in [Vector2::new(0.043, -3100.0), Vector2::new(-0.061, 200.0), Vector2::new(0.35, 9e4), Vector2::new(1e-4, 6000.0)] {
            for delay in [0.0, DELAY] {
                let m = ScannerModel::new(ScannerParams { delay, ..ScannerParams::default() }).expect("model");
                let post = Estimate::new(x, Matrix2::new(4e-8, 3e-4, 3e-4, 9.0));
                let y = m.measure(&m.transition(&x, 41.0)) - 0.02;
                let (a, ia) = m.ekf_step(&post, 41.0, y).expect("step");
                let (b, ib) = m.ekf_update(&m.ekf_predict(&post, 41.0), y).expect("reference");
                assert!((a.x - b.x).abs().max() <= 1e-14 * b.x.abs().max(), "{} vs {}", a.x, b.x);
                assert!((a.P - b.P).abs().max() <= 1e-13 * b.P.abs().max(), "{} vs {}", a.P, b.P);
                assert!((ia.nis - ib.nis).abs() <= 1e-12 * ib.nis.max(1e-300));
                // the polynomial branch and the libm branch of exp_near_zero meet at 2⁻⁸
                for t in [0.0, 1e-6, -3e-3, 1.0 / 256.0, -1.0 / 256.0, 0.0039063, 0.1] {
                    assert!((exp_near_zero(t) - t.exp()).abs() <= 2.0 * f64::EPSILON * t.exp(), "{t}");
                }
            }
        }
        // the UKF's measured sigma points against measure(): a sigma set with NaN y is the
        // unscented prediction, whose mean for a tiny spread is g(x)
        let m = ScannerModel::new(ScannerParams { delay: DELAY, ..ScannerParams::default() }).expect("model");
        let post = Estimate::new(Vector2::new(0.043, -3100.0), Matrix2::new(1e-16, 0.0, 0.0, 1e-10));
        let (u, _) = m.ukf_step(&post, 41.0, f64::NAN).expect("ukf");
        let g = m.transition(&post.x, 41.0);
        assert!((u.x - g).abs().max() <= 1e-12 * g.abs().max());
        let yv = m.measure(&g) + 0.01;
        let (_, iu) = m.ukf_step(&post, 41.0, yv).expect("ukf");
        let (_, ie) = m.ekf_step(&post, 41.0, yv).expect("ekf");
        assert!((iu.nis - ie.nis).abs() < 1e-6 * ie.nis, "{} vs {}", iu.nis, ie.nis);
    }

    #[test]
    fn delay_splits_into_lag_and_subsample_rest() {
        let m = ScannerModel::new(ScannerParams { delay: DELAY, ..ScannerParams::default() }).expect("model");
        assert_eq!(m.lag, 175);
        assert!((m.frac - 0.8).abs() < 1e-6, "{}", m.frac);
        // an integer number of samples (up to rounding of delay/Ts) is exactly that lag
        for (d, lag) in [(0.0, 0usize), (3e-7, 3), (1.7e-5, 170)] {
            let m = ScannerModel::new(ScannerParams { delay: d, ..ScannerParams::default() }).expect("model");
            assert_eq!((m.lag, m.frac), (lag, 0.0), "delay {d}");
            assert_eq!(m.c_delay, RowVector2::new(1.0, 0.0));
        }
        // c·x(t) is θ(t − f·Ts) of the true motion to ≈ 1e-8 rad (third-order terms)
        let tr = TRUTH;
        let mut worst: f64 = 0.0;
        for i in 0..1000 {
            let t = i as f64 * 1.37e-7;
            let thb = (m.c_delay * tr.x(t))[(0, 0)];
            worst = worst.max((thb - tr.x(t - m.frac * 1e-7)[0]).abs());
        }
        eprintln!("sub-sample delay map: worst |c·x(t) − θ(t − f·Ts)| = {worst:.2e} rad");
        assert!(worst < 2e-8, "{worst:e}");
    }

    #[test]
    fn weights_are_van_der_merwe() {
        let w = UkfWeights::merwe(1.0, 2.0, 0.0).expect("weights");
        assert_eq!((w.lambda, w.wm0, w.wc0, w.wi), (0.0, 0.0, 2.0, 0.25));
        assert!((w.gamma - 2f64.sqrt()).abs() < 1e-15);
        // NOTES.md: α = 0.1, κ = 1 gives a centre covariance weight of about −63
        let w = UkfWeights::merwe(0.1, 2.0, 1.0).expect("weights");
        assert!((w.wc0 - (-1.97 / 0.03 + 2.99)).abs() < 1e-9 && w.wc0 < -62.0, "{}", w.wc0);
        for (a, b, k) in [(1.0, 2.0, 0.0), (0.1, 2.0, 1.0), (1e-3, 2.0, 0.0), (0.5, 0.0, 3.0)] {
            let w = UkfWeights::merwe(a, b, k).expect("weights");
            assert!((w.wm0 + 4.0 * w.wi - 1.0).abs() < 1e-9, "mean weights sum to 1");
            assert!((w.wc0 + 4.0 * w.wi - (2.0 - a * a + b)).abs() < 1e-9 * w.wc0.abs().max(1.0));
        }
        assert!(UkfWeights::merwe(1.0, 2.0, -2.0).is_none());
    }

    #[test]
    fn unscented_prediction_is_exact_for_linear_dynamics() {
        // V = 0: g is linear, so the UKF prior equals the EKF prior (the unscented transform is
        // exact for linear maps); NaN y: prediction only
        let m = ScannerModel::new(ScannerParams::default()).expect("model");
        let post = Estimate::new(Vector2::new(0.031, 2500.0), Matrix2::new(4e-8, 3e-4, 3e-4, 9.0));
        for (a, b, k) in [(1.0, 2.0, 0.0), (0.5, 2.0, 1.0), (0.1, 2.0, 1.0)] {
            let m = ScannerModel::new(ScannerParams { ukf_alpha: a, ukf_beta: b, ukf_kappa: k, ..m.params }).expect("m");
            let (u, iu) = m.ukf_step(&post, 0.0, f64::NAN).expect("ukf");
            let (e, ie) = m.ekf_step(&post, 0.0, f64::NAN).expect("ekf");
            assert!(iu.skipped_nan && ie.skipped_nan && !iu.fused && !iu.ekf_fallback);
            assert!(((u.x - e.x).component_div(&e.x)).abs().max() < 1e-12, "{} vs {}", u.x, e.x);
            for (p, q) in u.P.iter().zip(e.P.iter()) {
                // the −63 centre weight of α = 0.1 costs digits (cancellation), still far below
                assert!((p - q).abs() < 1e-9 * q.abs() + 1e-12 * (e.P[(0, 0)] * e.P[(1, 1)]).sqrt(), "α {a}: {} vs {}", u.P, e.P);
            }
        }
        // with the drive the two differ only by the curvature of C′ across ±γ·σ_θ
        let (u, _) = m.ukf_step(&post, 60.0, f64::NAN).expect("ukf");
        let (e, _) = m.ekf_step(&post, 60.0, f64::NAN).expect("ekf");
        assert!((u.x - e.x).abs().max() < 1e-9 * e.x.abs().max());
    }

    // ---- the filters on data -----------------------------------------------------------------

    #[test]
    fn both_filters_track_and_are_compared() {
        // 10 MHz, R = 1.92e-4 V² (the noise of the data), delay 17.58 µs.
        // Q_θ is not tuned to the scores: it is the smallest decade in 1e11..1e17 whose EKF has
        // a mean NIS ≤ 1.05 (a consistent filter: innovations as large as it predicts) on a
        // training record (other seed, other phase); the same Q_θ then serves both filters on
        // the test record. Table 5.2's Q_θ = 1e11 is scored too.
        let tr = TRUTH;
        let train = Truth { A: 0.06, psi: -0.4 };
        let pt = params(FilterKind::Ekf, DELAY, train, 0.05);
        let rt = record(&pt, train, DELAY, 6e-3, 99);
        let mut q_sel = f64::NAN;
        for e in 11..=17 {
            let q = 10f64.powi(e);
            let nis = mean_nis(&ScannerParams { Q_theta: q, ..pt }, &rt, 2e-3);
            eprintln!("training: Q_theta = 1e{e}: EKF mean NIS {nis:.3}");
            if nis <= 1.05 {
                q_sel = q;
                break;
            }
        }
        assert_eq!(q_sel, Q_TEST, "the NIS rule selects Q_TEST");

        let secs = 20e-3;
        let p0 = params(FilterKind::Ekf, DELAY, tr, 0.05);
        let r = record(&p0, tr, DELAY, secs, 2026);
        let truth = truth_periods(&r, p0.Ts, 1.0);
        let t_skip = 5e-3; // convergence excluded from the scores
        let skip = (t_skip / p0.Ts) as usize;
        let mut rows = Vec::new();
        for q in [1e11, q_sel] {
            for kind in [FilterKind::Ekf, FilterKind::Ukf] {
                let p = ScannerParams { filter: kind, Q_theta: q, ..p0 };
                let out = run(&p, &r);
                let s = score(&out, &truth, t_skip);
                let th = theta_rmse(&out, &r, 1.0, skip);
                let st = out.stats;
                eprintln!(
                    "Q_theta {q:.0e} {kind:?}: theta RMSE {:.3e} rad ({:.4}°), amplitude RMSE {:.4}° (bias {:+.4}°), phase RMSE {:.4}° (bias {:+.4}°) over {} periods; guard {}/{}/{}",
                    th,
                    th.to_degrees(),
                    s.amplitude_rmse_deg,
                    s.amplitude_bias_deg,
                    s.phase_rmse_deg,
                    s.phase_bias_deg,
                    s.n_phase,
                    st.cholesky_repairs,
                    st.joseph_repairs,
                    st.ekf_fallbacks
                );
                assert_eq!(st.warmup, 175);
                assert_eq!(st.updates, r.v.len() as u64 - 175);
                assert_eq!(st.ekf_fallbacks, 0);
                if q == q_sel {
                    // tracking: every period paired, errors far below the 3.58° amplitude
                    assert!(s.n_phase as f64 > 0.95 * (secs - t_skip) * F_DR / 2.0, "{kind:?}: {} periods", s.n_phase);
                    assert!(th < 0.02 * tr.A, "{kind:?}: theta RMSE {th:e}");
                    assert!(s.amplitude_rmse_deg < 0.05, "{kind:?}: {s:?}");
                    assert!(s.phase_rmse_deg < 1.5, "{kind:?}: {s:?}");
                    rows.push((th, s));
                } else {
                    // Table 5.2's Q: the filter trusts the growing model and lags
                    assert!(s.phase_bias_deg < -5.0, "{kind:?}: {s:?}");
                }
            }
        }
        let (e, u) = (rows[0], rows[1]);
        eprintln!(
            "UKF/EKF at Q_theta {q_sel:.0e}: theta {:.4}, amplitude {:.4}, phase {:.4} (Table 5.3: amplitude 0.63/5.04 = 0.125, phase 0.39/1.82 = 0.214)",
            u.0 / e.0,
            u.1.amplitude_rmse_deg / e.1.amplitude_rmse_deg,
            u.1.phase_rmse_deg / e.1.phase_rmse_deg
        );
        // measured: equal to a few 1e-4 (module docs: the sigma-point spread is ≈ 1e-4 rad
        // against θ0 = 0.2 rad, so both linearisations agree); the UKF must at least not lose
        assert!(u.0 <= 1.02 * e.0 && u.1.phase_rmse_deg <= 1.02 * e.1.phase_rmse_deg);
        assert!(u.1.amplitude_rmse_deg <= 1.02 * e.1.amplitude_rmse_deg);
        // the delay matters: the same UKF told delay = 0 on the delayed data
        let p = ScannerParams { filter: FilterKind::Ukf, delay: 0.0, ..p0 };
        let out = run(&p, &r);
        let s = score(&out, &truth, t_skip);
        let th = theta_rmse(&out, &r, 1.0, skip);
        eprintln!(
            "UKF ignoring the 17.58 µs delay: theta RMSE {th:.3e} rad, phase RMSE {:.2}° (bias {:+.2}°) over {} periods",
            s.phase_rmse_deg, s.phase_bias_deg, s.n_phase
        );
        assert!(th > 10.0 * u.0, "{th:e}");
    }

    #[test]
    fn present_estimate_predicts_over_the_delay() {
        let tr = TRUTH;
        let p = params(FilterKind::Ukf, DELAY, tr, 0.05);
        let r = record(&p, tr, DELAY, 8e-3, 5);
        let mut f = ScannerEstimator::new(p, 0.0).expect("estimator");
        let (mut e2_now, mut e2_del, mut n) = (0.0, 0.0, 0);
        for k in 0..r.v.len() {
            f.step(r.v[k], r.y[k]).expect("step");
            if k > 50_000 && k % 97 == 0 {
                // predict_ahead is the estimate at t_{k+1}
                let now = f.predict_ahead();
                e2_now += (now.x[0] - tr.x((k + 1) as f64 * p.Ts)[0]).powi(2);
                let (tj, d) = f.delayed_estimate().expect("running");
                e2_del += (d.x[0] - tr.x(tj)[0]).powi(2);
                n += 1;
                assert!(now.P[(0, 0)] >= d.P[(0, 0)] * 0.5, "prediction adds uncertainty");
            }
        }
        let (now, del) = ((e2_now / n as f64).sqrt(), (e2_del / n as f64).sqrt());
        eprintln!("theta RMSE: delayed posterior {del:.3e} rad, present (predicted over 176 samples) {now:.3e} rad");
        assert!(now < 3.0 * del + 1e-4, "{now:e} vs {del:e}");
        assert!(now < 0.02 * tr.A);
    }

    #[test]
    fn sign_ambiguity_wrong_sign_converges_to_minus_theta() {
        let tr = TRUTH;
        let p = params(FilterKind::Ekf, DELAY, tr, 0.0);
        let r = record(&p, tr, DELAY, 10e-3, 77);
        for kind in [FilterKind::Ekf, FilterKind::Ukf] {
            let pos = ScannerParams { filter: kind, ..p };
            // the mirror start: −x̂₀ gives −x̂ (h even, g odd)
            let neg = ScannerParams { theta_init: -pos.theta_init, omega_init: -pos.omega_init, ..pos };
            let a = run(&pos, &r);
            let b = run(&neg, &r);
            let mut worst: f64 = 0.0;
            for (ea, eb) in a.est.iter().zip(b.est.iter()) {
                worst = worst.max((ea.x + eb.x).abs().max() / ea.x.abs().max());
                if kind == FilterKind::Ekf {
                    assert_eq!(ea.x, -eb.x, "the EKF mirrors bit for bit");
                    assert_eq!(ea.P, eb.P);
                }
            }
            assert!(worst < 1e-9, "{kind:?}: {worst:e}");
            // a wrong-sign start with a 30 % amplitude error and a wide prior still locks onto −θ
            let wrong = ScannerParams {
                theta_init: -0.7 * pos.theta_init,
                omega_init: -0.7 * pos.omega_init,
                P_theta_init: (0.3 * tr.A).powi(2),
                ..pos
            };
            let c = run(&wrong, &r);
            let skip = (3e-3 / p.Ts) as usize;
            let (minus, plus) = (theta_rmse(&c, &r, -1.0, skip), theta_rmse(&c, &r, 1.0, skip));
            // amplitude and phase do not depend on the sign once the truth is aligned (−θ_true)
            let sm = score(&c, &truth_periods(&r, p.Ts, -1.0), 3e-3);
            let sa = score(&a, &truth_periods(&r, p.Ts, 1.0), 3e-3);
            eprintln!(
                "{kind:?} wrong-sign start: theta RMSE vs −truth {minus:.2e} rad, vs truth {plus:.2e} rad; aligned amplitude/phase RMSE {:.4}°/{:.4}° (right-sign run {:.4}°/{:.4}°)",
                sm.amplitude_rmse_deg, sm.phase_rmse_deg, sa.amplitude_rmse_deg, sa.phase_rmse_deg
            );
            assert!(minus < 0.02 * tr.A && plus > 1.2 * tr.A, "{kind:?}: {minus:e} {plus:e}");
            assert!(sm.n_phase > 100 && sm.phase_rmse_deg < 1.5 && sm.amplitude_rmse_deg < 0.05, "{sm:?}");
            // unaligned scoring pairs nothing (the periods are half a motion period apart)
            assert_eq!(score(&c, &truth_periods(&r, p.Ts, 1.0), 3e-3).n_paired, 0);
        }
    }

    // ---- robustness --------------------------------------------------------------------------

    #[test]
    fn nan_is_skipped_and_counted_infinity_is_an_error_that_changes_nothing() {
        let tr = TRUTH;
        for kind in [FilterKind::Ekf, FilterKind::Ukf] {
            let p = params(kind, 3.3e-7, tr, 0.0);
            let mut r = record(&p, tr, 3.3e-7, 2e-3, 9);
            for k in (1000..r.y.len()).step_by(7) {
                r.y[k] = f64::NAN;
            }
            let n_nan = r.y.iter().filter(|y| y.is_nan()).count() as u64;
            let out = run(&p, &r);
            let st = out.stats;
            assert_eq!(st.skipped_nan, n_nan, "{kind:?}");
            assert_eq!(st.updates + st.skipped_nan + st.warmup, st.samples);
            assert_eq!(st.warmup, 3);
            assert!(theta_rmse(&out, &r, 1.0, 10_000) < 0.02 * tr.A);
            // errors leave everything as it was
            let mut f = ScannerEstimator::new(p, 0.0).expect("estimator");
            for k in 0..100 {
                f.step(r.v[k], r.y[k]).expect("step");
            }
            let before = bincode::serialize(&f).expect("serialize");
            assert!(matches!(f.step(30.0, f64::INFINITY), Err(EkfError::InfiniteMeasurement { what: "y_cap", .. })));
            assert!(matches!(f.step(f64::NAN, 1.0), Err(EkfError::InfiniteMeasurement { what: "v_drive", .. })));
            assert_eq!(bincode::serialize(&f).expect("serialize"), before);
        }
    }

    #[test]
    fn ukf_guard_repairs_or_falls_back_and_never_panics() {
        let m = ScannerModel::new(ScannerParams::default()).expect("model");
        let x = Vector2::new(0.04, -3000.0);
        let y = m.measure(&x) + 0.01;
        // (1) numerically singular: the Schur complement is −1e-22 (rounding-level): repaired
        let P = Matrix2::new(1e-8, 1e-4, 1e-4, 1.0 - 1e-14);
        assert!(chol2(&P).is_none());
        let (e, i) = m.ukf_step(&Estimate::new(x, P), 30.0, y).expect("repaired");
        assert!(i.cholesky_repair && !i.ekf_fallback && i.fused, "{i:?}");
        assert!(is_pd2(&e.P));
        // (2) asymmetric but positive definite after symmetrisation: still repaired, not refused
        let P = Matrix2::new(1e-8, 2e-5, -2e-5, 1.0);
        let (_, i) = m.ukf_step(&Estimate::new(x, P), 30.0, y).expect("repaired");
        assert!(!i.ekf_fallback, "{i:?}");
        // (3) clearly indefinite: no jitter fixes it; the EKF fallback then finds the prior not
        // positive definite and reports it as a value
        let P = Matrix2::new(1e-8, 1e-3, 1e-3, 1.0);
        let r = m.ukf_step(&Estimate::new(x, P), 30.0, y);
        assert!(matches!(r, Err(EkfError::NotPositiveDefinite { .. })), "{r:?}");
        // (4) NaN covariance: an error value, no panic
        let P = Matrix2::new(f64::NAN, 0.0, 0.0, 1.0);
        assert!(m.ukf_step(&Estimate::new(x, P), 30.0, y).is_err());
        // (5) guard 2 on an inconsistent cross covariance (P_xy too large for P⁻ and S: the
        // plain P⁻ − K·S·Kᵀ = I − 4·e₁e₁ᵀ is indefinite): the Joseph form stays definite and
        // agrees with the textbook form where that one is valid
        let (xm, Pm) = (Vector2::new(0.01, 5.0), Matrix2::new(1.0, 0.0, 0.0, 1.0));
        let Pxy = Vector2::new(2.0, 0.0);
        assert!(!is_pd2(&(Pm - Pxy * Pxy.transpose() / 1.0)));
        let (e, S) = m.joseph_posterior(&xm, &Pm, &Pxy, 0.1).expect("joseph");
        assert!(is_pd2(&e.P) && (S - (4.0 + m.params.R)).abs() < 1e-12, "{} {S}", e.P);
        let Pxy = Vector2::new(3e-5, -1e-4);
        let Pm = Matrix2::new(1e-8, 1e-6, 1e-6, 1.0);
        let (e, S) = m.joseph_posterior(&xm, &Pm, &Pxy, 0.01).expect("joseph");
        let H = Pxy.transpose() * Pm.try_inverse().expect("invertible");
        assert!((S - ((H * Pm * H.transpose())[(0, 0)] + m.params.R)).abs() < 1e-15);
        let plain = Pm - Pxy * Pxy.transpose() / S;
        assert!((e.P - plain).abs().max() < 1e-12 * Pm.abs().max(), "{} vs {plain}", e.P);
        assert!(m.joseph_posterior(&xm, &Matrix2::zeros(), &Pxy, 0.0).is_none());
        // (6) the fragile weights (W₀ᶜ ≈ −63) run a whole record, guarded
        let tr = TRUTH;
        let p = ScannerParams { ukf_alpha: 0.1, ukf_kappa: 1.0, ..params(FilterKind::Ukf, 0.0, tr, 0.05) };
        let r = record(&p, tr, 0.0, 5e-3, 3);
        let out = run(&p, &r);
        let st = out.stats;
        let th = theta_rmse(&out, &r, 1.0, 20_000);
        eprintln!(
            "alpha 0.1, kappa 1: theta RMSE {th:.3e} rad, cholesky repairs {}, joseph repairs {}, EKF fallbacks {}",
            st.cholesky_repairs, st.joseph_repairs, st.ekf_fallbacks
        );
        assert!(th < 0.05 * tr.A, "{th:e}");
    }

    #[test]
    fn bad_parameters_are_refused_with_their_names() {
        let d = ScannerParams::default();
        let cases: [(ScannerParams, &str); 12] = [
            (ScannerParams { Ts: 0.0, ..d }, "Ts"),
            (ScannerParams { Ts: 2.3e-17, ..d }, "smallest sample period"),
            (ScannerParams { J: -1.0, ..d }, "J"),
            (ScannerParams { theta0: f64::NAN, ..d }, "theta0"),
            (ScannerParams { R: 0.0, ..d }, "R"),
            (ScannerParams { b: -1e-12, ..d }, "b ="),
            (ScannerParams { a_cir: 0.0, ..d }, "a_cir"),
            (ScannerParams { Q_theta: -1.0, ..d }, "Q_theta"),
            (ScannerParams { ukf_kappa: -2.0, ..d }, "ukf_alpha^2"),
            (ScannerParams { delay: -1e-9, ..d }, "delay"),
            (ScannerParams { delay: 1.0, ..d }, "delay/Ts"),
            (ScannerParams { theta_init: 0.0, omega_init: 0.0, ..d }, "fixed point"),
        ];
        for (p, name) in cases {
            let e = ScannerModel::new(p).expect_err(name);
            assert!(e.contains(name), "{name}: {e}");
        }
        assert_eq!(FilterKind::from_code(2), Ok(FilterKind::Ukf));
        assert_eq!(FilterKind::from_code(1).map(FilterKind::code), Ok(1));
        assert!(FilterKind::from_code(3).is_err());
        assert!(ScannerEstimator::new(d, f64::NAN).is_err());
        // θ = 0 with ω ≠ 0 is a valid start (it leaves the fixed point)
        assert!(ScannerModel::new(ScannerParams { theta_init: 0.0, omega_init: 100.0, ..d }).is_ok());
    }

    #[test]
    fn restored_states_are_checked_field_by_field() {
        let tr = TRUTH;
        // lag 3 (drive window 5) with a sub-sample rest; 2000 samples: windows wrapped, periods
        let p = params(FilterKind::Ukf, 3.3e-7, tr, 0.05);
        let r = record(&p, tr, 3.3e-7, 2e-4, 4);
        let fresh = ScannerEstimator::new(p, 0.0).expect("estimator");
        fresh.check_restored(&fresh, true).expect("a new estimator");
        let mut f = ScannerEstimator::new(p, 1e-3).expect("estimator");
        for k in 0..r.v.len() {
            f.step(r.v[k], r.y[k]).expect("step");
            if k < 8 || k % 331 == 0 {
                f.check_restored(&fresh, true).unwrap_or_else(|e| panic!("after sample {k}: {e}"));
            }
        }
        assert!(f.last_period().is_some() && f.stats.updates > 0);
        type Forge = (&'static str, fn(&mut ScannerEstimator));
        let cases: [Forge; 12] = [
            ("head = 5 is not n mod", |f| f.head = f.drive.len()),
            ("drive window length", |f| f.drive.push(0.0)),
            ("lag", |f| f.model.lag += 1),
            ("the model's constants", |f| f.model.Q[(1, 1)] *= 2.0),
            ("est.x[0] = NaN", |f| f.est.x[0] = f64::NAN),
            ("est: P", |f| f.est.P[(0, 1)] = 1.0),
            ("present.P[3] = inf", |f| f.present.P[(1, 1)] = f64::INFINITY),
            ("drive[2] = inf", |f| f.drive[2] = f64::INFINITY),
            ("stats.samples", |f| f.stats.samples += 1),
            ("stats.updates + stats.skipped_nan", |f| f.stats.skipped_nan = u64::MAX),
            ("since_sync = 1099511627776 exceeds", |f| f.since_sync = 1 << 40),
            ("period metrics: angle tracker: n =", |f| f.metrics = PeriodMetrics::new(PeriodMetricsConfig::for_sampling(f.model.params.Ts)).expect("metrics")),
        ];
        let mut g = ScannerEstimator::new(p, 2.5).expect("estimator");
        g.check_restored(&fresh, true).expect("a new estimator with another start time");
        g.phi[(0, 1)] = 1e-9;
        let e = g.check_restored(&fresh, true).expect_err("phi before the first sample");
        assert!(e.contains("before the first sample"), "{e}");
        for (what, forge) in cases {
            let mut g = f.clone();
            forge(&mut g);
            let e = g.check_restored(&fresh, true).expect_err(what);
            assert!(e.contains(what), "{what}: {e}");
        }
        // a state saved after an output went non-finite may hold a non-finite present estimate
        let mut g = f.clone();
        g.present.x[0] = f64::NAN;
        g.check_restored(&fresh, false).expect("outputs_finite = false");
        // whatever the counters say, the window loops are bounded by the drive ring (lag + 1)
        let mut g = f.clone();
        (g.model.lag, g.n) = (1 << 40, (1 << 40) - 1);
        g.head = (g.n % g.drive.len() as u64) as usize;
        let t = std::time::Instant::now();
        g.step(30.0, 1.0).expect("warm-up step of the forged state");
        let _ = g.predict_ahead();
        assert!(t.elapsed().as_secs_f64() < 0.1, "{:?}", t.elapsed());
    }

    #[test]
    fn state_round_trips_mid_run_and_reset_restarts() {
        let tr = TRUTH;
        let p = params(FilterKind::Ukf, DELAY, tr, 0.05);
        let r = record(&p, tr, DELAY, 1e-3, 1);
        let mut f = ScannerEstimator::new(p, 0.0).expect("estimator");
        let half = r.v.len() / 2;
        for k in 0..half {
            f.step(r.v[k], r.y[k]).expect("step");
        }
        let bytes = bincode::serialize(&f).expect("serialize");
        let mut g: ScannerEstimator = bincode::deserialize(&bytes).expect("deserialize");
        // (compared as bytes: the learnt-mid-level NaN of the drive tracker is ≠ itself)
        assert_eq!(bincode::serialize(&g).expect("serialize"), bytes);
        for k in half..r.v.len() {
            let a = f.step(r.v[k], r.y[k]).expect("step");
            let b = g.step(r.v[k], r.y[k]).expect("step");
            assert_eq!(a, b);
        }
        assert_eq!(bincode::serialize(&f).expect("s"), bincode::serialize(&g).expect("s"));
        assert!(f.last_period().is_some());
        // reset: the same as new
        f.reset();
        let fresh = ScannerEstimator::new(p, 0.0).expect("estimator");
        assert_eq!(bincode::serialize(&f).expect("s"), bincode::serialize(&fresh).expect("s"));
        assert_eq!(f.predict_ahead(), p.initial_estimate());
        assert!(f.delayed_estimate().is_none());
    }
}
