//! Threshold-crossing detector of case B: a first-order derivative-of-Gaussian (DOG) filter on
//! y_cap, non-maximum suppression (NMS) and a detection floor (dissertation §4.2.2, §4.4.1,
//! Eq. 65; SPEC §5.3). Pure math: no FMI types.
//!
//! # What a crossing looks like
//!
//! y_cap = h_cap(θ)·ω with h_cap = −R_s·V_bias·dC_s/dθ changing sign at the threshold angle θ_th
//! (the capacitance maximum). In either direction of motion y_cap goes from negative to positive
//! there, fast: a crossing is a *rising edge* of y_cap, and the detector looks for local maxima
//! of its smoothed derivative
//!
//! ```text
//! R[c] = Σ_o g[o]·y[c − o],   o = −h … h   (a centred convolution; R is in units of y per sample)
//! ```
//!
//! that stand above the floor `min_response`. Every kernel here is normalised so that a ramp of
//! slope a (units of y per sample) gives R = a: `Σ_o (−o)·g[o] = 1`, `Σ_o g[o] = 0`.
//!
//! # Non-maximum suppression (the same rule in both forms)
//!
//! With a look-behind b and a look-ahead a, sample c is a detection iff R\[c\] > `min_response`,
//!
//! ```text
//! R[c] > R[j] for c − b ≤ j < c,     R[c] ≥ R[j] for c < j ≤ c + a,     no detection in [c − b, c)
//! ```
//!
//! (c is the *first* maximum of its window, and a refractory time b follows each detection: one
//! response per edge even when a is short — a detection that has been reported cannot be taken
//! back, so the first wins), and every R\[j\] of the window is *valid* (its whole kernel support
//! lies inside the record). The detector uses a = ⌊w/2⌋ − D (what is left of the latency after
//! the kernel delay D, below) and by default b = ⌊w/2⌋ (the window of width w reaches that far
//! back; `look_behind` overrides it — it costs no latency).
//!
//! Responses to white noise have a maximum every ≈ 4σ on average (Rice: 2π·√(λ₂/λ₄) = 3.97σ for
//! the DOG), so a short look-ahead alone would answer one edge several times. Crossings of the
//! 625 Hz motion at 500 kHz are ≈ 400 samples apart, twice the refractory time at w = 400. At
//! small w the default b can be shorter than a low-amplitude response peak (whose flat top spans
//! ≈ a sixth of the period): at w = 80, σ = 15 the free-decay record of the tests gets duplicate
//! detections ≈ 42 samples apart in its last third; a look-behind of a quarter period avoids them.
//!
//! The sub-sample refinement is the vertex of the parabola through R\[c−1\], R\[c\], R\[c+1\]: with
//! p = R\[c\] − R\[c−1\] > 0, q = R\[c\] − R\[c+1\] ≥ 0, `frac = ½·(p − q)/(p + q)` ∈ (−½, ½\]; the
//! crossing is estimated at sample `index + frac`.
//!
//! # Offline form (the dissertation's MATLAB `nlfilter` + NMS)
//!
//! [`detect_offline`]: direct convolution over the whole record (valid region only) with any
//! odd-length centred kernel, then the rule above. Two kernels: [`sampled_dog_kernel`], the
//! Gaussian derivative sampled on the support of the width w (what `nlfilter` with a 1×w
//! neighbourhood computes: g\[o\] ∝ −o·exp(−o²/2σ²), |o| ≤ ⌊(w−1)/2⌋), and
//! [`DogDesign::effective_kernel`], the kernel the streaming form realises exactly.
//!
//! # Streaming form, O(1) per sample ([`StreamingDog`])
//!
//! A cascade of n ≤ 4 box filters (running sums) of integer lengths L₁…Lₙ approximates a
//! Gaussian (central limit theorem; 4 boxes are a cubic B-spline): its variance is
//! Σ(Lᵢ² − 1)/12. A difference with lag 2 (`(s_n − s_{n−2})/2`, when Σ(Lᵢ − 1) is even) or lag 1
//! (when it is odd) turns it into the DOG; the lag is chosen so that the kernel is antisymmetric
//! about an *integer* delay D = (Σ(Lᵢ − 1) + lag)/2, its support is 2D + 1 samples, and
//!
//! ```text
//! σ_eff² = Σ(Lᵢ² − 1)/12 + (¼ if lag = 2)      (the difference (δ₀ − δ₂)/2 = Δ∗(δ₀ + δ₁)/2 adds ¼)
//! ```
//!
//! The lengths are chosen (two adjacent integers) to bring σ_eff² closest to σ²; at σ = 15 this
//! is 4 × 26 with lag 2: σ_eff = 15.008, D = 51. If the 4-box kernel does not fit into the width
//! (D ≤ w/2 − 1 is needed), 3 and then 2 boxes are tried (w = 80, σ = 15 → 36 + 37, lag 1,
//! σ_eff = 14.90, D = 36).
//!
//! **Exact arithmetic.** The input is quantised once, q = the integer nearest to y/Δ
//! (Δ = `quantum`, 2⁻⁴⁰ by default, saturating at |q| ≤ 2⁶²), and every running sum and the
//! difference are i128: each sum is bounded by 2⁶²·ΠLᵢ ≤ 2¹⁰⁶ (ΠLᵢ ≤ 2⁴⁴ for D < 4096), so
//! nothing overflows and nothing drifts — the response at
//! sample 10⁹ is the same integer as the direct convolution of the quantised record. One
//! multiplication by Δ/(lag·ΠLᵢ) gives the response in units of y per sample.
//!
//! **Match to the direct convolution** (tested): against the f64 direct convolution of the
//! unquantised record with the same effective kernel,
//!
//! ```text
//! |R_stream − R_direct| ≤ (Δ/2)·Σ|g| + 2ε·|R| + γ_K·Σ|g[o]|·|y[c − o]|,   γ_K = K·ε/(1 − K·ε)
//! ```
//!
//! (quantisation of the input; the final conversion and scaling; the rounding of the K-term f64
//! sum). At the defaults this is ≈ 1e-13 V/sample against a noise level of ≈ 3e-4.
//!
//! **Latency.** R\[c\] is known at input sample c + D. NMS needs the look-ahead a = ⌊w/2⌋ − D ≥ 1,
//! so every detection is reported exactly `latency` = ⌊w/2⌋ samples after the crossing sample
//! (at the input that completes it), carrying the crossing's sample index.
//!
//! **Cost.** Per sample: n ≤ 4 running sums (a ring read, a ring write, two integer
//! additions each), one difference, one conversion, and a monotonic deque for the sliding
//! window maximum of NMS (Lemire's algorithm: each response is pushed and popped at most once,
//! amortised O(1)). Nothing depends on w except the sizes of rings allocated once at
//! construction; nothing is allocated per sample.
//!
//! **Missing and extreme samples.** A NaN input holds the previous sample value (counted); a
//! value beyond ±2⁶²·Δ saturates (counted). [`detect_offline`] applies the same rule.
//!
//! # Timing-error variance (Canny, Eq. 65)
//!
//! [`canny_timing_variance`]: `R_t = σ_n²·Σ ḟ(o)² / (Σ ḟ(o)·ẏ(−o))²` \[samples²\] with the kernel's
//! derivative ḟ (central differences of its taps) and the noise-free signal derivative ẏ around
//! the crossing; [`canny_sinusoid_variance`] builds ẏ for the crossings of the comb profile by
//! a sinusoidal motion (the dissertation's parametric-study setting) and converts to an angle
//! variance. This is the variance of the parabolic-refined peak location to first order in the
//! noise (the Monte-Carlo test checks it).
//!
//! Note on bias (a property of the method, not of this implementation): the detector finds the
//! maximum of dy/dt, which is exactly at θ_th only for a symmetric edge. With the spring
//! equilibrium at 0 ≠ θ_th the acceleration skews the edge: for a small amplitude and a locally
//! linear h_cap the maximum of dy/dt = κ·(ω² − ωn²·θ·(θ − θ_th)) lies at θ = θ_th/4. With the
//! curvature of a Gaussian profile (width θ0) and amplitude A, to first order in θ_th, the
//! detected angle is θ_th + x with
//!
//! ```text
//! x ≈ −3·θ_th / (4 + 6·A²/θ0²)      (both directions of motion; −0.63 mrad at A = 0.15 rad,
//!                                     −2.6 mrad at A = 0.02 rad for θ_th = 3.7 mrad, θ0 = 0.1 rad)
//! ```
//!
//! (noise-free detection with the σ = 15 kernel: −0.57 and −2.60 mrad). It enters R_θ,th when
//! that is taken from detection-error statistics, as a bias.
#![allow(non_snake_case)]

use serde::{Deserialize, Serialize};

use crate::sensing::comb::CombProfile;

