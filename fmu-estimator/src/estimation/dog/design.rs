//! The validated DOG detector: what the user asks for ([`DogConfig`]) and the cascade of box
//! filters chosen for it ([`DogDesign`]: box lengths, lag, delay D, NMS look-behind and
//! look-ahead, latency; the module doc of [`super`] and of [`super::streaming`] say why).
#![allow(non_snake_case)]

use serde::{Deserialize, Serialize};

use super::offline::{detect_offline, sampled_dog_kernel, OfflineKernel};
use super::{Detection, DEFAULT_QUANTUM, MAX_BOXES, MAX_WIDTH, MIN_SIGMA};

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
        DogConfig { width, sigma, min_response, max_boxes: MAX_BOXES, quantum: DEFAULT_QUANTUM, look_behind: None }
    }
}

/// The validated detector: box lengths, delay, NMS look-behind and look-ahead, latency. All sizes
/// in samples.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DogDesign {
    pub(super) width: usize,
    pub(super) sigma: f64,
    pub(super) sigma_eff: f64,
    pub(super) min_response: f64,
    /// box lengths (≥ 2; the first `n_boxes` entries are used)
    pub(super) boxes: [usize; MAX_BOXES],
    pub(super) n_boxes: usize,
    /// 1 or 2
    pub(super) lag: usize,
    pub(super) delay: usize,
    pub(super) ahead: usize,
    pub(super) behind: usize,
    pub(super) latency: usize,
    pub(super) quantum: f64,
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
    Plan { boxes, n, lag, delay: (spread + lag) / 2, variance }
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
            return Err(format!("dog_width = {w} samples must be in 4..={MAX_WIDTH}"));
        }
        if !(cfg.sigma >= MIN_SIGMA && cfg.sigma.is_finite()) {
            return Err(format!("dog_sigma = {} samples must be finite and >= {MIN_SIGMA}", cfg.sigma));
        }
        if !cfg.min_response.is_finite() {
            return Err(format!("dog_min_response = {} must be finite", cfg.min_response));
        }
        if !(2..=MAX_BOXES).contains(&cfg.max_boxes) {
            return Err(format!("max_boxes = {} must be in 2..={MAX_BOXES}", cfg.max_boxes));
        }
        if !(cfg.quantum > 0.0 && cfg.quantum.is_finite()) {
            return Err(format!("quantum = {:e} must be positive and finite", cfg.quantum));
        }
        let latency = w / 2;
        let behind = cfg.look_behind.unwrap_or(latency);
        if !(1..=MAX_WIDTH).contains(&behind) {
            return Err(format!("look_behind = {behind} samples must be in 1..={MAX_WIDTH}"));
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
    /// Per sample (the response's scale): the product in integers, converted once — the same
    /// value as the product of the factors in f64, which is exact while it stays below 2⁵³
    /// (ΠLᵢ ≤ 2⁴⁴ for every design); beyond, that product as before.
    #[inline]
    pub(super) fn divisor(&self) -> f64 {
        let exact = self.boxes().iter().try_fold(1u64, |p, &l| p.checked_mul(l as u64));
        match exact.and_then(|p| p.checked_mul(self.lag as u64)) {
            Some(p) if p < 1 << 53 => p as f64,
            _ => self.boxes().iter().map(|&l| l as f64).product::<f64>() * self.lag as f64,
        }
    }

    /// The integer taps of the causal kernel, k\[j\], j = 0 … 2D (`R[n − D] ∝ Σ k[j]·q[n − j]`).
    pub(super) fn kernel_int(&self) -> Vec<i128> {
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
        self.kernel_int().into_iter().map(|k| k as f64 / d).collect()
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
        detect_offline(y, &g, self.behind, self.ahead, self.min_response, self.quantum).unwrap_or_default()
    }
}
