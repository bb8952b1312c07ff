//! Streaming form of the DOG detector, O(1) per sample ([`StreamingDog`]).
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
//! value beyond ±2⁶²·Δ saturates (counted). [`detect_offline`](super::detect_offline) applies the same rule.
#![allow(non_snake_case)]

use serde::{Deserialize, Serialize};

use super::design::DogDesign;
use super::offline::parabolic;
use super::{Detection, CLIP, MAX_BOXES, MAX_SAMPLES};

fn pow2_at_least(n: usize) -> usize {
    n.next_power_of_two().max(2)
}

/// One input sample's effect on the detector, computed and not yet applied
/// ([`StreamingDog::stage`], [`StreamingDog::commit`]): the hybrid filter's sample is
/// transactional, so the detector's part of it is applied only once the filter's has succeeded.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Staged {
    /// the sample's index (the detector's `samples()` when it was staged)
    n: u64,
    /// the quantised input (a NaN's held value)
    q: i64,
    nan: bool,
    /// the running sums after the sample
    acc: [i128; MAX_BOXES],
    /// the response, once the kernel has filled
    r: Option<f64>,
    /// where the response enters the deque (its tail after the pops) and the deque's head
    /// after the window has moved
    dq_tail: u64,
    dq_head: u64,
    detection: Option<Detection>,
}

impl Staged {
    /// The detection this sample completes, if any (its crossing at sample `n − latency`).
    pub(crate) fn detection(&self) -> Option<Detection> {
        self.detection
    }
}

/// The causal detector (module doc). State of fixed size, allocated once in [`StreamingDog::new`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StreamingDog {
    pub(super) design: DogDesign,
    /// samples pushed so far (the index of the next input)
    pub(super) n: u64,
    /// running sums of the boxes
    pub(super) acc: [i128; MAX_BOXES],
    /// one ring per box (its input history) and one for the difference, concatenated
    pub(super) ring: Box<[i128]>,
    /// start and mask of each ring (index `MAX_BOXES` is the difference's)
    pub(super) base: [usize; MAX_BOXES + 1],
    pub(super) mask: [u64; MAX_BOXES + 1],
    /// recent responses (for the parabola), indexed by input sample
    pub(super) resp: Box<[f64]>,
    pub(super) resp_mask: u64,
    /// monotonic deque of (input sample, response) over the NMS window, as a ring
    pub(super) dq_idx: Box<[u64]>,
    pub(super) dq_val: Box<[f64]>,
    pub(super) dq_mask: u64,
    pub(super) dq_head: u64,
    pub(super) dq_tail: u64,
    /// previous quantised input (held for a NaN)
    pub(super) last_q: i64,
    /// input sample at which the last detection's maximum was seen (refractory time)
    pub(super) last_det: Option<u64>,
    /// the latest valid response
    pub(super) last_response: Option<f64>,
    pub(super) missing: u64,
    pub(super) saturated: u64,
}