/// Largest width w accepted (window and ring sizes are allocated from it once).
pub const MAX_WIDTH: usize = 8192;
/// Most box filters in the cascade.
pub const MAX_BOXES: usize = 4;
/// Smallest σ accepted \[samples\] (σ = ½ is a bare central difference).
pub const MIN_SIGMA: f64 = 0.5;
/// Default input quantum Δ = 2⁻⁴⁰ (≈ 9.1e-13 in the units of y; a power of two, so y/Δ is exact).
pub const DEFAULT_QUANTUM: f64 = 1.0 / (1u64 << 40) as f64;
/// Saturation of the quantised input, |q| ≤ 2⁶² (fits i64; sums stay below 2¹¹⁵).
const CLIP: i64 = 1 << 62;
/// Most samples a restored detector may have seen (2⁶², 290 000 years at 500 kHz): every index
/// sum of [`StreamingDog::push`] stays far from overflow.
pub const MAX_SAMPLES: u64 = 1 << 62;

/// What the user asks for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DogConfig {
    /// Width w \[samples\]: the kernel support of the offline form and twice the latency.
    pub width: usize,
    /// σ of the Gaussian \[samples\].
    pub sigma: f64,
    /// Detection floor: local maxima with R ≤ `min_response` are not crossings \[y per sample\].
    pub min_response: f64,
    /// Most box filters to use (2 ≤ · ≤ 4; fewer are used if the kernel does not fit the width).
    pub max_boxes: usize,
    /// Input quantum Δ of the streaming form \[units of y\].
    pub quantum: f64,
    /// NMS look-behind and refractory time \[samples\]; `None`: ⌊w/2⌋.
    pub look_behind: Option<usize>,
}

impl DogConfig {
    /// `width`, `sigma`, `min_response`; at most 4 boxes, quantum 2⁻⁴⁰, look-behind ⌊w/2⌋.
    pub fn new(width: usize, sigma: f64, min_response: f64) -> Self {
        DogConfig {
            width,
            sigma,
            min_response,
            max_boxes: MAX_BOXES,
            quantum: DEFAULT_QUANTUM,
            look_behind: None,
        }
    }
}

/// The validated detector: box lengths, delay, NMS look-behind and look-ahead, latency. All sizes
/// in samples.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DogDesign {
    width: usize,
    sigma: f64,
    sigma_eff: f64,
    min_response: f64,
    /// box lengths (≥ 2; the first `n_boxes` entries are used)
    boxes: [usize; MAX_BOXES],
    n_boxes: usize,
    /// 1 or 2
    lag: usize,
    delay: usize,
    ahead: usize,
    behind: usize,
    latency: usize,
    quantum: f64,
}

/// Box lengths, lag and the resulting variance and delay of one candidate cascade.
#[derive(Clone, Copy, Debug)]
struct Plan {
    boxes: [usize; MAX_BOXES],
    n: usize,
    lag: usize,
    delay: usize,
    variance: f64,
}

fn plan(lengths: &[usize]) -> Plan {
    let mut boxes = [0; MAX_BOXES];
    let mut n = 0;
    let mut spread = 0usize; // Σ(L − 1)
    let mut variance = 0.0;
    for &l in lengths {
        spread += l - 1;
        variance += ((l * l - 1) as f64) / 12.0;
        if l > 1 {
            boxes[n] = l;
            n += 1;
        }
    }
    let lag = if spread & 1 == 0 { 2 } else { 1 };
    if lag == 2 {
        variance += 0.25;
    }
    Plan {
        boxes,
        n,
        lag,
        delay: (spread + lag) / 2,
        variance,
    }
}

/// Best cascade of `n` boxes (two adjacent lengths) for the variance `v`.
fn best_plan(v: f64, n: usize) -> Plan {
    let base = ((12.0 * v / n as f64 + 1.0).sqrt().floor() as usize).max(1);
    let mut best: Option<(f64, Plan)> = None;
    for l in base.saturating_sub(1).max(1)..=base + 1 {
        for k in 0..=n {
            let lengths: Vec<usize> = (0..n).map(|i| if i < k { l + 1 } else { l }).collect();
            let p = plan(&lengths);
            let err = (p.variance - v).abs();
            let better = match &best {
                None => true,
                Some((e, b)) => err < *e - 1e-12 || (err <= *e + 1e-12 && p.delay < b.delay),
            };
            if better {
                best = Some((err, p));
            }
        }
    }
    // base ≥ 1 and the loops run at least once
    best.map(|(_, p)| p).unwrap_or_else(|| plan(&[1; 1]))
}

impl DogDesign {
    /// Validates `cfg` and chooses the cascade (module doc). Errors name the offending values.
    pub fn new(cfg: &DogConfig) -> Result<Self, String> {
        let w = cfg.width;
        if !(4..=MAX_WIDTH).contains(&w) {
            return Err(format!(
                "dog_width = {w} samples must be in 4..={MAX_WIDTH}"
            ));
        }
        if !(cfg.sigma >= MIN_SIGMA && cfg.sigma.is_finite()) {
            return Err(format!(
                "dog_sigma = {} samples must be finite and >= {MIN_SIGMA}",
                cfg.sigma
            ));
        }
        if !cfg.min_response.is_finite() {
            return Err(format!(
                "dog_min_response = {} must be finite",
                cfg.min_response
            ));
        }
        if !(2..=MAX_BOXES).contains(&cfg.max_boxes) {
            return Err(format!(
                "max_boxes = {} must be in 2..={MAX_BOXES}",
                cfg.max_boxes
            ));
        }
        if !(cfg.quantum > 0.0 && cfg.quantum.is_finite()) {
            return Err(format!(
                "quantum = {:e} must be positive and finite",
                cfg.quantum
            ));
        }
        let latency = w / 2;
        let behind = cfg.look_behind.unwrap_or(latency);
        if !(1..=MAX_WIDTH).contains(&behind) {
            return Err(format!(
                "look_behind = {behind} samples must be in 1..={MAX_WIDTH}"
            ));
        }
        let max_delay = latency - 1; // look-ahead ≥ 1
        let v = cfg.sigma * cfg.sigma;
        let mut chosen = None;
        for n in (2..=cfg.max_boxes).rev() {
            let p = best_plan(v, n);
            if p.delay <= max_delay {
                chosen = Some(p);
                break;
            }
        }
        let p = chosen.ok_or_else(|| {
            let p2 = best_plan(v, 2);
            format!(
                "dog_sigma = {} samples needs a kernel of {} samples (delay {}), which does not fit dog_width = {w} (delay must be <= w/2 - 1 = {max_delay}); widen the window or reduce sigma",
                cfg.sigma,
                2 * p2.delay + 1,
                p2.delay
            )
        })?;
        Ok(DogDesign {
            width: w,
            sigma: cfg.sigma,
            sigma_eff: p.variance.sqrt(),
            min_response: cfg.min_response,
            boxes: p.boxes,
            n_boxes: p.n,
            lag: p.lag,
            delay: p.delay,
            ahead: latency - p.delay,
            behind,
            latency,
            quantum: cfg.quantum,
        })
    }

    /// Width w \[samples\].
    pub fn width(&self) -> usize {
        self.width
    }
    /// Requested σ \[samples\].
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
    /// σ of the box-cascade Gaussian \[samples\] (module doc).
    pub fn sigma_eff(&self) -> f64 {
        self.sigma_eff
    }
    /// Detection floor \[y per sample\].
    pub fn min_response(&self) -> f64 {
        self.min_response
    }
    /// Box lengths of the cascade.
    pub fn boxes(&self) -> &[usize] {
        &self.boxes[..self.n_boxes]
    }
    /// Lag of the final difference (1 or 2).
    pub fn lag(&self) -> usize {
        self.lag
    }
    /// Delay D of the effective kernel: R\[c\] is known at input sample c + D.
    pub fn delay(&self) -> usize {
        self.delay
    }
    /// NMS look-ahead a = latency − D.
    pub fn look_ahead(&self) -> usize {
        self.ahead
    }
    /// NMS look-behind and refractory time b (⌊w/2⌋ unless configured).
    pub fn look_behind(&self) -> usize {
        self.behind
    }
    /// Samples between a crossing and the input at which it is reported, ⌊w/2⌋.
    pub fn latency(&self) -> usize {
        self.latency
    }
    /// Input quantum Δ of the streaming form.
    pub fn quantum(&self) -> f64 {
        self.quantum
    }

    /// `lag·ΠLᵢ`: the integer taps divided by it are the effective kernel.
    fn divisor(&self) -> f64 {
        let p: f64 = self.boxes().iter().map(|&l| l as f64).product();
        p * self.lag as f64
    }

    /// The integer taps of the causal kernel, k\[j\], j = 0 … 2D (`R[n − D] ∝ Σ k[j]·q[n − j]`).
    fn kernel_int(&self) -> Vec<i128> {
        let mut k: Vec<i128> = vec![1];
        for &l in self.boxes() {
            let mut next = vec![0i128; k.len() + l - 1];
            for (i, &a) in k.iter().enumerate() {
                for t in next[i..i + l].iter_mut() {
                    *t += a;
                }
            }
            k = next;
        }
        let mut out = vec![0i128; k.len() + self.lag];
        for (i, &a) in k.iter().enumerate() {
            out[i] += a;
            out[i + self.lag] -= a;
        }
        out
    }

