//! 1/f ("flicker") noise above a white floor, with a corner frequency: the sensing circuits'
//! output noise.
//!
//! # What it generates
//! With white noise of standard deviation σ per sample at the communication step h (one-sided
//! PSD `S_w = 2·σ²·h` up to the Nyquist rate `f_N = 1/(2h)`), the 1/f part [`Flicker::sample`]
//! returns has the one-sided PSD `S_w·f_c/f`, so that white + 1/f is `S_w·(1 + f_c/f)`: the
//! 1/f part equals the white floor at the corner `f_c`.
//!
//! # Method
//! A bank of first-order Gauss–Markov (Ornstein–Uhlenbeck) processes, one per octave: pole j at
//! `f_j = f_N·2^(−j)`, j = 1 … J with `f_J ≥` [`F_LOW`] = 0.01 Hz (the low cut-off: below it
//! the spectrum is flat; 0.01 Hz is a 100 s record, longer than any co-simulation here), at most
//! [`MAX_POLES`]. A Lorentzian `A_j/(1 + (f/f_j)²)` with `A_j = c/f_j` on an octave grid sums to
//! `c·π/(2·ln 2)/f`; so every process gets the same variance `v = S_w·f_c·ln 2` and is
//! advanced by its exact discretisation `x ← a_j·x + √(v·(1 − a_j²))·N(0,1)`,
//! `a_j = exp(−2π·f_j·h)`. The processes are drawn from their stationary distribution N(0, v)
//! when the bank is built (at the first step), so the record is stationary from its start.
//! The output is their sum: one Gaussian per process per step (the ziggurat sampler,
//! [`Rng::normal_ziggurat`]: ≈ 4 ns a sample against the polar method's ≈ 20), no allocation.
//!
//! # Accuracy (the sampled spectrum, computed in closed form from the AR(1) spectra)
//! Relative to `S_w·f_c/f`: within −0.6 % … +0 % from `8·F_LOW` to `f_N/100`, within −20 % … +0 %
//! up to `f_N` (the top octave, where the bank ends: a pole closer to `f_N` aliases more than it
//! adds). Below `F_LOW` the 1/f part flattens. The error of the total `S_w·(1 + f_c/f)` is that
//! times `(f_c/f)/(1 + f_c/f)`: for a corner well below `f_N` it is below 2 % everywhere.
//!
//! # Timing
//! The bank is built for the communication step of the first call to [`Flicker::sample`] (its
//! poles are placed relative to that step's Nyquist rate). Every later step must have the same
//! length (relative tolerance 1e-9): another is refused with an error naming both step sizes
//! ([`Flicker::check_step`]), before anything changes. An instance that is off (`f_c = 0` or
//! σ = 0) accepts any step and draws no random numbers.
use serde::{Deserialize, Serialize};

use crate::noise::{Rng, Ziggurat};

/// Low cut-off of the 1/f part \[Hz\]: the lowest pole is at or above it.
pub const F_LOW: f64 = 0.01;
/// Most processes a bank holds (a step of 1 ps would need 46).
pub const MAX_POLES: usize = 64;

/// The 1/f part of a sensor's output noise (see the module documentation).
///
/// State: the step `h` the bank was built for (0 before the first step) and the processes'
/// values. The coefficients follow from `h` and are rebuilt, not stored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Flicker {
    corner: f64,
    sigma: f64,
    h: f64,
    x: Vec<f64>,
    #[serde(skip)]
    a: Vec<f64>,
    #[serde(skip)]
    b: Vec<f64>,
}

/// Number of octave poles for a step h: `f_N·2^(−J) ≥ F_LOW` (0 for a step longer than
/// `1/(4·F_LOW)` = 25 s).
pub fn poles(h: f64) -> usize {
    let n = (0.5 / h / F_LOW).log2().floor();
    if n.is_finite() && n >= 1.0 {
        (n as usize).min(MAX_POLES)
    } else {
        0
    }
}

