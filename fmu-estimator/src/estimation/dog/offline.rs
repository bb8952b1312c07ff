//! Offline form of the DOG detector (the dissertation's MATLAB `nlfilter` + NMS).
//!
//! [`detect_offline`]: direct convolution over the whole record (valid region only) with any
//! odd-length centred kernel, then the NMS rule of [`super`]. Two kernels: [`sampled_dog_kernel`], the
//! Gaussian derivative sampled on the support of the width w (what `nlfilter` with a 1×w
//! neighbourhood computes: g\[o\] ∝ −o·exp(−o²/2σ²), |o| ≤ ⌊(w−1)/2⌋), and
//! [`DogDesign::effective_kernel`](super::DogDesign::effective_kernel), the kernel the streaming form realises exactly.
#![allow(non_snake_case)]

use serde::{Deserialize, Serialize};

use super::{Detection, CLIP};

/// Which kernel [`DogDesign::detect_offline`](super::DogDesign::detect_offline) convolves with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum OfflineKernel {
    /// The box-cascade kernel of the streaming form ([`DogDesign::effective_kernel`](super::DogDesign::effective_kernel)).
    Effective,
    /// The sampled Gaussian derivative of width w ([`sampled_dog_kernel`]; `nlfilter`).
    SampledGaussian,
}

/// Sampled first-order derivative of a Gaussian, centred, support 2h + 1 with h = ⌊(w − 1)/2⌋
/// (399 taps for w = 400): `g[o] = −o·e^{−o²/2σ²} / Σ_o o²·e^{−o²/2σ²}` (ramp response 1;
/// σ > 0, all zeros for w < 3).
pub fn sampled_dog_kernel(width: usize, sigma: f64) -> Vec<f64> {
    let h = width.saturating_sub(1) / 2;
    let e = |o: f64| (-o * o / (2.0 * sigma * sigma)).exp();
    let norm: f64 = (1..=h).map(|o| 2.0 * (o * o) as f64 * e(o as f64)).sum();
    (0..=2 * h)
        .map(|i| {
            let o = i as f64 - h as f64;
            if norm > 0.0 {
                -o * e(o) / norm
            } else {
                0.0
            }
        })
        .collect()
}

/// √(Σ g²): the standard deviation of R for white input noise of unit standard deviation (a
/// floor of a few times `σ_n·noise_gain` bounds the false-alarm rate).
pub fn noise_gain(kernel: &[f64]) -> f64 {
    kernel.iter().map(|g| g * g).sum::<f64>().sqrt()
}

/// The record as both forms see it: a NaN holds the previous value (0 before the first), values
/// beyond ±2⁶²·Δ saturate.
pub fn sanitize(y: &[f64], quantum: f64) -> Vec<f64> {
    let lim = CLIP as f64 * quantum;
    let mut last = 0.0;
    y.iter()
        .map(|&v| {
            if !v.is_nan() {
                last = v.clamp(-lim, lim);
            }
            last
        })
        .collect()
}

/// Centred direct convolution over the valid region: `out[i] = R[h + i] = Σ_o g[o]·y[h + i − o]`
/// for `h + i` in h … N − 1 − h (kernel length 2h + 1). Empty if the record is shorter than the
/// kernel.
pub fn convolve_valid(y: &[f64], kernel: &[f64]) -> Vec<f64> {
    let k = kernel.len();
    if k == 0 || y.len() < k {
        return Vec::new();
    }
    let h = k / 2;
    (h..y.len() - h)
        .map(|c| {
            // Σ_o g[o + h]·y[c − o]: y index runs from c + h down to c − h
            let mut s = 0.0;
            for (i, g) in kernel.iter().enumerate() {
                s += g * y[c + h - i];
            }
            s
        })
        .collect()
}

/// `½·(p − q)/(p + q)`, p = R\[c\] − R\[c−1\], q = R\[c\] − R\[c+1\] (module doc).
#[inline]
pub(super) fn parabolic(rm: f64, r0: f64, rp: f64) -> f64 {
    let p = r0 - rm;
    let q = r0 - rp;
    if p + q > 0.0 {
        0.5 * (p - q) / (p + q)
    } else {
        0.0
    }
}

/// NMS over a response whose sample i is R[`offset` + i\] (all valid), with the rule of the module
/// doc (look-behind and refractory time `behind`, look-ahead `ahead`): a direct sequential scan,
/// the reference for the streaming deque.
pub fn non_maximum_suppression(r: &[f64], offset: u64, behind: usize, ahead: usize, floor: f64) -> Vec<Detection> {
    let mut out: Vec<Detection> = Vec::new();
    let (b, a) = (behind.max(1), ahead.max(1));
    if r.len() < a + b + 1 {
        return out;
    }
    let mut last: Option<usize> = None;
    for c in b..r.len() - a {
        let v = r[c];
        let above = v > floor;
        if !above || last.is_some_and(|l| l + b >= c) {
            continue;
        }
        let left = r[c - b..c].iter().all(|&x| v > x);
        let right = r[c + 1..=c + a].iter().all(|&x| v >= x);
        if left && right {
            out.push(Detection { index: offset + c as u64, frac: parabolic(r[c - 1], v, r[c + 1]), response: v });
            last = Some(c);
        }
    }
    out
}

/// Offline detection over a whole record: [`sanitize`], [`convolve_valid`] with the centred
/// odd-length `kernel`, [`non_maximum_suppression`] with `behind`, `ahead` and `floor`.
pub fn detect_offline(
    y: &[f64],
    kernel: &[f64],
    behind: usize,
    ahead: usize,
    floor: f64,
    quantum: f64,
) -> Result<Vec<Detection>, String> {
    if kernel.len() % 2 != 1 {
        return Err(format!("a centred kernel has odd length, got {}", kernel.len()));
    }
    if behind == 0 || ahead == 0 {
        return Err(format!("the NMS look-behind ({behind}) and look-ahead ({ahead}) must be at least 1"));
    }
    let y = sanitize(y, quantum);
    let r = convolve_valid(&y, kernel);
    Ok(non_maximum_suppression(&r, (kernel.len() / 2) as u64, behind, ahead, floor))
}