    /// The kernel the streaming form realises, centred: g\[o\] at index o + D, o = −D … D
    /// (length 2D + 1, odd, antisymmetric, `Σ(−o)·g[o] = 1`).
    pub fn effective_kernel(&self) -> Vec<f64> {
        let d = self.divisor();
        self.kernel_int()
            .into_iter()
            .map(|k| k as f64 / d)
            .collect()
    }

    /// [`sampled_dog_kernel`] of this width and σ (the `nlfilter` kernel).
    pub fn sampled_kernel(&self) -> Vec<f64> {
        sampled_dog_kernel(self.width, self.sigma)
    }

    /// Offline detection (module doc) with this design's NMS windows and floor and the chosen
    /// kernel.
    pub fn detect_offline(&self, y: &[f64], kernel: OfflineKernel) -> Vec<Detection> {
        let g = match kernel {
            OfflineKernel::Effective => self.effective_kernel(),
            OfflineKernel::SampledGaussian => self.sampled_kernel(),
        };
        // the kernel is odd by construction, so this cannot fail
        detect_offline(
            y,
            &g,
            self.behind,
            self.ahead,
            self.min_response,
            self.quantum,
        )
        .unwrap_or_default()
    }
}

/// Which kernel [`DogDesign::detect_offline`] convolves with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum OfflineKernel {
    /// The box-cascade kernel of the streaming form ([`DogDesign::effective_kernel`]).
    Effective,
    /// The sampled Gaussian derivative of width w ([`sampled_dog_kernel`]; `nlfilter`).
    SampledGaussian,
}

/// One detected crossing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Sample index of the crossing (the NMS maximum of R).
    pub index: u64,
    /// Sub-sample refinement (parabolic vertex) in (−½, ½\]: the crossing is at `index + frac`.
    pub frac: f64,
    /// R at `index` \[y per sample\].
    pub response: f64,
}

impl Detection {
    /// `index + frac` \[samples\].
    pub fn time_index(&self) -> f64 {
        self.index as f64 + self.frac
    }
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
fn parabolic(rm: f64, r0: f64, rp: f64) -> f64 {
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
pub fn non_maximum_suppression(
    r: &[f64],
    offset: u64,
    behind: usize,
    ahead: usize,
    floor: f64,
) -> Vec<Detection> {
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
            out.push(Detection {
                index: offset + c as u64,
                frac: parabolic(r[c - 1], v, r[c + 1]),
                response: v,
            });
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
        return Err(format!(
            "a centred kernel has odd length, got {}",
            kernel.len()
        ));
    }
    if behind == 0 || ahead == 0 {
        return Err(format!(
            "the NMS look-behind ({behind}) and look-ahead ({ahead}) must be at least 1"
        ));
    }
    let y = sanitize(y, quantum);
    let r = convolve_valid(&y, kernel);
    Ok(non_maximum_suppression(
        &r,
        (kernel.len() / 2) as u64,
        behind,
        ahead,
        floor,
    ))
}

// ---------------------------------------------------------------------------------------------
// Streaming form
// ---------------------------------------------------------------------------------------------

fn pow2_at_least(n: usize) -> usize {
    n.next_power_of_two().max(2)
}

/// The causal detector (module doc). State of fixed size, allocated once in [`StreamingDog::new`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StreamingDog {
    design: DogDesign,
    /// samples pushed so far (the index of the next input)
    n: u64,
    /// running sums of the boxes
    acc: [i128; MAX_BOXES],
    /// one ring per box (its input history) and one for the difference, concatenated
    ring: Box<[i128]>,
    /// start and mask of each ring (index `MAX_BOXES` is the difference's)
    base: [usize; MAX_BOXES + 1],
    mask: [u64; MAX_BOXES + 1],
    /// recent responses (for the parabola), indexed by input sample
    resp: Box<[f64]>,
    resp_mask: u64,
    /// monotonic deque of (input sample, response) over the NMS window, as a ring
    dq_idx: Box<[u64]>,
    dq_val: Box<[f64]>,
    dq_mask: u64,
    dq_head: u64,
    dq_tail: u64,
    /// previous quantised input (held for a NaN)
    last_q: i64,
    /// input sample at which the last detection's maximum was seen (refractory time)
    last_det: Option<u64>,
    /// the latest valid response
    last_response: Option<f64>,
    missing: u64,
    saturated: u64,
}

impl StreamingDog {
    /// A detector for `design`, in its initial state (no samples seen).
    pub fn new(design: DogDesign) -> Self {
        let mut base = [0; MAX_BOXES + 1];
        let mut mask = [0; MAX_BOXES + 1];
        let mut total = 0;
        for (i, &l) in design.boxes().iter().enumerate() {
            let size = pow2_at_least(l + 1);
            base[i] = total;
            mask[i] = (size - 1) as u64;
            total += size;
        }
        base[MAX_BOXES] = total;
        mask[MAX_BOXES] = 3;
        total += 4;
        let resp_size = pow2_at_least(design.ahead + 2);
        let dq_size = pow2_at_least(design.ahead + design.behind + 2);
        StreamingDog {
            design,
            n: 0,
            acc: [0; MAX_BOXES],
            ring: vec![0i128; total].into_boxed_slice(),
            base,
            mask,
            resp: vec![0.0; resp_size].into_boxed_slice(),
            resp_mask: (resp_size - 1) as u64,
            dq_idx: vec![0; dq_size].into_boxed_slice(),
            dq_val: vec![0.0; dq_size].into_boxed_slice(),
            dq_mask: (dq_size - 1) as u64,
            dq_head: 0,
            dq_tail: 0,
            last_q: 0,
            last_det: None,
            last_response: None,
            missing: 0,
            saturated: 0,
        }
    }

    /// Back to the initial state (the buffers are kept and cleared: equal to a new detector).
    pub fn reset(&mut self) {
        self.n = 0;
        self.acc = [0; MAX_BOXES];
        self.ring.fill(0);
        self.resp.fill(0.0);
        self.dq_idx.fill(0);
        self.dq_val.fill(0.0);
        self.dq_head = 0;
        self.dq_tail = 0;
        self.last_q = 0;
        self.last_det = None;
        self.last_response = None;
        self.missing = 0;
        self.saturated = 0;
    }

    pub fn design(&self) -> &DogDesign {
        &self.design
    }
    /// Samples pushed so far.
    pub fn samples(&self) -> u64 {
        self.n
    }
    /// NaN inputs seen (each held the previous value).
    pub fn missing(&self) -> u64 {
        self.missing
    }
    /// Inputs beyond ±2⁶²·Δ (saturated).
    pub fn saturated(&self) -> u64 {
        self.saturated
    }
    /// R at crossing index `samples() − 1 − delay`, once the kernel has filled (else None).
    pub fn response(&self) -> Option<f64> {
        self.last_response
    }

    /// Crossing sample of the last detection (`index` of the [`Detection`]), if there was one.
    pub fn last_crossing(&self) -> Option<u64> {
        self.last_det.map(|c| c - self.design.delay as u64)
    }

    /// The most detections `samples()` inputs can have produced: the first crossing is at sample
    /// D + b at the earliest, each is reported `latency` samples after it, and the refractory
    /// time b separates them.
    pub fn max_detections(&self) -> u64 {
        let d = &self.design;
        let (first, b) = ((d.delay + d.behind) as u64, d.behind as u64);
        match self.n.checked_sub(1 + d.latency as u64) {
            Some(last) if last >= first => (last - first) / (b + 1) + 1,
            _ => 0,
        }
    }

    /// `lag·ΠLᵢ·R/Δ` (an integer difference of the last stage) in units of y per sample.
    #[inline]
    fn scale(&self, ri: i128) -> f64 {
        let rf = match i64::try_from(ri) {
            Ok(x) => x as f64,
            Err(_) => ri as f64,
        };
        rf * (self.design.quantum / self.design.divisor())
    }

    /// The stages of the cascade as (first ring slot, ring size, length of the running sum):
    /// one per box, then the final difference (its ring of 4, the lag).
    fn stages(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        let d = &self.design;
        (0..d.n_boxes)
            .map(|s| (self.base[s], (self.mask[s] + 1) as usize, d.boxes[s]))
            .chain(std::iter::once((self.base[MAX_BOXES], 4, d.lag)))
    }

