//! Seeded, serialisable noise sources.
//!
//! The generator is written out here (xoshiro256++ seeded through SplitMix64, Gaussian samples
//! by the polar Marsaglia method) rather than taken from a crate so that a seed gives the same
//! sequence on every platform and every future version of this product: every reported figure is
//! reproducible from its seed, and the generator state is part of an FMU's saved state.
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
