//! The on-stage MEMS gyroscope's error model (SPEC §4.4; dissertation Eq. 20, Table 3.1):
//!
//! `ω_I = S(T)·(I + X)·ω + b(T) + n`, then saturation at ±full scale and quantisation to the
//! LSB, sampled on the gyro's own clock (about 8 kHz, asynchronous to everything else) and held
//! between samples. `ω` is MuJoCo's `gyro` sensor at the IMU site (body rates in the IMU
//! frame), linearly interpolated between MuJoCo steps to the exact sample instant.
//! `S(T) = diag(sᵢ·(1 + α·(T − T_ref)))`, `b(T) = bᵢ + β·(T − T_ref)`, `X` the cross-axis
//! sensitivities (zero diagonal), `n` white Gaussian of `noise` [rad/s] per sample and axis.
use mems_core::noise::Rng;
use serde::{Deserialize, Serialize};

/// Temperature at which the scale factors and biases are given (the dissertation's room
/// temperature).
pub const T_REF_DEGC: f64 = 22.9;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GyroParams {
    /// Sample rate \[Hz\] and time of the first sample \[s\].
    pub rate: f64,
    pub phase: f64,
    /// Scale factors at T_ref.
    pub sf: [f64; 3],
    /// Relative scale-factor change per kelvin.
    pub sf_tc: f64,
    /// Cross-axis sensitivities: `cross[i][j]` is the output of axis i per unit rate about j.
    pub cross: [[f64; 3]; 3],
    /// Biases at T_ref [rad/s] and their change per kelvin [rad/s/K].
    pub bias: [f64; 3],
    pub bias_tc: f64,
    /// White noise per sample [rad/s].
    pub noise: f64,
    /// Saturation [rad/s] (0: none) and quantisation step [rad/s] (0: none).
    pub full_scale: f64,
    pub lsb: f64,
}

impl GyroParams {
    pub fn check(&self) -> Result<(), String> {
        if !(self.rate > 0.0 && self.rate.is_finite()) {
            return Err(format!("gyro_rate = {} Hz must be positive", self.rate));
        }
        if !(self.phase >= 0.0 && self.phase.is_finite()) {
            return Err(format!("gyro_phase = {} s must be non-negative", self.phase));
        }
        if self.noise < 0.0 || self.full_scale < 0.0 || self.lsb < 0.0 {
            return Err(format!(
                "gyro_noise = {}, gyro_full_scale = {}, gyro_lsb = {} must not be negative",
                self.noise, self.full_scale, self.lsb
            ));
        }
        Ok(())
    }

    /// The ideal reading of a true rate `w` at temperature `t` (no noise, saturation or LSB).
    #[allow(clippy::needless_range_loop)] // index form reads like the matrix equation
    pub fn ideal(&self, w: [f64; 3], t: f64) -> [f64; 3] {
        let dt = t - T_REF_DEGC;
        let mut out = [0.0; 3];
        for i in 0..3 {
            let mut x = w[i];
            for j in 0..3 {
                if j != i {
                    x += self.cross[i][j] * w[j];
                }
            }
            out[i] = self.sf[i] * (1.0 + self.sf_tc * dt) * x + self.bias[i] + self.bias_tc * dt;
        }
        out
    }

    fn finish(&self, x: f64) -> f64 {
        let mut y = x;
        if self.full_scale > 0.0 {
            y = y.clamp(-self.full_scale, self.full_scale);
        }
        if self.lsb > 0.0 {
            y = (y / self.lsb).round() * self.lsb;
        }
        y
    }
}

/// Sampling state: the next sample's index, the held output, the last true rate seen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gyro {
    pub p: GyroParams,
    next: u64,
    pub output: [f64; 3],
    prev_t: f64,
    prev_w: [f64; 3],
    /// The two observations before the previous one (oldest first) and how many of them are
    /// known (0 to 2): the interpolation between observations is cubic through four.
    older_t: [f64; 2],
    older_w: [[f64; 3]; 2],
    known: u8,
    rng: Rng,
    samples: u64,
}