    /// Accepts a detector read back from untrusted bytes (a serialized FMU state), or says which
    /// field is wrong. `fresh` is a new detector of the design the parameters give: the design,
    /// ring layout, sizes and masks must equal its; what evolves must be what `push` can have
    /// left after `n` samples: counters ≤ n, every ring entry within the range of its stage and
    /// zero where nothing has been written yet, each running sum equal to the sum of its ring,
    /// each stage's inputs the running sums of the previous stage wherever both rings hold them
    /// (its newest the previous stage's sum), the latest responses those of the difference
    /// ring, every response finite and within the quantiser's range, every deque slot unwritten
    /// or a response as `resp` holds it, the deque a window of at most a + b + 1 increasing
    /// sample indices with non-increasing responses ending at the newest, and the last
    /// detection where the window allows one.
    pub fn check_restored(&self, fresh: &StreamingDog) -> Result<(), String> {
        use mems_core::state_check::{ensure, same};
        same("design", &self.design, &fresh.design)?;
        same("ring offsets (base)", &self.base, &fresh.base)?;
        same("ring masks (mask)", &self.mask, &fresh.mask)?;
        same("ring length", &self.ring.len(), &fresh.ring.len())?;
        same("resp length", &self.resp.len(), &fresh.resp.len())?;
        same("resp_mask", &self.resp_mask, &fresh.resp_mask)?;
        same("dq_idx length", &self.dq_idx.len(), &fresh.dq_idx.len())?;
        same("dq_val length", &self.dq_val.len(), &fresh.dq_val.len())?;
        same("dq_mask", &self.dq_mask, &fresh.dq_mask)?;
        let d = &self.design;
        let n = self.n;
        ensure(n <= MAX_SAMPLES, || format!("n = {n} samples is beyond {MAX_SAMPLES}"))?;
        ensure(self.missing <= n, || format!("missing = {} exceeds the samples n = {n}", self.missing))?;
        ensure(self.saturated <= n, || format!("saturated = {} exceeds the samples n = {n}", self.saturated))?;
        let q = self.last_q;
        let qa = q.unsigned_abs();
        ensure(qa <= CLIP as u64 && (qa < CLIP as u64 || self.saturated > 0) && (n > 0 || q == 0), || {
            format!("last_q = {q} is not a quantised input of {n} samples ({} saturated)", self.saturated)
        })?;
        // the cascade: the input of stage 0 is q, that of stage s + 1 the running sum of stage s
        let (mut bound, mut newest) = (CLIP as u128, q as i128);
        for (s, (b, size, len)) in self.stages().enumerate() {
            let ring = &self.ring[b..b + size];
            let m = (size - 1) as u64;
            for (i, &x) in ring.iter().enumerate() {
                ensure(x.unsigned_abs() <= bound && ((i as u64) < n || x == 0), || {
                    format!("ring[{}] = {x} (stage {s}, slot {i}) is not an input of this stage after {n} samples (|x| <= {bound}, 0 if unwritten)", b + i)
                })?;
            }
            if n > 0 {
                let x = ring[((n - 1) & m) as usize];
                let from = if s == 0 { "last_q".to_owned() } else { format!("acc[{}]", s - 1) };
                ensure(x == newest, || format!("ring[{}] = {x}, the newest input of stage {s}, is not {from} = {newest}", b + ((n - 1) & m) as usize))?;
            }
            if s < d.n_boxes {
                let sum: i128 = (1..=len as u64).map(|i| ring[(n.wrapping_sub(i) & m) as usize]).sum();
                ensure(self.acc[s] == sum, || format!("acc[{s}] = {} is not the sum of its last {len} ring entries ({sum})", self.acc[s]))?;
                newest = sum;
                bound *= len as u128;
            }
        }
        // each stage's input is the running sum of the previous one's wherever the rings hold
        // both: in₊(j) − in₊(j − 1) = in(j) − in(j − L) (inputs before sample 0 are 0)
        let held = |b: usize, z: usize, i: i128| match i {
            i if i < 0 => Some(0),
            i if i >= n as i128 - z as i128 && i < n as i128 => Some(self.ring[b + (i as usize & (z - 1))]),
            _ => None,
        };
        for (s, ((b0, z0, l0), (b1, z1, _))) in self.stages().zip(self.stages().skip(1)).enumerate() {
            for j in (n as i128 - z0.max(z1) as i128).max(0)..n as i128 {
                let four = (held(b1, z1, j), held(b1, z1, j - 1), held(b0, z0, j), held(b0, z0, j - l0 as i128));
                if let (Some(a1), Some(a0), Some(x1), Some(x0)) = four {
                    ensure(a1 - a0 == x1 - x0, || {
                        format!("ring of stage {} at sample {j}: its input rose by {} but the running sum of stage {s} by {}", s + 1, a1 - a0, x1 - x0)
                    })?;
                }
            }
        }
        for s in d.n_boxes..MAX_BOXES {
            ensure(self.acc[s] == 0, || format!("acc[{s}] = {} belongs to no box and must be 0", self.acc[s]))?;
        }
        // responses: valid from input sample 2D on; the last two follow from the difference ring
        let d2 = 2 * d.delay as u64;
        let rmax = 2.0 * CLIP as f64 * d.quantum;
        let diff = &self.ring[self.base[MAX_BOXES]..];
        let r_at = |j: u64| self.scale(diff[(j & 3) as usize] - diff[(j.wrapping_sub(d.lag as u64) & 3) as usize]);
        let want = (n > d2).then(|| r_at(n - 1));
        ensure(self.last_response == want, || format!("last_response = {:?} is not the response of the difference ring ({want:?})", self.last_response))?;
        let rm = self.resp_mask;
        let written = n.saturating_sub(d2); // responses stored so far
        for (i, &r) in self.resp.iter().enumerate() {
            let slot_written = written > rm || ((i as u64).wrapping_sub(d2) & rm) < written;
            ensure(r.is_finite() && r.abs() <= rmax && (slot_written || r == 0.0), || {
                format!("resp[{i}] = {r:e} is not a response after {n} samples (finite, |r| <= {rmax:e}, 0 if unwritten)")
            })?;
        }
        for j in (n.saturating_sub(2)..n).filter(|&j| j >= d2) {
            let (r, w) = (self.resp[(j & rm) as usize], r_at(j));
            ensure(r == w, || format!("resp[{}] = {r:e} is not the response of the difference ring at sample {j} ({w:e})", j & rm))?;
        }
        // the monotonic deque over the NMS window of the newest response
        let (a, b) = (d.ahead as u64, d.behind as u64);
        let (h, t) = (self.dq_head, self.dq_tail);
        ensure(h <= t && t - h <= a + b + 1 && t <= written && (written == 0 || t > h), || {
            format!("dq_head = {h}, dq_tail = {t}: not a window of at most a + b + 1 = {} of the {written} responses (non-empty once there is one)", a + b + 1)
        })?;
        // every slot: never written (0, 0), or a response pushed (sample ≥ 2D) as resp holds it
        for (i, (&j, &v)) in self.dq_idx.iter().zip(self.dq_val.iter()).enumerate() {
            let unwritten = j == 0 && v.to_bits() == 0;
            let pushed = j >= d2 && j < n && v.is_finite() && v.abs() <= rmax && (n - 1 - j > rm || self.resp[(j & rm) as usize] == v);
            ensure(unwritten || pushed, || {
                format!("dq slot {i} = (sample {j}, {v:e}) is not a response pushed in {n} samples (sample >= {d2}, finite, |r| <= {rmax:e}, as resp holds it)")
            })?;
        }
        let mut prev: Option<(u64, f64)> = None;
        for p in h..t {
            let slot = (p & self.dq_mask) as usize;
            let (j, v) = (self.dq_idx[slot], self.dq_val[slot]);
            let in_window = j >= d2 && j + a + b + 1 >= n && prev.is_none_or(|(pj, pv)| pj < j && pv >= v);
            let stored = n - 1 - j > rm || self.resp[(j & rm) as usize] == v;
            ensure(in_window && stored, || {
                format!("dq[{p}] = (sample {j}, {v:e}) does not continue a deque of increasing samples and non-increasing responses in the window of sample {} (or is not resp[{}])", n - 1, j & rm)
            })?;
            prev = Some((j, v));
        }
        if let Some((j, v)) = prev {
            ensure(j == n - 1 && Some(v) == self.last_response, || format!("the deque ends at (sample {j}, {v:e}), not at the newest response"))?;
        }
        if let Some(c) = self.last_det {
            ensure(c >= d2 + b && n.checked_sub(a).is_some_and(|m| c < m), || format!("last_det = {c} is outside the samples that can hold a detection ({}..={})", d2 + b, n.saturating_sub(1 + a)))?;
        }
        Ok(())
    }

    #[inline]
    fn quantise(&mut self, y: f64) -> i64 {
        if y.is_nan() {
            self.missing += 1;
            return self.last_q;
        }
        let q = self.quantised(y);
        // (below 2⁶² in magnitude the largest f64 is 2⁶² − 512: ±2⁶² only by saturation)
        self.saturated += (q.abs() == CLIP) as u64;
        self.last_q = q;
        q
    }