impl Flicker {
    /// The 1/f part for white noise of `sigma` per sample and corner `corner` \[Hz\]; off (always
    /// 0) when either is 0.
    pub fn new(corner: f64, sigma: f64) -> Result<Self, String> {
        if !(corner.is_finite() && corner >= 0.0) {
            return Err(format!("noise_corner = {corner:?} Hz must be finite and not negative"));
        }
        if !(sigma.is_finite() && sigma >= 0.0) {
            return Err(format!("noise_sigma = {sigma:?} V must be finite and not negative"));
        }
        let cap = if corner > 0.0 && sigma > 0.0 { MAX_POLES } else { 0 };
        Ok(Flicker {
            corner,
            sigma,
            h: 0.0,
            x: Vec::with_capacity(cap),
            a: Vec::with_capacity(cap),
            b: Vec::with_capacity(cap),
        })
    }

    /// Whether it adds anything.
    pub fn is_on(&self) -> bool {
        self.corner > 0.0 && self.sigma > 0.0
    }

    /// The step the bank was built for \[s\] (0 before the first step or when off).
    pub fn step_size(&self) -> f64 {
        self.h
    }

    /// The variance of each process for the step h: `S_w·f_c·ln 2`, `S_w = 2σ²h`.
    fn variance(&self, h: f64) -> f64 {
        2.0 * self.sigma * self.sigma * h * self.corner * std::f64::consts::LN_2
    }

    /// `Err` (naming the step sizes) unless a step of `h` can be taken: off, or the step the
    /// bank was built for, or (before the first step) a step short enough for one pole.
    pub fn check_step(&self, h: f64) -> Result<(), String> {
        if !self.is_on() {
            return Ok(());
        }
        if self.h == 0.0 {
            return if poles(h) >= 1 {
                Ok(())
            } else {
                Err(format!(
                    "communication step {h:?} s is too long for the 1/f noise (noise_corner = {:?} Hz): its Nyquist rate must be at least twice the low cut-off {F_LOW} Hz",
                    self.corner
                ))
            };
        }
        if (h - self.h).abs() <= 1e-9 * self.h {
            Ok(())
        } else {
            Err(format!(
                "communication step {h:?} s differs from the first step {:?} s: the 1/f noise (noise_corner = {:?} Hz) is built for a fixed step",
                self.h, self.corner
            ))
        }
    }

    /// The coefficients for the step `self.h`.
    fn rebuild(&mut self) {
        let (n, v) = (poles(self.h), self.variance(self.h));
        self.a.clear();
        self.b.clear();
        for j in 1..=n {
            let f = 0.5 / self.h * (-(j as f64)).exp2();
            let x = 2.0 * std::f64::consts::PI * f * self.h;
            self.a.push((-x).exp());
            self.b.push((v * -(-2.0 * x).exp_m1()).sqrt());
        }
    }

    /// The 1/f sample at the end of a step of `h` (0 without drawing when off). The first call
    /// builds the bank for `h` and draws it from its stationary distribution. An `Err` (see
    /// [`Flicker::check_step`]) changes nothing.
    pub fn sample(&mut self, h: f64, rng: &mut Rng) -> Result<f64, String> {
        if !self.is_on() {
            return Ok(0.0);
        }
        self.check_step(h)?;
        if self.h == 0.0 {
            self.h = h;
            self.rebuild();
            let s = self.variance(h).sqrt();
            self.x.clear();
            for _ in 0..self.a.len() {
                self.x.push(s * rng.normal());
            }
        }
        let (mut sum, z) = (0.0, Ziggurat::get());
        for ((x, a), b) in self.x.iter_mut().zip(&self.a).zip(&self.b) {
            *x = a * *x + b * rng.normal_ziggurat(z);
            sum += *x;
        }
        Ok(sum)
    }

