//! Stage EKF (case A): the joint update of the channels of one sample in information form.
//!
//! By default ([`UpdateForm::Information`](super::UpdateForm::Information); the sequential
//! Joseph form is chosen by [`StageSensor::with_update_form`](super::StageSensor::with_update_form))
//! the joint update is done in information form, `P⁺ = (P⁻⁻¹ + Σ Hᵢᵀ·Hᵢ/R)⁻¹`,
//! `x̂⁺ = x̂⁻ + P⁺·Σ Hᵢᵀ·νᵢ/R` (2×2 inverses analytic; for pseudo-linear rows the rank-one
//! Sherman–Morrison form with one division, `rank_one_update`), with the same joint NIS; a
//! sample whose prior or information matrix is nearly singular goes the sequential way.
//! Agreement with the sequential form: ≈ 1e-15 per update, ≤ 1e-12 over a 20 000-sample record
//! (tests).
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
///
/// When every fused row is `H = [0, h]` (the pseudo-linear Jacobian) the information added is
/// `J = Σ hᵢ²/R` on ω alone, and `(P⁻⁻¹ + diag(0, J))⁻¹` is the rank-one (Sherman–Morrison) form
/// with one division, `s = 1/(1 + J·P⁻₁₁)`:
///
/// ```text
/// P⁺ = P⁻ − (P⁻e₂)(P⁻e₂)ᵀ·J·s   (P⁺₀₁ = P⁻₀₁·s, P⁺₁₁ = P⁻₁₁·s),   x̂⁺ = x̂⁻ + P⁻e₂·b·s,  b = Σ hᵢ·νᵢ/R,
/// NIS = Σ νᵢ·(νᵢ − hᵢ·Δω)/R
/// ```
///
/// (no inverse of P⁻ on the critical path; its positive definiteness is still required, as for
/// the general form). [`information_update_general`] is the 2×2 form it replaces (tests
/// compare the two, ≤ 1e-13).
#[inline(always)]
pub(super) fn information_update(
    prior: &Estimate,
    fuse: &[bool; 4],
    yhat: &[f64; 4],
    H: &[RowVector2<f64>; 4],
    y: &[f64; 4],
    R: f64,
) -> Option<(Estimate, f64)> {
    let mut rank_one = true;
    let (mut h, mut nu) = ([0.0; 4], [0.0; 4]);
    for i in 0..4 {
        if !fuse[i] {
            continue;
        }
        rank_one &= H[i][0] == 0.0;
        h[i] = H[i][1];
        nu[i] = y[i] - yhat[i];
    }
    if !rank_one {
        return information_update_general(prior, fuse, yhat, H, y, R);
    }
    rank_one_update(prior, &h, &nu, R)
}

/// The rank-one joint update (above) from the gains hᵢ and innovations νᵢ = yᵢ − hᵢ·ω̂⁻ of the
/// channels, in the slots 1A, 1B, 2A, 2B (0 for a channel not fused). None if the prior fails
/// [`safe_det`] or 1 + J·P⁻₁₁ is not positive and finite. Returns the posterior and the NIS.
#[inline(always)]
pub(super) fn rank_one_update(prior: &Estimate, h: &[f64; 4], nu: &[f64; 4], R: f64) -> Option<(Estimate, f64)> {
    let P = &prior.P;
    let (p00, p01, p11) = (P[(0, 0)], 0.5 * (P[(0, 1)] + P[(1, 0)]), P[(1, 1)]);
    safe_det(p00, p01, p11)?;
    // pairwise sums (two levels of additions on the step's critical path instead of four)
    let hh = [h[0] * h[0], h[1] * h[1], h[2] * h[2], h[3] * h[3]];
    let hn = [h[0] * nu[0], h[1] * nu[1], h[2] * nu[2], h[3] * nu[3]];
    let j11 = (hh[0] + hh[1]) + (hh[2] + hh[3]);
    let b1 = (hn[0] + hn[1]) + (hn[2] + hn[3]);
    // grouped so that the products of the prior (known a sample early) are off the critical
    // path θ̂⁻ → C′ → Σ → s → Δx: one multiplication before and one after the division
    let ri = 1.0 / R;
    let (a0, a1) = (p01 * ri, p11 * ri);
    let s = 1.0 / (1.0 + j11 * a1);
    if !(s > 0.0 && s.is_finite()) {
        return None;
    }
    let (dx0, dx1) = ((a0 * b1) * s, (a1 * b1) * s);
    let (g0, g1) = (p01 * s, p11 * s);
    let q00 = p00 - ((p01 * a0) * j11) * s;
    // NIS = Σ νᵢ·(νᵢ − hᵢ·Δω)/R, per channel (Σν² − Δω·Σhν would cancel when the update is strong)
    let t = [
        nu[0] * (nu[0] - h[0] * dx1),
        nu[1] * (nu[1] - h[1] * dx1),
        nu[2] * (nu[2] - h[2] * dx1),
        nu[3] * (nu[3] - h[3] * dx1),
    ];
    let nis = ((t[0] + t[1]) + (t[2] + t[3])) * ri;
    let est = Estimate { x: Vector2::new(prior.x[0] + dx0, prior.x[1] + dx1), P: Matrix2::new(q00, g0, g0, g1) };
    Some((est, nis))
}

/// The joint update in information form with both 2×2 inverses analytic (any Jacobian rows);
/// None if the prior or the information matrix fails [`safe_det`].
#[inline(always)]
pub(super) fn information_update_general(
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
