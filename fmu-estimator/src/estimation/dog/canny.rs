//! Timing-error variance of the DOG detector (Canny, Eq. 65).
//!
//! [`canny_timing_variance`]: `R_t = σ_n²·Σ ḟ(o)² / (Σ ḟ(o)·ẏ(−o))²` \[samples²\] with the kernel's
//! derivative ḟ (central differences of its taps) and the noise-free signal derivative ẏ around
//! the crossing; [`canny_sinusoid_variance`] builds ẏ for the crossings of the comb profile by
//! a sinusoidal motion (the dissertation's parametric-study setting) and converts to an angle
//! variance. This is the variance of the parabolic-refined peak location to first order in the
//! noise (the Monte-Carlo test checks it).
#![allow(non_snake_case)]

use mems_core::profile::CapacitanceProfile;

/// Eq. 65 in samples: `R_t = σ_n²·Σ_o ḟ(o)² / (Σ_o ḟ(o)·ẏ(−o))²` \[samples²\].
///
/// `kernel`: centred taps g\[o\] (length 2h + 1, o = −h … h); ḟ(o) = (g\[o+1\] − g\[o−1\])/2 (g = 0
/// outside). `ydot`: the noise-free signal derivative ẏ at sample offsets −h … h from the crossing
/// \[units of y per sample\]. `sigma_n`: standard deviation of the white noise on y.
pub fn canny_timing_variance(sigma_n: f64, kernel: &[f64], ydot: &[f64]) -> Result<f64, String> {
    let k = kernel.len();
    if k % 2 != 1 || ydot.len() != k {
        return Err(format!("kernel (length {k}) must be odd and ydot (length {}) the same length", ydot.len()));
    }
    if !(sigma_n >= 0.0 && sigma_n.is_finite()) {
        return Err(format!("sigma_n = {sigma_n:e} must be non-negative and finite"));
    }
    let g = |i: isize| {
        if i < 0 || i >= k as isize {
            0.0
        } else {
            kernel[i as usize]
        }
    };
    let mut num = 0.0;
    let mut den = 0.0;
    for i in 0..k as isize {
        let fd = 0.5 * (g(i + 1) - g(i - 1));
        num += fd * fd;
        den += fd * ydot[k - 1 - i as usize]; // ẏ(−o)
    }
    let v = sigma_n * sigma_n * num / (den * den);
    if v.is_finite() {
        Ok(v)
    } else {
        Err("the kernel does not localise this edge (Σ ḟ·ẏ = 0)".to_owned())
    }
}

/// Canny's prediction for the crossings of θ_th by a sinusoidal motion θ = A·sin(2π·f·t) (the
/// setting of the dissertation's parametric studies, §4.5), sampled at `Ts`: ẏ around the rising
/// crossing (A·sin φ_c = θ_th) from y = h_cap(θ)·ω,
///
/// ```text
/// ẏ = h_cap′(θ)·ω² + h_cap(θ)·θ̈,   h_cap = −R_s·V_bias·C_s′,   h_cap′ = −R_s·V_bias·C_s″,   θ̈ = −(2πf)²·θ
/// ```
///
/// (the falling crossing is its time mirror and has the same variance). Returns (R_t
/// \[samples²\], R_θ = (ω_c·Ts)²·R_t \[rad²\]) with ω_c = 2πf·A·cos φ_c the speed at the crossing.
/// Eq. 65 is a first-order (high-SNR) result: it holds while the predicted timing spread is
/// well inside the NMS look-ahead (the tests show where it stops holding).
#[allow(clippy::too_many_arguments)]
pub fn canny_sinusoid_variance(
    sigma_n: f64,
    kernel: &[f64],
    profile: &CapacitanceProfile,
    r_s: f64,
    v_bias: f64,
    amplitude: f64,
    freq: f64,
    Ts: f64,
) -> Result<(f64, f64), String> {
    let th = profile.theta_th();
    if !(Ts > 0.0 && Ts.is_finite() && freq > 0.0 && freq.is_finite() && amplitude.is_finite() && amplitude > th.abs())
    {
        return Err(format!(
            "need Ts = {Ts:e} > 0, freq = {freq:e} > 0 and amplitude = {amplitude:e} > |theta_th| = {:e}",
            th.abs()
        ));
    }
    let w0 = 2.0 * std::f64::consts::PI * freq;
    let pc = (th / amplitude).asin();
    let h = (kernel.len() / 2) as isize;
    let ydot: Vec<f64> = (-h..=h)
        .map(|o| {
            let ph = pc + w0 * Ts * o as f64;
            let theta = amplitude * ph.sin();
            let omega = amplitude * w0 * ph.cos();
            let (_, c1, c2) = profile.eval2(theta);
            -r_s * v_bias * (c2 * omega * omega - c1 * w0 * w0 * theta) * Ts
        })
        .collect();
    let rt = canny_timing_variance(sigma_n, kernel, &ydot)?;
    let wc = amplitude * w0 * pc.cos();
    Ok((rt, (wc * Ts).powi(2) * rt))
}
