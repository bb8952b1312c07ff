//! Scanner EKF/UKF of case C: uKF (Algorithm 2), scaled sigma points (van der Merwe).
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
#![allow(non_snake_case)]

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use super::model::check_measurement;
use super::{Estimate, ScannerModel, UpdateInfo, N};
use crate::estimation::{symmetrize, EkfError};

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

/// Jitter factors of the Cholesky repair, tried in turn.
const JITTER: [f64; 4] = [1e-12, 1e-9, 1e-6, 1e-3];

/// Cholesky factor (l00, l10, l11) of a 2×2 covariance, None if it is not positive definite.
#[inline]
pub(super) fn chol2(P: &Matrix2<f64>) -> Option<(f64, f64, f64)> {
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

/// Sylvester's criterion for a finite 2×2 matrix.
#[inline]
pub(super) fn is_pd2(P: &Matrix2<f64>) -> bool {
    P.iter().all(|v| v.is_finite()) && P[(0, 0)] > 0.0 && P[(0, 0)] * P[(1, 1)] - P[(0, 1)] * P[(1, 0)] > 0.0
}

impl ScannerModel {
    /// Cholesky factor of P for the sigma points, repaired if needed (module docs, guard 1).
    #[inline]
    pub(super) fn sigma_factor(&self, P: &Matrix2<f64>) -> Option<((f64, f64, f64), bool)> {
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
    pub(super) fn ukf_step_xi(
        &self,
        post: &Estimate,
        v: f64,
        y: f64,
        xi: &mut Vector2<f64>,
    ) -> Result<(Estimate, UpdateInfo), EkfError> {
        let (est, info, _) = self.ukf_step_from_kernel(post, self.gauss(post.x[0]), v, y, xi)?;
        Ok((est, info))
    }

    /// [`ukf_step_xi`](Self::ukf_step_xi) given the kernel `e` = exp(−(θ/θ0)²) at post.x\[0\],
    /// returning an anchor (θ_a, e_a) for the next sample's kernel as
    /// [`ekf_step_from_kernel`](Self::ekf_step_from_kernel) does (here the measured angle of
    /// the central sigma point). With e = `gauss(θ)` the estimate is bit for bit
    /// `ukf_step_xi`'s.
    #[inline]
    pub(super) fn ukf_step_from_kernel(
        &self,
        post: &Estimate,
        e: f64,
        v: f64,
        y: f64,
        xi: &mut Vector2<f64>,
    ) -> Result<(Estimate, UpdateInfo, (f64, f64)), EkfError> {
        check_measurement(y)?;
        let mut info = UpdateInfo::default();
        if let Some((l, repaired)) = self.sigma_factor(&post.P) {
            info.cholesky_repair = repaired;
            if let Some((est, anchor)) = self.ukf_core(&post.x, e, l, v, y, &mut info, xi) {
                return Ok((est, info, anchor));
            }
        }
        let (est, mut fb, anchor) = self.ekf_step_from_kernel(post, e, v, y, xi)?;
        fb.cholesky_repair = info.cholesky_repair;
        fb.joseph_repair = info.joseph_repair;
        fb.ekf_fallback = true;
        Ok((est, fb, anchor))
    }

    /// The unscented predict + update from mean x, the kernel e0 = exp(−(θ/θ0)²) at x\[0\] and
    /// the Cholesky factor l of P; with the anchor of
    /// [`ukf_step_from_kernel`](Self::ukf_step_from_kernel). None: the result is unusable even
    /// after the Joseph repair (the caller falls back to the EKF).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn ukf_core(
        &self,
        x: &Vector2<f64>,
        e0: f64,
        l: (f64, f64, f64),
        v: f64,
        y: f64,
        info: &mut UpdateInfo,
        xi: &mut Vector2<f64>,
    ) -> Option<(Estimate, (f64, f64))> {
        let w = &self.weights;
        let Ts = self.params.Ts;
        let (th, om) = (x[0], x[1]);
        let (u, d1, d2) = (w.gamma * l.0, w.gamma * l.1, w.gamma * l.2);
        // sigma points (θ, ω): 0 (θ, ω), 1 (θ+u, ω+d1), 2 (θ, ω+d2), 3 (θ−u, ω−d1), 4 (θ, ω−d2);
        // the torque term at the three distinct angles
        // exp(−(θ/θ0)²) once; at θ ± u through the factor e^{−(±2θu + u²)/θ0²}
        let (cap, meas) = (self.capacitance_profile(), &self.measurement);
        let (tp, tm) = (th + u, th - u);
        let ep = cap.kernel_offset(e0, th, u);
        let em = cap.kernel_offset(e0, th, -u);
        // torque: (Ts/2J)·V²·C′(θ), C′(θ) = −2θ/θ0²·C0·e
        let kv = self.Ts_over_2J * v * v * cap.slope_coefficient();
        let (f0, fp, fm) = (kv * th * e0, kv * tp * ep, kv * tm * em);
        let sig = [
            (th, om, f0, e0),
            (tp, om + d1, fp, ep),
            (th, om + d2, f0, e0),
            (tm, om - d1, fm, em),
            (th, om - d2, f0, e0),
        ];
        let mut X = [Vector2::zeros(); 5];
        let mut Y = [0.0; 5];
        for ((Xi, Yi), &(t, o, f, e)) in X.iter_mut().zip(Y.iter_mut()).zip(sig.iter()) {
            let o1 = self.a21 * t + self.a22 * o + f;
            *Xi = Vector2::new(t + Ts * self.theta_rate(o, o1), o1);
            // measured angle and its Gaussian from the sigma point's own
            let tb = (self.c_delay * *Xi)[(0, 0)];
            *Yi = meas.term_moved(e, t, tb) + meas.base;
        }
        *xi = X[0];
        // the kernel at the central point's measured angle (term_moved's factor, shared)
        let tb0 = (self.c_delay * X[0])[(0, 0)];
        let anchor = (tb0, meas.kernel_moved(e0, th, tb0));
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
            return if is_pd2(&Pm) && xm.iter().all(|v| v.is_finite()) { Some((prior, anchor)) } else { None };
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
        est.map(|e| (e, anchor))
    }

    /// Guard 2: the posterior in Joseph form with the statistical linearisation
    /// H = P_xyᵀ·(P⁻)⁻¹ (equal to P⁻ − K·S·Kᵀ in exact arithmetic for a consistent P_xy, and
    /// positive definite by construction for a positive definite P⁻). Returns it and its S;
    /// None if P⁻ is singular or the result is not positive definite and finite.
    pub(super) fn joseph_posterior(
        &self,
        xm: &Vector2<f64>,
        Pm: &Matrix2<f64>,
        Pxy: &Vector2<f64>,
        nu: f64,
    ) -> Option<(Estimate, f64)> {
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
}
