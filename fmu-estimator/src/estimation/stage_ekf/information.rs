//! Stage EKF (case A): the joint update of the channels of one sample in information form.
//!
//! Optionally ([`UpdateForm::Information`](super::UpdateForm::Information), set by [`StageSensor::with_update_form`](super::StageSensor::with_update_form)) the same
//! joint update is done in information form, `P⁺ = (P⁻⁻¹ + Σ Hᵢᵀ·Hᵢ/R)⁻¹`,
//! `x̂⁺ = x̂⁻ + P⁺·Σ Hᵢᵀ·νᵢ/R` (2×2 inverses analytic, ≈ 50 ns less per 4-channel step), with
//! the same joint NIS; a sample whose prior or information matrix is nearly singular goes the
//! sequential way. Agreement with the sequential form: ≈ 1e-15 per update (tests).
#![allow(non_snake_case)]

use nalgebra::{Matrix2, RowVector2, Vector2};

use super::Estimate;

/// Smallest `det/(a·d)` (= 1 − ρ²) of the prior covariance and of the information matrix
/// `[[a, b], [b, d]]` the information form accepts; below it (or if either is not positive
/// definite) the sample goes the sequential Joseph way.
const INFO_MIN_DECORRELATION: f64 = 1e-6;
/// Smallest `det/trace²` of either matrix (≈ 1/condition number; the state's units make it
/// ≈ 1e-9 in normal operation).
const INFO_MIN_DET_PER_TRACE2: f64 = 1e-20;

/// `det` of the symmetric 2×2 `[[a, b], [b, d]]` if it is positive definite with margin
/// ([`INFO_MIN_DECORRELATION`], [`INFO_MIN_DET_PER_TRACE2`]), else None.
#[inline(always)]
fn safe_det(a: f64, b: f64, d: f64) -> Option<f64> {
    let ad = a * d;
    let det = ad - b * b;
    let tr = a + d;
    if a > 0.0
        && d > 0.0
        && det > INFO_MIN_DECORRELATION * ad
        && det > INFO_MIN_DET_PER_TRACE2 * tr * tr
        && det.is_finite()
    {
        Some(det)
    } else {
        None
    }
}

/// The joint update of the fused channels in information form ([`UpdateForm::Information`](super::UpdateForm::Information));
/// None if the prior or the information matrix fails [`safe_det`].
#[inline(always)]
pub(super) fn information_update(
    prior: &Estimate,
    fuse: &[bool; 4],
    yhat: &[f64; 4],
    H: &[RowVector2<f64>; 4],
    y: &[f64; 4],
    R: f64,
) -> Option<(Estimate, f64)> {
    let P = &prior.P;
    let (p00, p01, p11) = (P[(0, 0)], 0.5 * (P[(0, 1)] + P[(1, 0)]), P[(1, 1)]);
    let det_p = safe_det(p00, p01, p11)?;
    // Σ Hᵀ·H and Σ Hᵀ·ν (times R), ν at the prior
    let (mut j00, mut j01, mut j11, mut b0, mut b1) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut nu = [0.0; 4];
    for i in 0..4 {
        if !fuse[i] {
            continue;
        }
        let (h0, h1) = (H[i][0], H[i][1]);
        let n = y[i] - yhat[i];
        nu[i] = n;
        j00 += h0 * h0;
        j01 += h0 * h1;
        j11 += h1 * h1;
        b0 += h0 * n;
        b1 += h1 * n;
    }
    let ri = 1.0 / R;
    let pi = 1.0 / det_p;
    // information matrix P⁻⁻¹ + J/R
    let (a, b, d) = (p11 * pi + j00 * ri, -p01 * pi + j01 * ri, p00 * pi + j11 * ri);
    let det_i = safe_det(a, b, d)?;
    let di = 1.0 / det_i;
    let (q00, q01, q11) = (d * di, -b * di, a * di);
    let (b0, b1) = (b0 * ri, b1 * ri);
    let dx0 = q00 * b0 + q01 * b1;
    let dx1 = q01 * b0 + q11 * b1;
    let mut nis = 0.0;
    for i in 0..4 {
        if fuse[i] {
            nis += nu[i] * (nu[i] - (H[i][0] * dx0 + H[i][1] * dx1));
        }
    }
    let est = Estimate { x: Vector2::new(prior.x[0] + dx0, prior.x[1] + dx1), P: Matrix2::new(q00, q01, q01, q11) };
    Some((est, nis * ri))
}
