//! The drive amplifier between a voltage command and a device's electrodes: a first-order
//! low-pass of bandwidth `f_b` (time constant `τ = 1/(2π·f_b)`) with white output noise.
//!
//! # Model
//! Over a communication step `[t, t + h]` the command is the first-order hold
//! `u(s) = u0 + du·s`, `0 ≤ s ≤ h`. The output `x` obeys `τ·ẋ = u − x`, solved exactly:
//!
//! `x(s) = u0 + du·(s − τ) + (x0 − u0 + du·τ)·e^(−s/τ)`,
//!
//! so a plant that evaluates the drive at its own substeps sees the exact lagged voltage, and a
//! power cut (`u` dropping to 0) decays with τ instead of jumping: the transient that a drive
//! feedthrough turns into a spike on the sensing output. The rate at the end of a step,
//! `ẋ(h) = (u(h) − x(h))/τ`, is what the sensing circuit's feedthrough sees.
//!
//! The noise is white at the amplifier's input, `amp_noise` [V/√Hz] referred to the output: one
//! Gaussian sample per communication step of h, standard deviation `amp_noise·√(1/(2h))` (the
//! density over the step's Nyquist band), held over the step and added to the command, so the
//! lag filters it as it filters the command: the electrodes see `amp_noise·√(π·f_b/2)` rms for
//! steps well below τ, whatever the step. It has its own generator.
//!
//! Off (`f_b = 0`: an ideal amplifier) the output is the command plus the held noise,
//! `x(s) = u0 + n + du·s`; without noise, the command bit for bit.
use serde::{Deserialize, Serialize};

use crate::noise::Rng;

/// A drive amplifier (see the module documentation). State: the output at the start of the
/// current step and the last step's noise sample; the rest are parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Amplifier {
    bandwidth: f64,
    density: f64,
    /// the lag's output at the end of the last step (the start of the next)
    x0: f64,
    /// the input noise sample of the last step (0 before the first)
    n: f64,
    rng: Rng,
}

/// One step of the amplifier: the closed-form output over `[0, h]`.
#[derive(Clone, Copy, Debug)]
pub struct Segment {
    /// the command at the start plus the step's noise sample
    u0: f64,
    du: f64,
    tau: f64,
    /// `x0 − u0 + du·τ` (0 when ideal)
    c: f64,
    n: f64,
}

impl Segment {
    /// The electrode voltage `s` after the step's start.
    #[inline]
    pub fn at(&self, s: f64) -> f64 {
        if self.tau == 0.0 {
            self.u0 + self.du * s
        } else {
            self.u0 + self.du * (s - self.tau) + self.c * (-s / self.tau).exp()
        }
    }

    /// The rate of the electrode voltage at `s` [V/s].
    #[inline]
    pub fn rate(&self, s: f64) -> f64 {
        if self.tau == 0.0 {
            self.du
        } else {
            self.du - self.c / self.tau * (-s / self.tau).exp()
        }
    }
}

impl Amplifier {
    /// An amplifier of bandwidth `bandwidth` \[Hz\] (0: ideal) and output-referred input noise
    /// `density` [V/√Hz], seeded by `seed`, its output settled at `v0`. Messages name the
    /// parameters.
    pub fn new(bandwidth: f64, density: f64, seed: u64, v0: f64) -> Result<Self, String> {
        if !(bandwidth.is_finite() && bandwidth >= 0.0) {
            return Err(format!("amp_bandwidth = {bandwidth:?} Hz must be finite and not negative (0: ideal)"));
        }
        if !(density.is_finite() && density >= 0.0) {
            return Err(format!("amp_noise = {density:?} V/sqrt(Hz) must be finite and not negative"));
        }
        if !v0.is_finite() {
            return Err(format!("the drive voltage {v0:?} V is not finite"));
        }
        Ok(Amplifier { bandwidth, density, x0: v0, n: 0.0, rng: Rng::new(seed) })
    }

