//! Seeded, serialisable noise sources.
//!
//! The generator is written out here (xoshiro256++ seeded through SplitMix64, Gaussian samples
//! by the polar Marsaglia method) rather than taken from a crate so that a seed gives the same
//! sequence on every platform and every future version of this product: every reported figure is
//! reproducible from its seed, and the generator state is part of an FMU's saved state.
//!
//! Two Gaussian samplers draw from the one generator: [`Rng::normal`] (polar method, ≈ 20 ns a
//! sample: a logarithm, a square root and a rejection branch taken 21 % of the time; the white
//! noise of every instrument and plant, replicated bit for bit by `memscosim.plants.Rng`) and
//! [`Rng::normal_ziggurat`] (Marsaglia–Tsang's ziggurat in Doornik's ZIGNOR form, 128 layers,
//! one 64-bit draw and a compare for 98.8 % of the samples, ≈ 4 ns: the 1/f banks, which draw
//! one sample per octave process per step, ≈ 100 per step for a four-channel sensor at 1.6 µs).
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

/// xoshiro256++ pseudo-random generator with a cached second Gaussian sample.
///
/// A generator read from bytes (an FMU state) is checked: the all-zero state is the one fixed
/// point of xoshiro (it would give 0 forever, and [`Rng::normal`]'s rejection loop would never
/// end), and a cached sample must be finite.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RngState")]
pub struct Rng {
    s: [u64; 4],
    spare: Option<f64>,
}

/// The serialized form of [`Rng`], before its checks.
#[derive(Deserialize)]
struct RngState {
    s: [u64; 4],
    spare: Option<f64>,
}

impl TryFrom<RngState> for Rng {
    type Error = String;
    fn try_from(r: RngState) -> Result<Self, String> {
        if r.s == [0; 4] {
            return Err("a random generator state is all zero (xoshiro's fixed point)".into());
        }
        if r.spare.is_some_and(|z| !z.is_finite()) {
            return Err(format!("a random generator holds a non-finite cached sample {:?}", r.spare));
        }
        Ok(Rng { s: r.s, spare: r.spare })
    }
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator whose whole sequence is fixed by `seed`.
    pub fn new(seed: u64) -> Self {
        let mut x = seed;
        let s = [splitmix64(&mut x), splitmix64(&mut x), splitmix64(&mut x), splitmix64(&mut x)];
        Rng { s, spare: None }
    }

    /// Next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal sample.
    #[inline]
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let m = (-2.0 * s.ln() / s).sqrt();
                self.spare = Some(v * m);
                return u * m;
            }
        }
    }

    /// Standard normal sample by the ziggurat of `z` ([`Ziggurat::get`]): exact (the rectangle
    /// test, the wedges by rejection against the density, the tail beyond r by Marsaglia's
    /// exponential rejection); the polar method's cached sample is neither used nor changed.
    #[inline]
    pub fn normal_ziggurat(&mut self, z: &Ziggurat) -> f64 {
        loop {
            let b = self.next_u64();
            let i = (b & 0x7F) as usize;
            // a signed uniform in (−1, 1) from the top 53 bits (independent of the layer's 7)
            let u = ((b >> 11) as f64 + 0.5) * (1.0 / (1u64 << 52) as f64) - 1.0;
            if u.abs() < z.ratio[i] {
                return u * z.x[i];
            }
            if let Some(v) = self.ziggurat_slow(z, i, u) {
                return v;
            }
        }
    }

    /// The ziggurat's wedges and tail (1.2 % of the samples): `None` rejects.
    #[cold]
    #[inline(never)]
    fn ziggurat_slow(&mut self, z: &Ziggurat, i: usize, u: f64) -> Option<f64> {
        if i == 0 {
            // the tail beyond r (Marsaglia 1964): x = −ln U1 / r accepted if −2 ln U2 ≥ x²
            loop {
                let x = -(1.0 - self.uniform()).ln() / ZIG_R;
                let y = -(1.0 - self.uniform()).ln();
                if 2.0 * y >= x * x {
                    return Some(if u < 0.0 { -(ZIG_R + x) } else { ZIG_R + x });
                }
            }
        }
        let x = u * z.x[i];
        let f0 = (-0.5 * (z.x[i] * z.x[i] - x * x)).exp();
        let f1 = (-0.5 * (z.x[i + 1] * z.x[i + 1] - x * x)).exp();
        (f1 + self.uniform() * (f0 - f1) < 1.0).then_some(x)
    }

    /// `sigma · N(0, 1)`; exactly 0 without drawing when `sigma == 0`, so a noiseless run
    /// consumes no random numbers.
    #[inline]
    pub fn gaussian(&mut self, sigma: f64) -> f64 {
        if sigma == 0.0 {
            0.0
        } else {
            sigma * self.normal()
        }
    }
}