    /// Accepts a bank read back from untrusted bytes against `fresh` (one built from the same
    /// parameters): the same corner and σ, a step 0 (not started) or one short enough, as many
    /// finite process values as the step gives; then rebuilds the coefficients.
    pub fn check_restored(&mut self, fresh: &Flicker) -> Result<(), String> {
        crate::state_check::same_bits(
            "the 1/f noise's corner and sigma",
            &(self.corner, self.sigma),
            &(fresh.corner, fresh.sigma),
        )?;
        let h = self.h;
        crate::state_check::ensure(h == 0.0 || (h.is_finite() && h > 0.0 && poles(h) >= 1 && self.is_on()), || {
            format!("the 1/f noise's step {h:?} s is not one it can be built for")
        })?;
        let n = if h == 0.0 { 0 } else { poles(h) };
        crate::state_check::ensure(self.x.len() == n, || {
            format!("the 1/f noise holds {} processes, its step {h:?} s gives {n}", self.x.len())
        })?;
        crate::state_check::all_finite("the 1/f noise's processes", &self.x)?;
        // the capacity a step needs, so that the next steps allocate nothing
        if self.is_on() {
            self.x.reserve(MAX_POLES.saturating_sub(self.x.len()));
        }
        self.a = Vec::with_capacity(fresh.a.capacity());
        self.b = Vec::with_capacity(fresh.b.capacity());
        if h > 0.0 {
            self.rebuild();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In-place radix-2 FFT (re, im), length a power of two.
    fn fft(re: &mut [f64], im: &mut [f64]) {
        let n = re.len();
        let mut j = 0;
        for i in 1..n {
            let mut bit = n >> 1;
            while j & bit != 0 {
                j ^= bit;
                bit >>= 1;
            }
            j |= bit;
            if i < j {
                re.swap(i, j);
                im.swap(i, j);
            }
        }
        let mut len = 2;
        while len <= n {
            let ang = -2.0 * std::f64::consts::PI / len as f64;
            for start in (0..n).step_by(len) {
                for k in 0..len / 2 {
                    let (c, s) = ((ang * k as f64).cos(), (ang * k as f64).sin());
                    let (i, l) = (start + k, start + k + len / 2);
                    let (tr, ti) = (re[l] * c - im[l] * s, re[l] * s + im[l] * c);
                    re[l] = re[i] - tr;
                    im[l] = im[i] - ti;
                    re[i] += tr;
                    im[i] += ti;
                }
            }
            len <<= 1;
        }
    }

    /// Welch one-sided PSD (Hann window, no overlap) of `x` sampled at step h: (f, S).
    fn welch(x: &[f64], h: f64, seg: usize) -> (Vec<f64>, Vec<f64>) {
        let w: Vec<f64> =
            (0..seg).map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / seg as f64).cos()).collect();
        let u = w.iter().map(|w| w * w).sum::<f64>();
        let mut s = vec![0.0; seg / 2 + 1];
        let n_seg = x.len() / seg;
        for k in 0..n_seg {
            let mut re: Vec<f64> = (0..seg).map(|i| x[k * seg + i] * w[i]).collect();
            let mut im = vec![0.0; seg];
            fft(&mut re, &mut im);
            for (i, si) in s.iter_mut().enumerate() {
                let scale = if i == 0 || i == seg / 2 { 1.0 } else { 2.0 };
                *si += scale * h * (re[i] * re[i] + im[i] * im[i]) / u / n_seg as f64;
            }
        }
        ((0..=seg / 2).map(|i| i as f64 / (seg as f64 * h)).collect(), s)
    }

    /// Least-squares slope of log10 S against log10 f over [lo, hi].
    fn slope(f: &[f64], s: &[f64], lo: f64, hi: f64) -> f64 {
        let pts: Vec<(f64, f64)> =
            f.iter().zip(s).filter(|(f, _)| **f >= lo && **f <= hi).map(|(f, s)| (f.log10(), s.log10())).collect();
        let n = pts.len() as f64;
        let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
        pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>()
    }