    /// τ \[s\] (0 when ideal).
    pub fn tau(&self) -> f64 {
        if self.bandwidth > 0.0 {
            1.0 / (2.0 * std::f64::consts::PI * self.bandwidth)
        } else {
            0.0
        }
    }

    /// Begins a step of `h` from the command `u0 + du·s`: draws the step's noise sample. Work on a
    /// copy and keep it with [`Amplifier::finish`] when the step succeeds (a refused step then
    /// changes nothing).
    pub fn begin(&mut self, u0: f64, du: f64, h: f64) -> Segment {
        let sigma = if self.density > 0.0 { self.density * (0.5 / h).sqrt() } else { 0.0 };
        let n = self.rng.gaussian(sigma);
        let tau = self.tau();
        let u = u0 + n;
        let c = if tau == 0.0 { 0.0 } else { self.x0 - u + du * tau };
        Segment { u0: u, du, tau, c, n }
    }

    /// Ends a step of length `h` taken with `seg`.
    pub fn finish(&mut self, seg: &Segment, h: f64) {
        self.x0 = seg.at(h);
        self.n = seg.n;
    }

    /// The electrode voltage now, for a command `u` now.
    pub fn voltage(&self, u: f64) -> f64 {
        if self.bandwidth > 0.0 {
            self.x0
        } else {
            u + self.n
        }
    }

    /// The rate of the electrode voltage now for a command `u` now with rate `du` (the last
    /// step's noise sample held).
    pub fn rate(&self, u: f64, du: f64) -> f64 {
        let tau = self.tau();
        if tau == 0.0 {
            du
        } else {
            (u + self.n - self.x0) / tau
        }
    }