impl Gyro {
    pub fn new(p: GyroParams, seed: u64, t0: f64, w0: [f64; 3]) -> Result<Self, String> {
        p.check()?;
        // first sample at or after t0
        let k = ((t0 - p.phase) * p.rate).ceil().max(0.0) as u64;
        Ok(Gyro {
            p,
            next: k,
            output: [0.0; 3],
            prev_t: t0,
            prev_w: w0,
            older_t: [t0; 2],
            older_w: [w0; 2],
            known: 0,
            rng: Rng::new(seed),
            samples: 0,
        })
    }

    /// Restarts the clock bookkeeping at time `t` with true rate `w`: the next sample is the
    /// first one at or after `t` (used at the first step, whatever the experiment's start).
    pub fn anchor(&mut self, t: f64, w: [f64; 3]) {
        self.next = ((t - self.p.phase) * self.p.rate).ceil().max(0.0) as u64;
        self.prev_t = t;
        self.prev_w = w;
        self.known = 0;
    }

    fn sample_time(&self, k: u64) -> f64 {
        self.p.phase + k as f64 / self.p.rate
    }

    /// A sampling state read back from untrusted bytes (an FMU state), against `fresh` (the
    /// same gyro as built from the parameters) at FMU time `t`: the same parameters; the last
    /// call's time is `t`; the next sample is the first one after it (so [`Gyro::observe`]
    /// takes exactly the samples of the next interval); no more samples counted than clock
    /// ticks; held output and last rate finite.
    pub fn check_restored(&self, fresh: &Gyro, t: f64) -> Result<(), String> {
        use mems_core::state_check::{all_finite, ensure, same, same_time};
        same("the gyro parameters", &self.p, &fresh.p)?;
        same_time("the gyro's last observation time", self.prev_t, t, 1.0 / self.p.rate)?;
        let next_t = self.sample_time(self.next);
        let period = 1.0 / self.p.rate;
        let tol = 1e-9 * t.abs().max(period);
        ensure(next_t > self.prev_t - tol && (self.next == 0 || next_t <= self.prev_t + period + tol), || {
            format!(
                "the gyro's next sample {} at {next_t:e} s is not the first after its last observation at {:e} s",
                self.next, self.prev_t
            )
        })?;
        ensure(self.samples <= self.next, || {
            format!("the gyro counts {} samples but its clock is at sample {}", self.samples, self.next)
        })?;
        all_finite("gyro output", &self.output)?;
        all_finite("gyro last rate", &self.prev_w)?;
        ensure(self.known <= 2, || format!("the gyro claims {} earlier observations, it keeps 2", self.known))?;
        let k = self.known as usize;
        for i in 2 - k..2 {
            all_finite("gyro earlier rate", &self.older_w[i])?;
            let later = if i == 1 { self.prev_t } else { self.older_t[1] };
            ensure(self.older_t[i].is_finite() && self.older_t[i] < later, || {
                format!("the gyro's earlier observation times {:?} do not precede {:e} s", self.older_t, self.prev_t)
            })?;
        }
        Ok(())
    }