/// `x as f64` (round to nearest, ties to even) without the compiler's software i128 conversion
/// (`__floattidf`, a library call taken whenever the last stage's difference leaves i64, i.e.
/// |y_cap| beyond a few volts at the default quantum): for |x| < 2¹⁰⁶ (every value the cascade
/// holds, module docs) x = h·2⁵³ + l with 0 ≤ l < 2⁵³ and |h| < 2⁵³, both terms are exact in
/// f64, and their sum is rounded once — to the f64 nearest x, the same as `as f64`. Outside
/// that range, `as f64` itself. Bit for bit `as f64` (tested on the boundaries and at random).
#[inline(always)]
pub(super) fn i128_to_f64(x: i128) -> f64 {
    if let Ok(v) = i64::try_from(x) {
        return v as f64;
    }
    const LIM: i128 = 1 << 106;
    if x > -LIM && x < LIM {
        let h = x >> 53;
        let l = x - (h << 53);
        (h as i64 as f64) * 9007199254740992.0 + (l as i64 as f64)
    } else {
        x as f64
    }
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

    /// Becomes a copy of `src` (a detector of the same design) without allocating.
    pub fn copy_from(&mut self, src: &StreamingDog) {
        self.design = src.design;
        self.n = src.n;
        self.acc = src.acc;
        self.ring.copy_from_slice(&src.ring);
        self.base = src.base;
        self.mask = src.mask;
        self.resp.copy_from_slice(&src.resp);
        self.resp_mask = src.resp_mask;
        self.dq_idx.copy_from_slice(&src.dq_idx);
        self.dq_val.copy_from_slice(&src.dq_val);
        self.dq_mask = src.dq_mask;
        self.dq_head = src.dq_head;
        self.dq_tail = src.dq_tail;
        self.last_q = src.last_q;
        self.last_det = src.last_det;
        self.last_response = src.last_response;
        self.missing = src.missing;
        self.saturated = src.saturated;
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
        i128_to_f64(ri) * (self.design.quantum / self.design.divisor())
    }

    /// The stages of the cascade as (first ring slot, ring size, length of the running sum):
    /// one per box, then the final difference (its ring of 4, the lag).
    fn stages(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        let d = &self.design;
        (0..d.n_boxes).map(|s| (self.base[s], (self.mask[s] + 1) as usize, d.boxes[s])).chain(std::iter::once((
            self.base[MAX_BOXES],
            4,
            d.lag,
        )))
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
                ensure(x == newest, || {
                    format!(
                        "ring[{}] = {x}, the newest input of stage {s}, is not {from} = {newest}",
                        b + ((n - 1) & m) as usize
                    )
                })?;
            }
            if s < d.n_boxes {
                let sum: i128 = (1..=len as u64).map(|i| ring[(n.wrapping_sub(i) & m) as usize]).sum();
                ensure(self.acc[s] == sum, || {
                    format!("acc[{s}] = {} is not the sum of its last {len} ring entries ({sum})", self.acc[s])
                })?;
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
        ensure(self.last_response == want, || {
            format!("last_response = {:?} is not the response of the difference ring ({want:?})", self.last_response)
        })?;
        let rm = self.resp_mask;
        let written = n.saturating_sub(d2); // responses stored so far
        for (i, &r) in self.resp.iter().enumerate() {
            let slot_written = written > rm || ((i as u64).wrapping_sub(d2) & rm) < written;
            ensure(r.is_finite() && r.abs() <= rmax && (slot_written || r == 0.0), || {
                format!(
                    "resp[{i}] = {r:e} is not a response after {n} samples (finite, |r| <= {rmax:e}, 0 if unwritten)"
                )
            })?;
        }
        for j in (n.saturating_sub(2)..n).filter(|&j| j >= d2) {
            let (r, w) = (self.resp[(j & rm) as usize], r_at(j));
            ensure(r == w, || {
                format!("resp[{}] = {r:e} is not the response of the difference ring at sample {j} ({w:e})", j & rm)
            })?;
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
            let pushed = j >= d2
                && j < n
                && v.is_finite()
                && v.abs() <= rmax
                && (n - 1 - j > rm || self.resp[(j & rm) as usize] == v);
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
            ensure(j == n - 1 && Some(v) == self.last_response, || {
                format!("the deque ends at (sample {j}, {v:e}), not at the newest response")
            })?;
        }
        if let Some(c) = self.last_det {
            ensure(c >= d2 + b && n.checked_sub(a).is_some_and(|m| c < m), || {
                format!(
                    "last_det = {c} is outside the samples that can hold a detection ({}..={})",
                    d2 + b,
                    n.saturating_sub(1 + a)
                )
            })?;
        }
        Ok(())
    }

    /// The quantised value of an input that is not NaN: the integer nearest to y/Δ, saturated
    /// at ±2⁶².
    #[inline]
    pub fn quantised(&self, y: f64) -> i64 {
        let x = y / self.design.quantum;
        // nearest integer (ties to even): adding 1.5·2⁵² rounds exactly for |x| < 2⁵¹ and avoids
        // a libm call; beyond, `round` (and from 2⁵² on x is an integer already)
        let x = if x.abs() < 2251799813685248.0 { (x + 6755399441055744.0) - 6755399441055744.0 } else { x.round() };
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
    #[inline(always)]
    pub fn push(&mut self, y: f64) -> Option<Detection> {
        let s = self.stage(y);
        self.commit(&s);
        s.detection
    }

    /// What [`push`](Self::push) of `y` would do, computed without changing the detector;
    /// [`commit`](Self::commit) applies it. The work of a push but its writes.
    #[inline(always)]
    pub(crate) fn stage(&self, y: f64) -> Staged {
        match self.design.n_boxes {
            4 => self.stage_n::<4>(y),
            3 => self.stage_n::<3>(y),
            2 => self.stage_n::<2>(y),
            _ => self.stage_n::<0>(y),
        }
    }

    /// [`stage`](Self::stage) for a cascade of `B` boxes (the loops unrolled; 0: as many as the
    /// design says, at most [`MAX_BOXES`]).
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // four parallel arrays by stage
    fn stage_n<const B: usize>(&self, y: f64) -> Staged {
        let d = &self.design;
        let n = self.n;
        let nan = y.is_nan();
        let q = if nan { self.last_q } else { self.quantised(y) };
        // the boxes' new sums, each read from its own (a copy of the whole array read values
        // the previous commit had just stored in other widths: the store forwarding failed on
        // the cascade's chain from one sample to the next); the entries past the boxes are not
        // committed
        let mut acc = [0i128; MAX_BOXES];
        let mut v = q as i128;
        for s in 0..if B > 0 { B } else { d.n_boxes.min(MAX_BOXES) } {
            let len = d.boxes[s] as u64;
            let (b, mk) = (self.base[s], self.mask[s]);
            // the input that leaves the box (its slot is not the one the sample will take:
            // the ring is longer than the box)
            let old = self.ring[b + (n.wrapping_sub(len) & mk) as usize];
            acc[s] = self.acc[s] + (v - old);
            v = acc[s];
        }
        let old = self.ring[self.base[MAX_BOXES] + (n.wrapping_sub(d.lag as u64) & 3) as usize];
        let r = self.scale(v - old);
        let (mut h, mut t) = (self.dq_head, self.dq_tail);
        let mut staged = Staged { n, q, nan, acc, r: None, dq_tail: t, dq_head: h, detection: None };
        let d2 = 2 * d.delay as u64;
        if n < d2 {
            return staged; // the kernel reaches before the first sample: not valid
        }
        staged.r = Some(r);
        // monotonic deque: values non-increasing from the head (earliest maximum first). It never
        // holds more than a + b + 1 entries; should a corrupted state say otherwise it is emptied,
        // so that both loops below are bounded by its capacity (a restored state is checked, see
        // `check_restored`: this is defence in depth). The new entry (n, r) goes to position t
        // after the pops; the positions h..t then name distinct slots, none of them t's.
        let m = self.dq_mask;
        if t.wrapping_sub(h) > m {
            h = t;
        }
        while t > h && self.dq_val[((t - 1) & m) as usize] < r {
            t -= 1;
        }
        let (a, b) = (d.ahead as u64, d.behind as u64);
        // window [c − b, c + a] of the candidate c = n − a: the head moves past the entries that
        // left it (n − idx > a + b; it stops at the new entry whatever the stored indices)
        while h < t && n.saturating_sub(self.dq_idx[(h & m) as usize]) > a + b {
            h += 1;
        }
        (staged.dq_tail, staged.dq_head) = (t, h);
        if n < d2 + a + b {
            return staged; // the window is not all valid yet
        }
        let c = n - a;
        let (hi, hv) = if h < t { (self.dq_idx[(h & m) as usize], self.dq_val[(h & m) as usize]) } else { (n, r) };
        if hi == c && hv > d.min_response && self.last_det.is_none_or(|l| c.saturating_sub(l) > b) {
            // the responses around c (c + 1 ≤ n; the ring holds a + 2 > n − (c − 1) of them)
            let at = |j: u64| if j == n { r } else { self.resp[(j & self.resp_mask) as usize] };
            let frac = parabolic(at(c - 1), at(c), at(c + 1));
            staged.detection = Some(Detection { index: c - d.delay as u64, frac, response: hv });
        }
        staged
    }

    /// Applies what [`stage`](Self::stage) computed, to the detector it was staged on (the same
    /// sample count; a stale one is ignored). The detector is then bit for
    /// bit what [`push`](Self::push) makes it.
    #[inline(always)]
    pub(crate) fn commit(&mut self, s: &Staged) {
        match self.design.n_boxes {
            4 => self.commit_n::<4>(s),
            3 => self.commit_n::<3>(s),
            2 => self.commit_n::<2>(s),
            _ => self.commit_n::<0>(s),
        }
    }

    /// [`commit`](Self::commit) for a cascade of `B` boxes (as [`stage_n`](Self::stage_n)).
    #[inline(always)]
    fn commit_n<const B: usize>(&mut self, s: &Staged) {
        let n = self.n;
        if s.n != n {
            return;
        }
        self.n += 1;
        if s.nan {
            self.missing += 1;
        } else {
            // (below 2⁶² in magnitude the largest f64 is 2⁶² − 512: ±2⁶² only by saturation)
            self.saturated += (s.q.abs() == CLIP) as u64;
            self.last_q = s.q;
        }
        let d = &self.design;
        let mut v = s.q as i128;
        for st in 0..if B > 0 { B } else { d.n_boxes.min(MAX_BOXES) } {
            let (b, mk) = (self.base[st], self.mask[st]);
            self.ring[b + (n & mk) as usize] = v;
            self.acc[st] = s.acc[st];
            v = s.acc[st];
        }
        self.ring[self.base[MAX_BOXES] + (n & 3) as usize] = v;
        let Some(r) = s.r else {
            return;
        };
        self.last_response = Some(r);
        self.resp[(n & self.resp_mask) as usize] = r;
        let slot = (s.dq_tail & self.dq_mask) as usize;
        self.dq_idx[slot] = n;
        self.dq_val[slot] = r;
        self.dq_tail = s.dq_tail + 1;
        self.dq_head = s.dq_head;
        if s.detection.is_some() {
            self.last_det = Some(n - d.ahead as u64);
        }
    }
}