    /// Accepts an amplifier read back from untrusted bytes against `fresh` (built from the same
    /// parameters): the same parameters, a finite output, and no noise sample without noise.
    pub fn check_restored(&self, fresh: &Amplifier) -> Result<(), String> {
        crate::state_check::same_bits("amp_bandwidth", &self.bandwidth, &fresh.bandwidth)?;
        crate::state_check::same_bits("amp_noise", &self.density, &fresh.density)?;
        crate::state_check::finite("the amplifier's output", self.x0)?;
        crate::state_check::finite("the amplifier's noise sample", self.n)?;
        crate::state_check::ensure(self.density > 0.0 || self.n == 0.0, || {
            format!("the amplifier holds a noise sample {:e} V without noise", self.n)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_is_the_command_bit_for_bit() {
        let mut a = Amplifier::new(0.0, 0.0, 1, 3.0).expect("amp");
        let seg = a.begin(3.0, 250.0, 2e-6);
        for s in [0.0, 1e-7, 2e-6] {
            assert_eq!(seg.at(s).to_bits(), (3.0 + 250.0 * s).to_bits());
            assert_eq!(seg.rate(s), 250.0);
        }
        a.finish(&seg, 2e-6);
        assert_eq!(a.voltage(7.0), 7.0);
        assert_eq!(a.rate(7.0, 5.0), 5.0);
    }

    #[test]
    fn the_lag_is_the_exact_solution_of_its_ode() {
        // settled at 10 V, then a ramp command from 0: compare with a fine RK4 of tau x' = u - x
        let mut a = Amplifier::new(1e5, 0.0, 1, 10.0).expect("amp");
        let tau = a.tau();
        let (u0, du, h) = (0.0, 2e6, 5e-6);
        let seg = a.begin(u0, du, h);
        let n = 20_000;
        let dt = h / n as f64;
        let f = |s: f64, x: f64| (u0 + du * s - x) / tau;
        let mut x = 10.0;
        for k in 0..n {
            let s = k as f64 * dt;
            let k1 = f(s, x);
            let k2 = f(s + dt / 2.0, x + dt / 2.0 * k1);
            let k3 = f(s + dt / 2.0, x + dt / 2.0 * k2);
            let k4 = f(s + dt, x + dt * k3);
            x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        assert!((seg.at(h) - x).abs() < 1e-9, "{} vs {x}", seg.at(h));
        assert!((seg.rate(h) - f(h, x)).abs() < 1e-6 * f(h, x).abs().max(1.0));
        assert_eq!(seg.at(0.0), 10.0);
        a.finish(&seg, h);
        // the rate now, for the command as it stands at the end of the step, is the segment's
        assert!((a.rate(u0 + du * h, du) - seg.rate(h)).abs() < 1e-6 * seg.rate(h).abs());
    }

    #[test]
    fn a_cut_decays_with_tau_and_steps_compose() {
        // one step of 4 tau equals four steps of tau
        let mut one = Amplifier::new(2e5, 0.0, 1, 60.0).expect("amp");
        let mut four = one.clone();
        let tau = one.tau();
        let seg = one.begin(0.0, 0.0, 4.0 * tau);
        assert!((seg.at(tau) - 60.0 * (-1f64).exp()).abs() < 1e-12);
        assert!((seg.rate(0.0) + 60.0 / tau).abs() < 1e-6 * 60.0 / tau);
        one.finish(&seg, 4.0 * tau);
        for _ in 0..4 {
            let s = four.begin(0.0, 0.0, tau);
            four.finish(&s, tau);
        }
        assert!((one.voltage(0.0) - four.voltage(0.0)).abs() < 1e-12);
        assert!((one.voltage(0.0) - 60.0 * (-4f64).exp()).abs() < 1e-12);
    }

    fn rms_of_output(bandwidth: f64, density: f64, h: f64, n: usize) -> f64 {
        let mut a = Amplifier::new(bandwidth, density, 7, 0.0).expect("amp");
        let mut sum = 0.0;
        for k in 0..n {
            let s = a.begin(0.0, 0.0, h);
            a.finish(&s, h);
            if k > 1000 {
                sum += a.voltage(0.0).powi(2);
            }
        }
        (sum / (n - 1001) as f64).sqrt()
    }

    #[test]
    fn noise_is_a_density_the_lag_band_limits() {
        // ideal: the density over the step's Nyquist band, sigma = d sqrt(1/(2h))
        let (d, h) = (1e-6, 1e-7);
        let ideal = rms_of_output(0.0, d, h, 40_000);
        assert!((ideal / (d * (0.5 / h).sqrt()) - 1.0).abs() < 0.03, "{ideal}");
        // behind a 1 MHz lag: d sqrt(pi f_b / 2), for steps of 0.1 and 0.02 us alike (within the
        // ZOH's and the estimate's few per cent)
        let want = d * (std::f64::consts::PI * 1e6 / 2.0).sqrt();
        for h in [1e-7, 2e-8] {
            let got = rms_of_output(1e6, d, h, 200_000);
            assert!((got / want - 1.0).abs() < 0.06, "h {h}: {got} vs {want}");
        }
        // seeded
        assert_eq!(rms_of_output(1e6, d, 1e-7, 5000), rms_of_output(1e6, d, 1e-7, 5000));
    }

    #[test]
    fn bad_parameters_and_forged_states_are_named() {
        assert!(Amplifier::new(-1.0, 0.0, 1, 0.0).expect_err("bw").contains("amp_bandwidth"));
        assert!(Amplifier::new(1e5, f64::NAN, 1, 0.0).expect_err("noise").contains("amp_noise"));
        let fresh = Amplifier::new(1e5, 0.0, 1, 0.0).expect("amp");
        let mut f = fresh.clone();
        f.x0 = f64::INFINITY;
        assert!(f.check_restored(&fresh).expect_err("x0").contains("output"));
        let mut f = fresh.clone();
        f.n = 0.5;
        assert!(f.check_restored(&fresh).expect_err("n").contains("without noise"));
        let mut f = fresh.clone();
        f.bandwidth = 2e5;
        assert!(f.check_restored(&fresh).expect_err("bw").contains("amp_bandwidth"));
    }
}