    const H: f64 = 1e-4; // f_N = 5 kHz: 18 poles down to 0.019 Hz
    const FC: f64 = 200.0;
    const SIGMA: f64 = 0.5;

    /// White (σ per sample) plus the 1/f part, as a circuit FMU adds them.
    fn record(n: usize, seed: u64) -> Vec<f64> {
        let mut fl = Flicker::new(FC, SIGMA).expect("params");
        let (mut white, mut pink) = (Rng::new(seed), Rng::new(seed ^ 0xF11C));
        (0..n).map(|_| white.gaussian(SIGMA) + fl.sample(H, &mut pink).expect("step")).collect()
    }

    #[test]
    fn psd_is_white_times_one_plus_corner_over_f() {
        let x = record(1 << 21, 7);
        let (f, s) = welch(&x, H, 1 << 15); // 0.31 Hz resolution, 64 segments
        let s_w = 2.0 * SIGMA * SIGMA * H;
        // below the corner the slope of S_w·(1 + f_c/f) is −(f_c/f)/(1 + f_c/f): −0.96 … −0.996
        let low = slope(&f, &s, FC / 250.0, FC / 25.0);
        assert!((low + 1.0).abs() <= 0.1, "slope below the corner {low}");
        // above it: flat (the 1/f part is 1/20 … 1/500 of the floor)
        let high = slope(&f, &s, 20.0 * FC, 0.5 / H);
        assert!(high.abs() <= 0.05, "slope above the corner {high}");
        // the white floor itself
        let floor: Vec<f64> = f
            .iter()
            .zip(&s)
            .filter(|(f, _)| **f > 10.0 * FC && **f < 0.4 / H)
            .map(|(f, s)| s / (1.0 + FC / f))
            .collect();
        let mean = floor.iter().sum::<f64>() / floor.len() as f64;
        assert!((mean / s_w - 1.0).abs() < 0.03, "floor {mean:e} vs S_w {s_w:e}");
        // the corner: S = A + A·f_c/f, a straight line in 1/f, fitted over f_c/10 … 10·f_c
        let pts: Vec<(f64, f64)> = f
            .iter()
            .zip(&s)
            .filter(|(f, _)| **f >= FC / 10.0 && **f <= 10.0 * FC)
            .map(|(f, s)| (1.0 / f, *s))
            .collect();
        let n = pts.len() as f64;
        let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
        let b = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        let a = my - b * mx;
        let corner = b / a;
        assert!((corner / FC - 1.0).abs() <= 0.2, "corner {corner} Hz vs {FC} Hz");
        assert!((a / s_w - 1.0).abs() <= 0.05, "fitted floor {a:e} vs {s_w:e}");
    }

    #[test]
    fn the_bank_is_an_octave_grid_from_nyquist_down_to_the_low_cut_off() {
        assert_eq!(poles(1e-4), 18); // 5 kHz / 2^18 = 0.019 Hz >= 0.01 Hz > 5 kHz / 2^19
        assert_eq!(poles(1e-7), 28);
        assert_eq!(poles(30.0), 0);
        assert_eq!(poles(f64::NAN), 0);
        assert_eq!(poles(1e-30), MAX_POLES);
    }

    #[test]
    fn same_seed_same_record_and_off_draws_nothing() {
        assert_eq!(record(1000, 3), record(1000, 3));
        assert_ne!(record(1000, 3), record(1000, 4));
        let (mut off, mut r) = (Flicker::new(0.0, 1.0).expect("params"), Rng::new(1));
        assert_eq!(off.sample(1.0, &mut r), Ok(0.0));
        assert_eq!(off.sample(2.0, &mut r), Ok(0.0), "off: any step");
        assert_eq!(r, Rng::new(1), "off draws no random numbers");
        assert_eq!(Flicker::new(5.0, 0.0).expect("params").sample(1e-3, &mut r), Ok(0.0));
        assert!(Flicker::new(-1.0, 1.0).expect_err("negative").contains("noise_corner = -1"));
        assert!(Flicker::new(f64::NAN, 1.0).is_err());
    }