    /// The quantised value of an input that is not NaN: the integer nearest to y/Δ, saturated
    /// at ±2⁶².
    #[inline]
    pub fn quantised(&self, y: f64) -> i64 {
        let x = y / self.design.quantum;
        // nearest integer (ties to even): adding 1.5·2⁵² rounds exactly for |x| < 2⁵¹ and avoids
        // a libm call; beyond, `round` (and from 2⁵² on x is an integer already)
        let x = if x.abs() < 2251799813685248.0 {
            (x + 6755399441055744.0) - 6755399441055744.0
        } else {
            x.round()
        };
        if x >= CLIP as f64 {
            CLIP
        } else if x <= -(CLIP as f64) {
            -CLIP
        } else {
            x as i64
        }
    }

    /// The quantised input of sample j (a NaN's held value), while the first stage's ring still
    /// holds it.
    pub fn input(&self, j: u64) -> Option<i128> {
        let (b, size, _) = self.stages().next()?;
        (j < self.n && self.n - j <= size as u64).then(|| self.ring[b + (j & (size as u64 - 1)) as usize])
    }

    /// Consumes input sample n = `samples()` and returns the detection whose crossing is at
    /// sample n − latency, if there is one. O(1) amortised, no allocation.
    #[inline]
    pub fn push(&mut self, y: f64) -> Option<Detection> {
        let n = self.n;
        self.n += 1;
        let mut v = self.quantise(y) as i128;
        for s in 0..self.design.n_boxes.min(MAX_BOXES) {
            let len = self.design.boxes[s] as u64;
            let (b, mk) = (self.base[s], self.mask[s]);
            let old = self.ring[b + (n.wrapping_sub(len) & mk) as usize];
            self.ring[b + (n & mk) as usize] = v;
            self.acc[s] += v - old;
            v = self.acc[s];
        }
        let b = self.base[MAX_BOXES];
        let old = self.ring[b + (n.wrapping_sub(self.design.lag as u64) & 3) as usize];
        self.ring[b + (n & 3) as usize] = v;
        let r = self.scale(v - old);

        let d2 = 2 * self.design.delay as u64;
        if n < d2 {
            return None; // the kernel reaches before the first sample: not valid
        }
        self.last_response = Some(r);
        self.resp[(n & self.resp_mask) as usize] = r;
        // monotonic deque: values non-increasing from the head (earliest maximum first). It never
        // holds more than a + b + 1 entries; should a corrupted state say otherwise it is emptied,
        // so that both loops below are bounded by its capacity (a restored state is checked, see
        // `check_restored`: this is defence in depth)
        if self.dq_tail.wrapping_sub(self.dq_head) > self.dq_mask {
            self.dq_head = self.dq_tail;
        }
        while self.dq_tail > self.dq_head
            && self.dq_val[((self.dq_tail - 1) & self.dq_mask) as usize] < r
        {
            self.dq_tail -= 1;
        }
        let slot = (self.dq_tail & self.dq_mask) as usize;
        self.dq_idx[slot] = n;
        self.dq_val[slot] = r;
        self.dq_tail += 1;
        let (a, b) = (self.design.ahead as u64, self.design.behind as u64);
        // window [c − b, c + a] of the candidate c = n − a
        // (n − idx > a + b: stops at the newest entry whatever the stored indices)
        while n.saturating_sub(self.dq_idx[(self.dq_head & self.dq_mask) as usize]) > a + b {
            self.dq_head += 1;
        }
        if n < d2 + a + b {
            return None; // the window is not all valid yet
        }
        let h = (self.dq_head & self.dq_mask) as usize;
        let c = n - a;
        if self.dq_idx[h] == c
            && self.dq_val[h] > self.design.min_response
            && self.last_det.is_none_or(|l| c.saturating_sub(l) > b)
        {
            self.last_det = Some(c);
            let at = |j: u64| self.resp[(j & self.resp_mask) as usize];
            let frac = parabolic(at(c - 1), at(c), at(c + 1));
            Some(Detection {
                index: c - self.design.delay as u64,
                frac,
                response: self.dq_val[h],
            })
        } else {
            None
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Canny's timing-error variance (Eq. 65)
// ---------------------------------------------------------------------------------------------

/// Eq. 65 in samples: `R_t = σ_n²·Σ_o ḟ(o)² / (Σ_o ḟ(o)·ẏ(−o))²` \[samples²\].
///
/// `kernel`: centred taps g\[o\] (length 2h + 1, o = −h … h); ḟ(o) = (g\[o+1\] − g\[o−1\])/2 (g = 0
/// outside). `ydot`: the noise-free signal derivative ẏ at sample offsets −h … h from the crossing
/// \[units of y per sample\]. `sigma_n`: standard deviation of the white noise on y.
pub fn canny_timing_variance(sigma_n: f64, kernel: &[f64], ydot: &[f64]) -> Result<f64, String> {
    let k = kernel.len();
    if k % 2 != 1 || ydot.len() != k {
        return Err(format!(
            "kernel (length {k}) must be odd and ydot (length {}) the same length",
            ydot.len()
        ));
    }
    if !(sigma_n >= 0.0 && sigma_n.is_finite()) {
        return Err(format!(
            "sigma_n = {sigma_n:e} must be non-negative and finite"
        ));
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
    profile: &CombProfile,
    r_s: f64,
    v_bias: f64,
    amplitude: f64,
    freq: f64,
    Ts: f64,
) -> Result<(f64, f64), String> {
    let th = profile.theta_th();
    if !(Ts > 0.0
        && Ts.is_finite()
        && freq > 0.0
        && freq.is_finite()
        && amplitude.is_finite()
        && amplitude > th.abs())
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

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use crate::test_support::synthetic::*;
    use super::*;
    use mems_core::noise::Rng;

    fn design(w: usize, sigma: f64, floor: f64) -> DogDesign {
        DogDesign::new(&DogConfig::new(w, sigma, floor)).expect("valid design")
    }

    fn stream(d: &DogDesign, y: &[f64]) -> (Vec<Option<f64>>, Vec<(u64, Detection)>) {
        let mut s = StreamingDog::new(*d);
        let mut resp = Vec::with_capacity(y.len());
        let mut det = Vec::new();
        for (n, &v) in y.iter().enumerate() {
            if let Some(x) = s.push(v) {
                det.push((n as u64, x));
            }
            resp.push(s.response());
        }
        (resp, det)
    }

    /// Floor = 5 standard deviations of R under the white noise σ_n (false alarms ≈ 3e-7 per
    /// sample); a rule fixed before any data are looked at.
    fn floor_for(d: &DogDesign, sigma_n: f64) -> f64 {
        5.0 * sigma_n * noise_gain(&d.effective_kernel())
    }

    #[test]
    fn design_of_the_baseline_and_its_fallbacks() {
        let d = design(400, 15.0, 0.0);
        assert_eq!(d.boxes(), &[26, 26, 26, 26]);
        assert_eq!(
            (
                d.lag(),
                d.delay(),
                d.look_ahead(),
                d.look_behind(),
                d.latency()
            ),
            (2, 51, 149, 200, 200)
        );
        assert!((d.sigma_eff() - 225.25f64.sqrt()).abs() < 1e-15);
        // w = 80: 4 and 3 boxes do not fit (delay 51, 44 > 39), 2 do
        let d = design(80, 15.0, 0.0);
        assert_eq!(
            (d.boxes(), d.lag(), d.delay(), d.look_ahead()),
            (&[37usize, 36][..], 1, 36, 4)
        );
        // σ = 1.5: three boxes of 3 and one of 2, variance exactly 2.25
        let d = design(400, 1.5, 0.0);
        assert_eq!(d.boxes(), &[3, 3, 3, 2]);
        assert_eq!(d.sigma_eff(), 1.5);
        // σ = ½: a bare central difference
        let d = design(8, 0.5, 0.0);
        assert_eq!((d.boxes().len(), d.lag(), d.delay()), (0, 2, 1));
        for (w, s) in [
            (400, 15.0),
            (80, 15.0),
            (400, 45.0),
            (4000, 150.0),
            (400, 1.5),
            (100, 7.3),
        ] {
            let d = design(w, s, 0.0);
            assert!(
                (d.sigma_eff() / s - 1.0).abs() < 0.02,
                "w {w} σ {s}: σ_eff {}",
                d.sigma_eff()
            );
            assert_eq!(d.delay() + d.look_ahead(), w / 2);
            assert_eq!(d.effective_kernel().len(), 2 * d.delay() + 1);
        }
        // errors name the values
        for (cfg, what) in [
            (DogConfig::new(3, 1.0, 0.0), "dog_width"),
            (DogConfig::new(MAX_WIDTH + 1, 1.0, 0.0), "dog_width"),
            (DogConfig::new(400, 0.2, 0.0), "dog_sigma"),
            (DogConfig::new(400, f64::NAN, 0.0), "dog_sigma"),
            (DogConfig::new(400, 15.0, f64::INFINITY), "dog_min_response"),
            (DogConfig::new(60, 15.0, 0.0), "does not fit"),
            (
                DogConfig {
                    quantum: 0.0,
                    ..DogConfig::new(400, 15.0, 0.0)
                },
                "quantum",
            ),
            (
                DogConfig {
                    max_boxes: 5,
                    ..DogConfig::new(400, 15.0, 0.0)
                },
                "max_boxes",
            ),
            (
                DogConfig {
                    look_behind: Some(0),
                    ..DogConfig::new(400, 15.0, 0.0)
                },
                "look_behind",
            ),
        ] {
            let e = DogDesign::new(&cfg).expect_err("invalid");
            assert!(e.contains(what), "{e}");
        }
    }

    /// The effective kernel: antisymmetric, ramp response exactly 1, its integral (the smoothing
    /// kernel, recovered by a running sum) has variance σ_eff² and is close to the sampled
    /// Gaussian of σ_eff: relative L2 distance < 5 % for 4 boxes (4.2 % at σ = 15; a cubic
    /// B-spline), < 10 % for 2 (8.7 % at σ = 15, w = 80; a triangle), < 25 % at σ = 1.5 (23 %:
    /// boxes of 2 and 3 samples against a Gaussian only 3 samples wide). The derivative kernels differ
    /// more (printed: 11 % and 39 %); what matters for detection is the timing, compared in
    /// `streaming_and_offline_agree_on_ycap` and through Eq. 65 in the Monte-Carlo test.
    #[test]
    fn effective_kernel_is_a_dog() {
        for (w, s, bound) in [
            (400, 15.0, 0.05),
            (400, 45.0, 0.05),
            (80, 15.0, 0.10),
            (400, 1.5, 0.25),
        ] {
            let d = design(w, s, 0.0);
            let g = d.effective_kernel();
            let h = g.len() / 2;
            for i in 0..g.len() {
                assert_eq!(g[i], -g[g.len() - 1 - i]);
            }
            let ramp: f64 = g
                .iter()
                .enumerate()
                .map(|(i, &v)| -(i as f64 - h as f64) * v)
                .sum();
            assert!((ramp - 1.0).abs() < 1e-13, "{ramp}");
            // g = (S(o) − S(o − lag))/lag ⇒ S = lag·cumsum(g) … (for lag 2, the box2∗S kernel)
            let mut cs = 0.0;
            let sm: Vec<f64> = g
                .iter()
                .map(|&v| {
                    cs += v;
                    cs
                })
                .collect();
            let tot: f64 = sm.iter().sum();
            let mean: f64 = sm
                .iter()
                .enumerate()
                .map(|(i, &v)| i as f64 * v)
                .sum::<f64>()
                / tot;
            let var: f64 = sm
                .iter()
                .enumerate()
                .map(|(i, &v)| (i as f64 - mean).powi(2) * v)
                .sum::<f64>()
                / tot;
            let var_expected = d.sigma_eff().powi(2);
            assert!(
                (var - var_expected).abs() < 1e-9 * var_expected,
                "w {w} σ {s}: {var} vs {var_expected}"
            );
            // distances to the sampled Gaussian and its derivative (σ_eff, same support)
            let se = d.sigma_eff();
            let e = |o: f64| (-o * o / (2.0 * se * se)).exp();
            let gs: Vec<f64> = (0..g.len()).map(|i| e(i as f64 - h as f64)).collect();
            let gsum: f64 = gs.iter().sum();
            let dist_s = sm
                .iter()
                .zip(&gs)
                .map(|(a, b)| (a / tot - b / gsum).powi(2))
                .sum::<f64>()
                .sqrt()
                / gs.iter().map(|b| (b / gsum).powi(2)).sum::<f64>().sqrt();
            let nrm: f64 = (1..=h).map(|o| 2.0 * (o * o) as f64 * e(o as f64)).sum();
            let sd: Vec<f64> = (0..g.len())
                .map(|i| -(i as f64 - h as f64) * e(i as f64 - h as f64) / nrm)
                .collect();
            let dist_d = g
                .iter()
                .zip(&sd)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
                / noise_gain(&sd);
            println!(
                "w {w} σ {s}: boxes {:?} lag {} σ_eff {:.4}; smoothing kernel vs Gaussian {:.4}, g vs DOG {:.4} (relative L2)",
                d.boxes(),
                d.lag(),
                se,
                dist_s,
                dist_d
            );
            assert!(dist_s < bound, "w {w} σ {s}: relative distance {dist_s}");
        }
    }

    /// The stated tolerance of the module doc holds sample by sample against the direct f64
    /// convolution, on noise, on a y_cap record and on a huge-amplitude record, for several
    /// designs; the worst ratio of the error to its bound is printed.
    #[test]
    fn streaming_response_matches_direct_convolution() {
        let mut rng = Rng::new(11);
        let n = 12_000;
        let (th, om) = sinusoid(n, 0.15, 625.0, 0.3);
        let (_, ycap) = readout(&profile(), &th, &om, SIGMA_N, &mut rng);
        let noise: Vec<f64> = (0..n).map(|_| rng.gaussian(1.0)).collect();
        let huge: Vec<f64> = (0..n).map(|_| 1e5 * rng.gaussian(1.0)).collect();
        let eps = f64::EPSILON;
        for (w, s) in [
            (400, 15.0),
            (80, 15.0),
            (400, 45.0),
            (400, 1.5),
            (4000, 150.0),
        ] {
            let d = design(w, s, 0.0);
            let g = d.effective_kernel();
            let kk = g.len() as f64;
            let sum_abs: f64 = g.iter().map(|v| v.abs()).sum();
            let gamma = kk * eps / (1.0 - kk * eps);
            let mut worst: f64 = 0.0;
            for y in [&ycap, &noise, &huge] {
                let direct = convolve_valid(y, &g);
                let (resp, _) = stream(&d, y);
                let h = d.delay();
                for (i, &rd) in direct.iter().enumerate() {
                    let c = h + i; // crossing index; known at input c + D
                    let rs = resp[c + h].expect("valid response");
                    let mag: f64 = g
                        .iter()
                        .enumerate()
                        .map(|(j, gv)| gv.abs() * y[c + h - j].abs())
                        .sum();
                    let bound = 0.5 * d.quantum() * sum_abs + 2.0 * eps * rs.abs() + gamma * mag;
                    let err = (rs - rd).abs();
                    assert!(
                        err <= bound,
                        "w {w} σ {s} c {c}: {rs} vs {rd} (err {err:e} > bound {bound:e})"
                    );
                    worst = worst.max(err / bound);
                }
            }
            println!("w {w} σ {s}: worst |R_stream − R_direct| / bound = {worst:.3}");
        }
    }

    /// Drift-free: inputs on the quantum grid, 400 000 samples of large values; the streaming
    /// response equals the exact integer convolution, bit for bit, to the last sample.
    #[test]
    fn streaming_is_exact_and_drift_free() {
        let d = design(400, 15.0, 0.0);
        let q = d.quantum();
        let mut rng = Rng::new(5);
        let n = 400_000;
        let qs: Vec<i64> = (0..n).map(|_| (rng.gaussian(1.0) * 1e15) as i64).collect();
        let y: Vec<f64> = qs.iter().map(|&k| k as f64 * q).collect();
        let ki = d.kernel_int();
        let div = d.divisor();
        let mut s = StreamingDog::new(d);
        for (i, &v) in y.iter().enumerate() {
            s.push(v);
            if i >= ki.len() && (i % 9973 == 0 || i + 1 == n) {
                let exact: i128 = ki
                    .iter()
                    .enumerate()
                    .map(|(j, &k)| k * qs[i - j] as i128)
                    .sum();
                let expect = exact as f64 * (q / div);
                assert_eq!(s.response(), Some(expect), "sample {i}");
            }
        }
        assert_eq!(s.saturated(), 0);
    }

    /// Synthetic y_cap record of the brief (θ = 0.15 rad sin at 625 Hz, 500 kHz, σ_n = 0.0435 V):
    /// streaming and offline (same effective kernel) give the same detections — same indices,
    /// fractions within 1e-9 — each reported exactly `latency` samples after its crossing; every
    /// true crossing is found once; the nlfilter-equivalent (sampled DOG) offline form finds the
    /// same crossings, displaced by less (rms) than the noise displaces either from the truth.
    #[test]
    fn streaming_and_offline_agree_on_ycap() {
        for (w, s, lb) in [
            (400usize, 15.0, None),
            (80, 15.0, None),
            (80, 15.0, Some(200)),
            (400, 45.0, None),
        ] {
            let mut rng = Rng::new(2024);
            let n = 50_000; // 100 ms, 125 crossings
            let (th, om) = sinusoid(n, 0.15, 625.0, 0.7);
            let (_, y) = readout(&profile(), &th, &om, SIGMA_N, &mut rng);
            let d0 = design(w, s, 0.0);
            let d = DogDesign::new(&DogConfig {
                look_behind: lb,
                ..DogConfig::new(w, s, floor_for(&d0, SIGMA_N))
            })
            .expect("design");
            let (_, sd) = stream(&d, &y);
            let off = d.detect_offline(&y, OfflineKernel::Effective);
            assert_eq!(sd.len(), off.len(), "w {w} σ {s}");
            for ((at, a), b) in sd.iter().zip(&off) {
                assert_eq!(*at, a.index + d.latency() as u64, "latency");
                assert_eq!(a.index, b.index);
                assert!((a.frac - b.frac).abs() < 1e-9, "{} vs {}", a.frac, b.frac);
                assert!((a.response - b.response).abs() < 1e-12);
            }
            // truth: every crossing whose NMS window is inside the record is found once
            let truth = true_crossings(&th, THETA_TH);
            let lo = (d.delay() + d.look_behind()) as f64;
            let hi = (n - 1 - d.delay() - d.look_ahead()) as f64;
            let inside: Vec<f64> = truth
                .iter()
                .copied()
                .filter(|&t| t > lo + 1.0 && t < hi - 1.0)
                .collect();
            let mut errs = Vec::new();
            for &t in &inside {
                let near: Vec<&(u64, Detection)> = sd
                    .iter()
                    .filter(|(_, x)| (x.time_index() - t).abs() < 100.0)
                    .collect();
                assert_eq!(
                    near.len(),
                    1,
                    "w {w} σ {s}: crossing at {t}: {} detections",
                    near.len()
                );
                errs.push(near[0].1.time_index() - t);
            }
            assert_eq!(sd.len(), inside.len(), "no detection away from a crossing");
            let mean = errs.iter().sum::<f64>() / errs.len() as f64;
            let sdv = (errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>()
                / (errs.len() - 1) as f64)
                .sqrt();
            // the nlfilter-equivalent
            // (its kernel is longer, 2·⌊(w−1)/2⌋ + 1 taps: compare where both are valid)
            let h = (d.sampled_kernel().len() / 2) as u64;
            let (lo_s, hi_s) = (
                h + d.look_behind() as u64,
                n as u64 - h - d.look_ahead() as u64,
            );
            let nl = d.detect_offline(&y, OfflineKernel::SampledGaussian);
            let common: Vec<&Detection> = sd
                .iter()
                .map(|(_, x)| x)
                .filter(|x| x.index >= lo_s && x.index < hi_s)
                .collect();
            let mut dmax: f64 = 0.0;
            let mut dsq = 0.0;
            assert_eq!(
                nl.len(),
                common.len(),
                "w {w} σ {s}: sampled-DOG offline count"
            );
            for (a, b) in nl.iter().zip(&common) {
                let dd = a.time_index() - b.time_index();
                dmax = dmax.max(dd.abs());
                dsq += dd * dd;
            }
            println!(
                "w {w} σ {s}: {} detections, timing error vs truth mean {mean:+.3} sd {sdv:.3} samples; box vs sampled-DOG kernel: rms {:.3}, max {dmax:.3} samples",
                sd.len(),
                (dsq / nl.len() as f64).sqrt()
            );
            // the kernel approximation moves a detection by less than the noise does
            assert!(
                (dsq / nl.len() as f64).sqrt() < sdv,
                "the two kernels disagree by more than the noise"
            );
        }
    }

    /// The free decay of the power-cut-off experiment (0.15 rad → 0.019 rad in 80 ms, σ_n): at
    /// w = 80, σ = 15 the default look-behind (40) answers some low-amplitude crossings twice
    /// (printed); a look-behind of a quarter period (200) gives one detection per crossing, as
    /// w = 400 does by default.
    #[test]
    fn look_behind_gives_one_detection_per_crossing_on_free_decay() {
        let n = 40_000;
        let (th, om) = decaying(n, 0.15, 624.6, 0.0066);
        let mut rng = Rng::new(99);
        let (_, y) = readout(&profile(), &th, &om, SIGMA_N, &mut rng);
        let truth = true_crossings(&th, THETA_TH);
        for (w, lb) in [(80usize, None), (80, Some(200)), (400, None)] {
            let d0 = design(w, 15.0, 0.0);
            let cfg = DogConfig {
                look_behind: lb,
                ..DogConfig::new(w, 15.0, floor_for(&d0, SIGMA_N))
            };
            let d = DogDesign::new(&cfg).expect("design");
            let det = d.detect_offline(&y, OfflineKernel::Effective);
            let (lo, hi) = (
                (d.delay() + d.look_behind()) as f64 + 1.0,
                (n - d.delay() - d.look_ahead()) as f64 - 2.0,
            );
            let inside: Vec<f64> = truth
                .iter()
                .copied()
                .filter(|&t| t > lo && t < hi)
                .collect();
            let mut per = vec![0usize; inside.len()];
            for x in &det {
                let (i, _) = inside
                    .iter()
                    .enumerate()
                    .map(|(i, t)| (i, (x.time_index() - t).abs()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .expect("crossings");
                per[i] += 1;
            }
            let doubles = per.iter().filter(|&&c| c > 1).count();
            let missed = per.iter().filter(|&&c| c == 0).count();
            println!("w {w} look_behind {}: {} detections for {} crossings ({doubles} answered more than once, {missed} missed)", d.look_behind(), det.len(), inside.len());
            if lb.is_some() || w == 400 {
                assert_eq!((doubles, missed), (0, 0), "w {w}");
            }
        }
    }

    /// NMS semantics on hand-made responses: floor (strict), first of equal maxima, look-behind
    /// and look-ahead, refractory time, window validity at both ends, parabola; the streaming
    /// deque gives the same as the scan.
    #[test]
    fn nms_rules() {
        let r = [
            0.0, 1.0, 3.0, 2.0, 0.0, 0.0, 5.0, 5.0, 1.0, 0.0, 2.0, 0.0, 0.0,
        ];
        let det = non_maximum_suppression(&r, 100, 1, 1, 0.5);
        let idx: Vec<u64> = det.iter().map(|d| d.index).collect();
        assert_eq!(idx, vec![102, 106, 110]); // 107 equals 106 (not first); 102 > neighbours
        assert!((det[0].frac - 0.5 * ((3.0 - 1.0) - (3.0 - 2.0)) / 3.0).abs() < 1e-15);
        assert_eq!(det[1].frac, 0.5); // tie on the right: the vertex lies half-way
        let idx = |d: Vec<Detection>| d.iter().map(|d| d.index).collect::<Vec<_>>();
        assert_eq!(idx(non_maximum_suppression(&r, 0, 1, 1, 2.0)), vec![2, 6]); // 2.0 is not > 2.0
        assert_eq!(idx(non_maximum_suppression(&r, 0, 4, 4, 0.5)), vec![6]); // 2 and 10 suppressed
        assert_eq!(idx(non_maximum_suppression(&r, 0, 4, 1, 0.5)), vec![6]); // 10: 5 is 4 back
                                                                             // refractory: the later, larger maximum 2 samples after a reported one is dropped
        let q = [0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 4.0, 0.0, 0.0, 0.0];
        assert_eq!(idx(non_maximum_suppression(&q, 0, 3, 1, 0.0)), vec![4]);
        assert_eq!(idx(non_maximum_suppression(&q, 0, 1, 1, 0.0)), vec![4, 6]);
        // a maximum within the window of either end is not reported (its window is incomplete)
        assert!(non_maximum_suppression(&[5.0, 1.0, 0.0], 0, 1, 1, 0.0).is_empty());
        assert!(non_maximum_suppression(&[0.0, 1.0, 5.0], 0, 1, 1, 0.0).is_empty());

        // the streaming deque against the scan on random responses with many ties: drive the
        // detector with a record whose response we know — use random data and compare with the
        // scan of its own responses.
        for look_behind in [None, Some(7), Some(90)] {
            let d = DogDesign::new(&DogConfig {
                look_behind,
                ..DogConfig::new(40, 2.0, 0.0)
            })
            .expect("design");
            let mut rng = Rng::new(3);
            let y: Vec<f64> = (0..20_000)
                .map(|_| (rng.gaussian(1.0) * 4.0).round())
                .collect();
            let (resp, sd) = stream(&d, &y);
            let start = 2 * d.delay();
            let r: Vec<f64> = resp[start..].iter().map(|v| v.expect("valid")).collect();
            let scan = non_maximum_suppression(
                &r,
                (start - d.delay()) as u64,
                d.look_behind(),
                d.look_ahead(),
                d.min_response(),
            );
            assert_eq!(sd.len(), scan.len(), "look_behind {look_behind:?}");
            for ((_, a), b) in sd.iter().zip(&scan) {
                assert_eq!(a, b);
            }
            assert!(sd.len() > 100, "{}", sd.len());
        }
    }

    /// NaN holds the previous value (same rule offline), ±∞ saturates; both are counted; a
    /// serialised detector continues exactly like the original; reset gives the initial state.
    #[test]
    fn missing_samples_state_and_reset() {
        let d = design(200, 8.0, 0.01);
        let mut rng = Rng::new(9);
        let (th, om) = sinusoid(6000, 0.15, 625.0, 0.0);
        let (_, mut y) = readout(&profile(), &th, &om, SIGMA_N, &mut rng);
        for k in (100..6000).step_by(97) {
            y[k] = f64::NAN;
        }
        y[3000] = f64::INFINITY;
        let (_, sd) = stream(&d, &y);
        let off = d.detect_offline(&y, OfflineKernel::Effective);
        assert_eq!(
            sd.iter().map(|(_, x)| x.index).collect::<Vec<_>>(),
            off.iter().map(|x| x.index).collect::<Vec<_>>()
        );
        let mut s = StreamingDog::new(d);
        for &v in &y[..3100] {
            s.push(v);
        }
        assert_eq!(s.missing(), (100..3100).step_by(97).count() as u64);
        assert_eq!(s.saturated(), 1);
        let bytes = bincode::serialize(&s).expect("serialize");
        let mut t: StreamingDog = bincode::deserialize(&bytes).expect("deserialize");
        t.check_restored(&StreamingDog::new(d)).expect("consistent");
        assert_eq!(s, t);
        for &v in &y[3100..] {
            assert_eq!(s.push(v), t.push(v));
            assert_eq!(s.response(), t.response());
        }
        let mut u = StreamingDog::new(d);
        s.reset();
        assert_eq!(s, u);
        for &v in &y {
            assert_eq!(s.push(v), u.push(v));
        }
    }

    /// A restored detector is checked against a new one of its design: real states (new, while
    /// the kernel fills, with wrapped rings and detections, with saturated and missing inputs)
    /// pass; each forged field is refused by name. A forged deque cannot make `push` run away.
    #[test]
    fn restored_detector_is_checked() {
        let d = design(200, 8.0, 0.01);
        let (th, om) = sinusoid(3000, 0.15, 625.0, 0.0);
        let (_, mut y) = readout(&profile(), &th, &om, SIGMA_N, &mut Rng::new(5));
        y[700] = f64::NAN;
        y[900] = -1e300;
        let fresh = StreamingDog::new(d);
        let mut s = fresh.clone();
        let mut dets = 0;
        for (k, &v) in y.iter().enumerate() {
            dets += s.push(v).is_some() as u64;
            if k < 240 || k % 97 == 0 {
                s.check_restored(&fresh).unwrap_or_else(|e| panic!("after {k} samples: {e}"));
            }
        }
        assert!(dets >= 5 && dets <= s.max_detections() && s.missing == 1 && s.saturated == 1);
        type Forge = (&'static str, fn(&mut StreamingDog));
        let cases: [Forge; 17] = [
            ("ring masks", |s| s.mask[1] = u64::MAX),
            ("dq_mask", |s| s.dq_mask = (1 << 40) - 1),
            ("resp length", |s| s.resp = vec![0.0; 3].into_boxed_slice()),
            ("design", |s| s.design.min_response = 0.5),
            ("n = 18446744073709551615", |s| s.n = u64::MAX),
            ("missing = ", |s| s.missing = s.n + 1),
            ("last_q", |s| s.last_q += 1),
            ("acc[2] = ", |s| s.acc[2] += 1),
            ("running sum of stage 1", |s| s.ring[s.base[1] + ((s.n - 16) & s.mask[1]) as usize] += 1),
            ("ring[3] = 170141183460469231731687303715884105727", |s| s.ring[3] = i128::MAX),
            ("resp[5] = NaN", |s| s.resp[5] = f64::NAN),
            ("last_response", |s| s.last_response = Some(1.0)),
            ("dq_head = 0", |s| s.dq_head = 0),
            ("dq_head", |s| s.dq_head = s.dq_tail + 1),
            ("dq[", |s| s.dq_val[(s.dq_head & s.dq_mask) as usize] *= 0.5),
            ("dq slot", |s| s.dq_idx[0] = u64::MAX - 5),
            ("last_det = 18446744073709551610", |s| s.last_det = Some(u64::MAX - 5)),
        ];
        for (what, forge) in cases {
            let mut f = s.clone();
            forge(&mut f);
            let e = f.check_restored(&fresh).expect_err(what);
            assert!(e.contains(what), "{what}: {e}");
        }
        let mut f = s.clone();
        f.dq_tail = 1 << 60;
        f.push(0.0); // bounded by the capacity: returns
    }

    /// Canny's prediction (Eq. 65) against Monte Carlo of the offline detector, 3000 trials per
    /// case, on the sinusoidal motion of Table 4.2 (625 Hz) with the crossing placed exactly on a
    /// sample and θ_th = 0 (a symmetric edge: no bias), in the high-SNR regime where Eq. 65 (a
    /// first-order result) applies: A = 0.15 rad at σ_n and 4·σ_n, A = 0.05 rad at σ_n; both
    /// kernels. The variance agrees within 12 % (the sampling error of an MC variance of 3000
    /// trials is 2.6 % rms); the mean is within 4 standard errors of 0. A low-SNR case where the
    /// first-order formula over-predicts is printed, not asserted.
    #[test]
    fn canny_variance_matches_monte_carlo() {
        let p = CombProfile::Gaussian {
            c0: 10e-12,
            theta0: 0.1,
            cb: 5e-12,
            theta_th: 0.0,
        };
        let d = design(200, 15.0, 0.0);
        let w0 = 2.0 * std::f64::consts::PI * 625.0;
        for (kernel_kind, sigma_n, amp, check) in [
            (OfflineKernel::Effective, SIGMA_N, 0.15, true),
            (OfflineKernel::SampledGaussian, SIGMA_N, 0.15, true),
            (OfflineKernel::Effective, 4.0 * SIGMA_N, 0.15, true),
            (OfflineKernel::Effective, SIGMA_N, 0.05, true),
            (OfflineKernel::Effective, SIGMA_N, 0.02, false),
        ] {
            let g = match kernel_kind {
                OfflineKernel::Effective => d.effective_kernel(),
                OfflineKernel::SampledGaussian => d.sampled_kernel(),
            };
            let (rt, rth) = canny_sinusoid_variance(sigma_n, &g, &p, R_S, V_BIAS, amp, 625.0, TS)
                .expect("prediction");
            let h = g.len() / 2;
            let n = 2 * h + d.look_behind() + d.look_ahead() + 41;
            let c0 = (h + d.look_behind() + 20) as f64; // the middle of the candidate range
            let clean: Vec<f64> = (0..n)
                .map(|k| {
                    let ph = w0 * TS * (k as f64 - c0);
                    crate::sensing::comb::comb_readout(
                        p.eval(amp * ph.sin()).1,
                        amp * w0 * ph.cos(),
                        R_S,
                        V_BIAS,
                    )
                })
                .collect();
            let mut rng = Rng::new(77);
            let trials = 3000;
            let mut errs = Vec::with_capacity(trials);
            for _ in 0..trials {
                let y: Vec<f64> = clean.iter().map(|&c| c + rng.gaussian(sigma_n)).collect();
                let det = detect_offline(
                    &y,
                    &g,
                    d.look_behind(),
                    d.look_ahead(),
                    f64::MIN,
                    d.quantum(),
                )
                .expect("detect");
                // the largest maximum; none if the peak left the candidate range (low SNR)
                if let Some(best) = det.iter().max_by(|a, b| a.response.total_cmp(&b.response)) {
                    errs.push(best.time_index() - c0);
                }
            }
            let misses = trials - errs.len();
            let trials = errs.len();
            let mean = errs.iter().sum::<f64>() / trials as f64;
            let var = errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (trials - 1) as f64;
            println!(
                "{kernel_kind:?} σ_n {sigma_n:.4} A {amp}: Canny R_t = {rt:.4} samples² (R_θ = {rth:.3e} rad²), Monte Carlo {var:.4} (mean {mean:+.4}; {misses} trials without a maximum in range)"
            );
            if check {
                assert_eq!(misses, 0);
                assert!((var / rt - 1.0).abs() < 0.12, "MC {var} vs Canny {rt}");
                assert!(
                    mean.abs() < 4.0 * (var / trials as f64).sqrt(),
                    "mean {mean}"
                );
            }
        }
        assert!(canny_sinusoid_variance(
            SIGMA_N,
            &d.effective_kernel(),
            &profile(),
            R_S,
            V_BIAS,
            0.001,
            625.0,
            TS
        )
        .is_err());
        assert!(canny_timing_variance(1.0, &[0.0, 0.0, 0.0], &[1.0, 1.0, 1.0]).is_err());
        assert!(canny_timing_variance(1.0, &[1.0, 0.0], &[1.0, 1.0]).is_err());
    }
}