/// The ziggurat's right edge r and the area v of each of its 128 layers (Marsaglia & Tsang 2000).
const ZIG_R: f64 = 3.442619855899;
const ZIG_V: f64 = 9.912_563_035_262_17e-3;

/// The layer table of [`Rng::normal_ziggurat`]: edges `x[i]` (x\[0\] = v/f(r) the base strip's
/// equivalent width, x\[1\] = r, …, x\[128\] = 0) and `ratio[i] = x[i+1]/x[i]`, with f(x) = exp(−x²/2).
#[derive(Debug)]
pub struct Ziggurat {
    x: [f64; 129],
    ratio: [f64; 128],
}

impl Ziggurat {
    /// The table, built at the first call (2 µs, no allocation) and shared.
    pub fn get() -> &'static Ziggurat {
        static TABLE: OnceLock<Ziggurat> = OnceLock::new();
        TABLE.get_or_init(Ziggurat::build)
    }

    fn build() -> Ziggurat {
        let f = |x: f64| (-0.5 * x * x).exp();
        let mut x = [0.0; 129];
        x[0] = ZIG_V / f(ZIG_R);
        x[1] = ZIG_R;
        for i in 2..128 {
            x[i] = (-2.0 * (ZIG_V / x[i - 1] + f(x[i - 1])).ln()).sqrt();
        }
        x[128] = 0.0;
        let mut ratio = [0.0; 128];
        for i in 0..128 {
            ratio[i] = x[i + 1] / x[i];
        }
        Ziggurat { x, ratio }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_sequence_other_seed_other_sequence() {
        let (mut a, mut b, mut c) = (Rng::new(7), Rng::new(7), Rng::new(8));
        let xa: Vec<f64> = (0..100).map(|_| a.normal()).collect();
        let xb: Vec<f64> = (0..100).map(|_| b.normal()).collect();
        let xc: Vec<f64> = (0..100).map(|_| c.normal()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    #[test]
    fn normal_moments() {
        // 200k samples: the standard error of the mean is 2.2e-3, of the variance 3.2e-3.
        let mut r = Rng::new(12345);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        assert!(mean.abs() < 0.012, "mean {mean}");
        assert!((var - 1.0).abs() < 0.016, "var {var}");
        assert!((kurt - 3.0).abs() < 0.06, "kurtosis {kurt}");
    }

    /// The standard normal CDF by Simpson's rule on the density from −12 (std has no erf;
    /// 4000 panels: error < 1e-12, far below the KS tolerance).
    fn normal_cdf(x: f64) -> f64 {
        let n = 4000;
        let (a, b) = (-12.0, x);
        let h = (b - a) / n as f64;
        let f = |t: f64| (-0.5 * t * t).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let mut s = f(a) + f(b);
        for k in 1..n {
            s += f(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    #[test]
    fn the_ziggurat_closes_and_its_layers_have_equal_area() {
        let z = Ziggurat::get();
        let f = |x: f64| (-0.5 * x * x).exp();
        // the recursion from r lands on the top: the last layer's edge x[127] with area v
        // reaches f = 1 at x = 0 (the constants' precision is 1e-12)
        let top = ZIG_V / z.x[127] + f(z.x[127]);
        assert!((top - 1.0).abs() < 1e-9, "top of the ziggurat {top}");
        for i in 1..127 {
            let area = z.x[i] * (f(z.x[i + 1]) - f(z.x[i]));
            assert!((area - ZIG_V).abs() < 1e-12, "layer {i} area {area}");
        }
        assert!(z.x.windows(2).all(|w| w[0] > w[1]) && z.x[128] == 0.0);
    }

    #[test]
    fn ziggurat_samples_are_standard_normal() {
        // 2M samples: moments, the Kolmogorov–Smirnov distance to Φ (critical value at 1e-4:
        // 1.95/√n ≈ 1.4e-3), and the tails that only the slow paths produce
        let mut r = Rng::new(2024);
        let z = Ziggurat::get();
        let n = 2_000_000;
        let mut xs: Vec<f64> = (0..n).map(|_| r.normal_ziggurat(z)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let skew = xs.iter().map(|x| (x - mean).powi(3)).sum::<f64>() / n as f64 / var.powf(1.5);
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        assert!(mean.abs() < 4e-3, "mean {mean}");
        assert!((var - 1.0).abs() < 5e-3, "var {var}");
        assert!(skew.abs() < 1e-2, "skewness {skew}");
        assert!((kurt - 3.0).abs() < 2e-2, "kurtosis {kurt}");
        let beyond = |t: f64| xs.iter().filter(|x| x.abs() > t).count() as f64 / n as f64;
        for (t, p) in [(ZIG_R, 5.761e-4), (4.0, 6.334e-5)] {
            let sd = (p / n as f64).sqrt();
            assert!((beyond(t) - p).abs() < 4.0 * sd, "P(|x| > {t}) = {} vs {p}", beyond(t));
        }
        xs.sort_by(f64::total_cmp);
        let mut d: f64 = 0.0;
        for (k, x) in xs.iter().enumerate().step_by(997) {
            let c = normal_cdf(*x);
            d = d.max((c - k as f64 / n as f64).abs()).max((c - (k + 1) as f64 / n as f64).abs());
        }
        assert!(d < 1.4e-3, "KS distance {d}");
    }

    #[test]
    fn the_ziggurat_leaves_the_polar_cache_alone() {
        let (mut a, mut b) = (Rng::new(5), Rng::new(5));
        let z = Ziggurat::get();
        a.normal();
        b.normal();
        let spare = a.spare;
        a.normal_ziggurat(z);
        assert_eq!(a.spare, spare);
        assert_ne!(a.s, b.s);
        let (mut c, mut d, mut e) = (Rng::new(9), Rng::new(9), Rng::new(10));
        let xc: Vec<f64> = (0..50).map(|_| c.normal_ziggurat(z)).collect();
        assert_eq!(xc, (0..50).map(|_| d.normal_ziggurat(z)).collect::<Vec<_>>());
        assert_ne!(xc, (0..50).map(|_| e.normal_ziggurat(z)).collect::<Vec<_>>());
    }

    #[test]
    fn a_generator_from_bytes_is_checked() {
        let mut r = Rng::new(3);
        r.normal();
        let b = bincode::serialize(&r).expect("encode");
        assert_eq!(bincode::deserialize::<Rng>(&b).expect("decode"), r);
        let zero = Rng { s: [0; 4], spare: None };
        let e = bincode::deserialize::<Rng>(&bincode::serialize(&zero).expect("encode")).expect_err("all zero");
        assert!(e.to_string().contains("all zero"), "{e}");
        let nan = Rng { s: [1, 2, 3, 4], spare: Some(f64::NAN) };
        assert!(bincode::deserialize::<Rng>(&bincode::serialize(&nan).expect("encode")).is_err());
    }

    #[test]
    fn uniform_range() {
        let mut r = Rng::new(1);
        for _ in 0..10_000 {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
        }
    }
}