    #[test]
    fn a_changed_step_is_refused_naming_both_and_changes_nothing() {
        let (mut fl, mut r) = (Flicker::new(100.0, 1.0).expect("params"), Rng::new(1));
        fl.sample(1e-5, &mut r).expect("first");
        let (before, rb) = (fl.clone(), r.clone());
        let e = fl.sample(2e-5, &mut r).expect_err("other step");
        assert!(e.contains("2e-5") && e.contains("1e-5"), "{e}");
        assert_eq!((fl, r), (before, rb));
        let e = Flicker::new(1.0, 1.0).expect("params").check_step(100.0).expect_err("too long");
        assert!(e.contains("100.0"), "{e}");
    }

    #[test]
    fn state_round_trip_continues_the_record_and_forged_states_are_refused() {
        let fresh = Flicker::new(FC, SIGMA).expect("params");
        let (mut fl, mut r) = (fresh.clone(), Rng::new(5));
        for _ in 0..100 {
            fl.sample(H, &mut r).expect("step");
        }
        let bytes = bincode::serialize(&(&fl, &r)).expect("encode");
        let (mut back, mut r2): (Flicker, Rng) = bincode::deserialize(&bytes).expect("decode");
        back.check_restored(&fresh).expect("accepted");
        assert_eq!(back, fl);
        for _ in 0..100 {
            assert_eq!(back.sample(H, &mut r2), fl.sample(H, &mut r));
        }
        let refuse = |f: &dyn Fn(&mut Flicker)| {
            let mut g = fl.clone();
            f(&mut g);
            let mut g: Flicker = bincode::deserialize(&bincode::serialize(&g).expect("encode")).expect("decode");
            g.check_restored(&fresh).expect_err("forged")
        };
        assert!(refuse(&|g| g.x[3] = f64::NAN).contains("not finite"));
        assert!(refuse(&|g| {
            g.x.pop();
        })
        .contains("17 processes"));
        assert!(refuse(&|g| g.h = -1.0).contains("step"));
        assert!(refuse(&|g| g.h = 1e-3).contains("processes"));
        assert!(refuse(&|g| g.corner = 1.0).contains("corner"));
        // an unstarted bank is accepted as it is
        let mut unstarted: Flicker =
            bincode::deserialize(&bincode::serialize(&fresh).expect("encode")).expect("decode");
        unstarted.check_restored(&fresh).expect("unstarted");
    }

    #[test]
    fn the_process_variance_is_what_the_bank_gives() {
        // Var(sum) = J·v once stationary, and from the first sample on (stationary start)
        let n = 200_000;
        let (mut fl, mut r) = (Flicker::new(10.0, 1.0).expect("params"), Rng::new(11));
        let h = 1.0; // 5 poles: 0.25 … 0.016 Hz, correlation times up to 10 s = 10 samples
        let xs: Vec<f64> = (0..n).map(|_| fl.sample(h, &mut r).expect("step")).collect();
        let want = poles(h) as f64 * 2.0 * h * 10.0 * std::f64::consts::LN_2;
        let var = xs.iter().map(|x| x * x).sum::<f64>() / n as f64;
        assert!((var / want - 1.0).abs() < 0.05, "variance {var} vs {want}");
        let first: Vec<f64> = (0..2000u64)
            .map(|s| Flicker::new(10.0, 1.0).expect("p").sample(h, &mut Rng::new(s)).expect("step"))
            .collect();
        let v0 = first.iter().map(|x| x * x).sum::<f64>() / 2000.0;
        assert!((v0 / want - 1.0).abs() < 0.1, "first-sample variance {v0} vs {want}");
    }
}
