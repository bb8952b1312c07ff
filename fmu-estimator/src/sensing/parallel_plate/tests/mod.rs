use super::bank::*;
use super::kernel::*;
use super::quadrature::*;
use super::*;
use std::f64::consts::PI;

mod bank;
mod closed_form;
mod fitted;
mod off_axis;

const DN: f64 = 19.2e-6;
const ETA: f64 = -2.40752e7;

fn geo() -> Geometry {
    Geometry::default()
}

/// Gradient scale G = ε0·εr·A·w_max/D_n²: |∂C/∂θ_Y| at θ = 0 is G·|x_c|/w_max.
fn grad_scale(lim: &Limits, d_n: f64) -> f64 {
    let wmax = lim.w1.abs().max(lim.w2.abs()).max(lim.w3.abs()).max(lim.w4.abs());
    EPS0 * lim.area().abs() * wmax / (d_n * d_n)
}

/// Floor of the derivative norm: |Δ| / max(|ref|, DERIV_FLOOR·G). Components whose exact
/// value is below 1e-6·G (only ∂C/∂θ_X with |θ_X| ≲ 1e-6 rad) are judged on absolute error
/// ≤ tol·1e-6·G = 1e-13·G; everything else is judged relatively.
const DERIV_FLOOR: f64 = 1e-6;

fn rel(v: f64, r: f64) -> f64 {
    if v == r {
        0.0
    } else {
        (v - r).abs() / r.abs()
    }
}

fn rel_d(v: f64, r: f64, g: f64) -> f64 {
    (v - r).abs() / r.abs().max(DERIV_FLOOR * g)
}

/// Angles of the accuracy grid: exact zero, sub-1e-8 values, and up to the 6 mrad box.
const ANGLES: [f64; 19] = [
    0.0, 1e-9, -3e-12, 1e-8, -1e-8, 1e-6, -1e-6, 1e-4, -1e-4, 1e-3, -1e-3, 3e-3, -3e-3, 4.5e-3, -4.5e-3, 6e-3, -6e-3,
    5.99e-3, -2.2e-3,
];

/// Reference d²C/dθ² of a single-axis channel at θ_Y = `ty` (D_n = DN, εr = 1) by quadrature:
/// `sec⁴θ·2ε0∬w_X²/D³ + 2·tanθ·sec²θ·ε0∬w_X/D²`.
fn curvature_quadrature(l: &Limits, ty: f64) -> f64 {
    let a = f64::tan(ty);
    let sa = 1.0 + a * a;
    let moment = |p: i32, q: i32| {
        quad2(
            &|x: f64, _y| {
                let d = DN - x * a;
                x.powi(p) / d.powi(q)
            },
            l,
            1e-14,
        )
    };
    EPS0 * (sa * sa * 2.0 * moment(2, 3) + 2.0 * a * sa * moment(1, 2))
}

/// Eq. 46 literally (SPEC sign), for θ not tiny.
fn eq46_literal(lim: &Limits, d_n: f64, theta: f64) -> f64 {
    let t = theta.tan();
    EPS0 * (lim.w4 - lim.w3) / t * ((d_n - lim.w1 * t) / (d_n - lim.w2 * t)).ln()
}

/// Eq. 41–42 literally (SPEC sign), for θ_X, θ_Y not tiny.
fn eq41_literal(lim: &Limits, d_n: f64, theta_x: f64, theta_y: f64) -> f64 {
    let (ty, tx) = (theta_y.tan(), theta_x.tan());
    let g = |wx: f64, wy: f64| {
        let d = d_n - wx * ty + wy * tx;
        d * d.ln() - d
    };
    -EPS0 / (tx * ty) * (g(lim.w2, lim.w4) - g(lim.w2, lim.w3) - g(lim.w1, lim.w4) + g(lim.w1, lim.w3))
}
