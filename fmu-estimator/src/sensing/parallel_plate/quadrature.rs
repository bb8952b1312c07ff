//! Parallel-plate sensor of case A: the reference quadrature of Eq. 40.

use mems_core::quadrature::{gk15, integrate_abs};

use super::geometry::{CapGrad, Limits};
use super::EPS0;

/// ∬ f(w_X, w_Y) over the limits by nested adaptive Gauss–Kronrod, relative tolerance `rel`
/// with respect to ∬|f| (which makes integrals that vanish by symmetry terminate).
pub(super) fn quad2<F: Fn(f64, f64) -> f64>(f: &F, lim: &Limits, rel: f64) -> f64 {
    let inner_abs = |y: f64| gk15(&|x: f64| f(x, y), lim.w1, lim.w2).abs;
    let scale = gk15(&inner_abs, lim.w3, lim.w4).abs;
    let dy = (lim.w4 - lim.w3).abs();
    let tol = rel * scale;
    let inner_tol = 0.1 * tol / dy;
    let outer = |y: f64| integrate_abs(&|x: f64| f(x, y), lim.w1, lim.w2, inner_tol, 30);
    integrate_abs(&outer, lim.w3, lim.w4, tol, 30)
}

/// Reference: nested adaptive Gauss–Kronrod (G7–K15) quadrature of Eq. 40 and of its
/// θ-derivatives differentiated under the integral,
/// ∂C/∂θ_Y = ε0εr·sec²θ_Y ∬ w_X/D², ∂C/∂θ_X = −ε0εr·sec²θ_X ∬ w_Y/D²,
/// to ≈ 1e-14 relative (for ∂C/∂θ_X also when it is tiny, see the split below).
/// Slow (thousands of integrand calls); for tests and cross-checks.
/// NaN if the plates would touch.
pub fn capacitance_quadrature(lim: &Limits, d_n: f64, eps_r: f64, theta_x: f64, theta_y: f64) -> CapGrad {
    let a = theta_y.tan();
    let b = theta_x.tan();
    let gap = |x: f64, y: f64| d_n - x * a + y * b;
    let corners = [gap(lim.w1, lim.w3), gap(lim.w1, lim.w4), gap(lim.w2, lim.w3), gap(lim.w2, lim.w4)];
    if !(corners.iter().all(|&d| d > 0.0) && d_n.is_finite() && eps_r.is_finite()) {
        return CapGrad::NAN;
    }
    const REL: f64 = 1e-14;
    let e = EPS0 * eps_r;
    let c = quad2(&|x, y| 1.0 / gap(x, y), lim, REL);
    let ix = quad2(
        &|x, y| {
            let d = gap(x, y);
            x / (d * d)
        },
        lim,
        REL,
    );
    // ∬ w_Y/D² nearly vanishes by symmetry, so it is split exactly into the b-independent part
    // with D0 = D_n − w_X·a (elementary, zero for symmetric w_Y limits) and a sign-definite
    // remainder w_Y/D² − w_Y/D0² = −b·w_Y²·(D0 + D)/(D²·D0²): the quadrature then stays
    // *relatively* accurate for tiny θ_X instead of carrying ε·∬|w_Y/D²| of round-off.
    let iy0 = 0.5 * (lim.w4 * lim.w4 - lim.w3 * lim.w3) * (lim.w2 - lim.w1) / ((d_n - a * lim.w1) * (d_n - a * lim.w2));
    let iy = iy0
        + quad2(
            &|x, y| {
                let d0 = d_n - x * a;
                let d = d0 + y * b;
                -b * y * y * (d0 + d) / (d * d * d0 * d0)
            },
            lim,
            REL,
        );
    CapGrad { c: e * c, dc_dthx: -e * (1.0 + b * b) * iy, dc_dthy: e * (1.0 + a * a) * ix }
}