    /// The true rate at `ts` in (previous t, t] from the observations: cubic (Lagrange) through
    /// the two earlier ones, the previous one and `(t, w)`; quadratic or linear while fewer are
    /// known (after the first steps). Linear interpolation between MuJoCo steps of 1.6 µs
    /// would lower a 1700 Hz rate's amplitude by (ωΔt)²/12 = 25 ppm — a scale-factor error of
    /// the truth itself; the cubic's error is of order (ωΔt)⁴/24, below 1e-8.
    fn interpolate(&self, ts: f64, t: f64, w: [f64; 3]) -> [f64; 3] {
        let span = t - self.prev_t;
        if !(span > 0.0) {
            return w;
        }
        let k = self.known as usize;
        let mut xs = [0.0; 4];
        let mut ys = [[0.0; 3]; 4];
        let mut n = 0;
        for i in 2 - k..2 {
            xs[n] = self.older_t[i];
            ys[n] = self.older_w[i];
            n += 1;
        }
        xs[n] = self.prev_t;
        ys[n] = self.prev_w;
        xs[n + 1] = t;
        ys[n + 1] = w;
        n += 2;
        let mut out = [0.0; 3];
        for j in 0..n {
            let mut l = 1.0;
            for m in 0..n {
                if m != j {
                    l *= (ts - xs[m]) / (xs[j] - xs[m]);
                }
            }
            for (o, y) in out.iter_mut().zip(ys[j]) {
                *o += l * y;
            }
        }
        out
    }

    /// The true rate is `w` at time `t` (≥ the previous call's time): take every sample in
    /// (previous t, t], interpolating the true rate in between (\[`Gyro::interpolate`\]). At most
    /// as many as the clock has in that interval (plus one for rounding), whatever the state.
    pub fn observe(&mut self, t: f64, w: [f64; 3], temperature: f64) {
        let most = ((t - self.prev_t) * self.p.rate).ceil().clamp(0.0, 1e15) as u64 + 1;
        for _ in 0..most {
            let ts = self.sample_time(self.next);
            if ts > t {
                break;
            }
            let wi = self.interpolate(ts.max(self.prev_t), t, w);
            let ideal = self.p.ideal(wi, temperature);
            for (o, x) in self.output.iter_mut().zip(ideal) {
                let n = self.rng.gaussian(self.p.noise);
                *o = self.p.finish(x + n);
            }
            self.next += 1;
            self.samples += 1;
        }
        if t > self.prev_t {
            self.older_t = [self.older_t[1], self.prev_t];
            self.older_w = [self.older_w[1], self.prev_w];
            self.known = (self.known + 1).min(2);
        }
        self.prev_t = t;
        self.prev_w = w;
    }

    /// Samples taken so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> GyroParams {
        GyroParams {
            rate: 8000.0,
            phase: 10e-6,
            sf: [1.0, 1.0, 1.0],
            sf_tc: -4.2414e-3,
            cross: [[0.0; 3]; 3],
            bias: [0.0; 3],
            bias_tc: 0.0,
            noise: 0.0,
            full_scale: 0.0,
            lsb: 0.0,
        }
    }

    #[test]
    fn samples_at_the_clock_and_interpolates() {
        let mut g = Gyro::new(params(), 1, 0.0, [0.0; 3]).expect("valid");
        // a ramp w(t) = 1000 t seen at 1 µs steps: each sample equals the ramp at its instant
        let mut t = 0.0;
        for k in 1..=1000 {
            t = k as f64 * 1e-6;
            g.observe(t, [1000.0 * t, 0.0, 0.0], T_REF_DEGC);
        }
        assert_eq!(g.samples(), 8); // 10 µs + k·125 µs ≤ 1 ms
        let last = 10e-6 + 7.0 / 8000.0;
        assert!((g.output[0] - 1000.0 * last).abs() < 1e-12, "{} vs {}", g.output[0], 1000.0 * last);
        assert!(t > last);
    }

    #[test]
    fn temperature_scale_factor_matches_the_dissertation() {
        // 22.9 -> 35.7 degC: SF 1.00000 -> 0.94571 (Table 3.6 by LDV)
        let p = params();
        let y = p.ideal([1.0, 0.0, 0.0], 35.7);
        assert!((y[0] - 0.94571).abs() < 2e-6, "{}", y[0]);
    }

    #[test]
    fn saturation_and_quantisation() {
        let mut p = params();
        p.full_scale = 2.0;
        p.lsb = 0.5;
        assert_eq!(p.finish(3.3), 2.0);
        assert_eq!(p.finish(0.74), 0.5);
        assert_eq!(p.finish(-0.76), -1.0);
    }
}
