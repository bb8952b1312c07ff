//! Parallel-plate sensor of case A: the closed forms of C and its derivatives (Eq. 41–42, 46 in
//! the stable form of [`super::kernel`]).

use super::geometry::{CapGrad, Limits};
use super::kernel::*;
use super::EPS0;

/// Single-axis closed form (Eq. 46 with the SPEC's sign): `theta` is the main-axis (Y) angle,
/// θ_X = 0. Returns (C \[F\], dC/dθ \[F/rad\]). Allocation-free, O(10) flops + a short series.
/// NaN if the plates would touch (D ≤ 0 somewhere on the electrode) or input is not finite.
pub fn capacitance_single(lim: &Limits, d_n: f64, eps_r: f64, theta: f64) -> (f64, f64) {
    let (c, dc, _) = capacitance_single_d2(lim, d_n, eps_r, theta);
    (c, dc)
}

/// Single-axis closed form with the second derivative: (C, dC/dθ, d²C/dθ²). The second
/// derivative is what the full EKF Jacobian ∂(η·C′(θ)·ω)/∂θ = η·C″(θ)·ω needs (SPEC §4.3).
pub fn capacitance_single_d2(lim: &Limits, d_n: f64, eps_r: f64, theta: f64) -> (f64, f64, f64) {
    let a = theta.tan();
    let sa = 1.0 + a * a;
    let dx = lim.w2 - lim.w1;
    let dy = lim.w4 - lim.w3;
    let xc = 0.5 * (lim.w1 + lim.w2);
    let dcn = d_n - a * xc;
    let p = a * dx / (2.0 * dcn);
    if !(dcn > 0.0 && p.abs() < 1.0 && d_n.is_finite() && eps_r.is_finite()) {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let kk = kernel1(p);
    let pre = EPS0 * eps_r * dx * dy;
    let u = 1.0 / dcn;
    let u_a = xc * u * u;
    let u_aa = 2.0 * xc * xc * u * u * u;
    let p_a = 0.5 * dx * d_n * u * u;
    let p_aa = dx * d_n * xc * u * u * u;
    let a_p = p * kk.a1; // A′(P)
    let c = pre * kk.a * u;
    let c_a = pre * (a_p * p_a * u + kk.a * u_a);
    let c_aa = pre * (kk.a2 * p_a * p_a * u + a_p * p_aa * u + 2.0 * a_p * p_a * u_a + kk.a * u_aa);
    (c, sa * c_a, sa * sa * c_aa + 2.0 * a * sa * c_a)
}

/// Dual-axis closed form (Eq. 41–42), gap D = D_n − w_X·tan θ_Y + w_Y·tan θ_X,
/// w_X ∈ [w1, w2], w_Y ∈ [w3, w4]. Value and gradient; allocation-free.
/// NaN in all fields if the plates would touch or input is not finite.
pub fn capacitance_dual(lim: &Limits, d_n: f64, eps_r: f64, theta_x: f64, theta_y: f64) -> CapGrad {
    let a = theta_y.tan();
    let b = theta_x.tan();
    let dx = lim.w2 - lim.w1;
    let dy = lim.w4 - lim.w3;
    let xc = 0.5 * (lim.w1 + lim.w2);
    let yc = 0.5 * (lim.w3 + lim.w4);
    let dcn = d_n - a * xc + b * yc;
    let p = a * dx / (2.0 * dcn);
    let q = b * dy / (2.0 * dcn);
    if !(dcn > 0.0 && p.abs() + q.abs() < 1.0 && d_n.is_finite() && eps_r.is_finite()) {
        return CapGrad::NAN;
    }
    let kk = kernel(p, q);
    let pre = EPS0 * eps_r * dx * dy;
    let u = 1.0 / dcn;
    let f = pre * u * u;
    // ∂C/∂a = pre/D_c² [k_P (Δx/2)(D_n + b y_c)/D_c + (Q k_Q + k) x_c]
    // ∂C/∂b = pre/D_c² [k_Q (Δy/2)(D_n − a x_c)/D_c − (P k_P + k) y_c],  k_P = P·kp, k_Q = Q·kq
    let dc_da = f * (p * kk.kp * 0.5 * dx * (d_n + b * yc) * u + (q * q * kk.kq + kk.k) * xc);
    let dc_db = f * (q * kk.kq * 0.5 * dy * (d_n - a * xc) * u - (p * p * kk.kp + kk.k) * yc);
    CapGrad { c: pre * kk.k * u, dc_dthx: (1.0 + b * b) * dc_db, dc_dthy: (1.0 + a * a) * dc_da }
}
