//! Discrete Butterworth low-pass and high-pass filters designed from a cut-off frequency and an
//! order, realised as cascaded second-order sections (SOS) in transposed direct form II.
//! Used by the AMDM chain of case C (dissertation §5.3.3, Fig. 5.2, Eq. 99 and 103; SPEC §6.2),
//! where the high-pass keeps the carrier band and the low-pass recovers the envelope.
//!
//! # Family: Butterworth, and why
//!
//! The AMDM output is an *amplitude*: y_cap = a_cir·C_s(θ) + b_cir (Eq. 104). Whatever the
//! filters do to the amplitude of the carrier sidebands f_c ± f_dr and of the envelope line at
//! f_dr ends up in a_cir. The Butterworth response is maximally flat (the first 2n − 1
//! derivatives of |H(jΩ)|² vanish at Ω = 0, resp. Ω → ∞ for the high-pass), so a sideband or an
//! envelope component well inside the passband passes at unit gain with no ripple and the
//! lumped gain does not depend on where exactly the drive frequency sits.
//! - Chebyshev type I buys a steeper transition with passband ripple: a drive sweep of
//!   31.1–31.15 kHz (SPEC §6.1) would then move a_cir up and down with the ripple, and the
//!   group delay peaks sharply near the band edge.
//! - Bessel has the flattest group delay (least envelope distortion of a non-sinusoidal C_s(t))
//!   but a very slow roll-off: the low-pass that sits just above f_dr could not reject the
//!   2·f_dr term of Eq. 102, nor the high-pass the drive band, at a reasonable order.
//!
//! Butterworth is the usual compromise between the two, and its poles are known in closed form.
//!
//! # Design
//!
//! Analog prototype of order n, cut-off 1 rad/s (poles on the unit circle):
//!
//! ```text
//! H_LP(s) = Π_{k=1}^{⌊n/2⌋} 1/(s² + 2·sin((2k−1)π/(2n))·s + 1) · [1/(s + 1)]_{n odd}
//! H_HP(s) = H_LP(1/s)                                  (low-pass → high-pass, s → 1/s)
//! ```
//!
//! Bilinear transform with pre-warping, so that the digital cut-off is exactly `fc`:
//!
//! ```text
//! s = (1/W)·(1 − z⁻¹)/(1 + z⁻¹),    W = tan(π·fc/fs)
//! ```
//!
//! which gives, with a = 2·sin((2k−1)π/(2n)) and D = 1 + a·W + W²,
//!
//! ```text
//! LP biquad:  b = W²·[1, 2, 1]/D,   HP biquad: b = [1, −2, 1]/D,
//!             a1 = 2·(W² − 1)/D,    a2 = (1 − a·W + W²)/D
//! LP 1st ord: b = W·[1, 1]/(1 + W), HP 1st ord: b = [1, −1]/(1 + W),   a1 = (W − 1)/(1 + W)
//! ```
//!
//! All coefficients are formed from W (never from 1/W), so a cut-off of fc/fs = 1e-3 (20 kHz at
//! 20 MHz) loses nothing to large intermediate numbers. Sections are ordered from the lowest
//! to the highest Q. Each section runs in transposed direct form II:
//!
//! ```text
//! y = b0·x + s1,   s1 ← b1·x − a1·y + s2,   s2 ← b2·x − a2·y
//! ```
//!
//! # Frequency response and group delay
//!
//! [`Sos::response`] evaluates H(e^{jω}) = Π B_i(e^{jω})/A_i(e^{jω}), ω = 2π·f/fs. Since the
//! bilinear transform maps the analog response exactly, H(e^{jω}) = H_a(jΩ) with
//! Ω = tan(ω/2)/W, every section's phase stays in (−π, π] (LP biquad (−π, 0], HP biquad
//! [0, π), first-order sections a quarter of that), so the sum of the per-section principal
//! phases is the continuous (unwrapped) phase of the cascade on 0 < f < fs/2.
//!
//! [`Sos::group_delay`] is analytic: for a polynomial P(z) = Σ p_k z^{−k} the group delay is
//! τ_P = Re[Σ k·p_k·e^{−jωk} / Σ p_k·e^{−jωk}] samples; the numerator (1 ± z⁻¹)^m of each section
//! contributes exactly m/2 samples at every frequency, so τ = Σ_i (m_i/2 − τ_{A_i}) / fs.
//!
//! Pure math: no allocation, fixed-size arrays (at most [`MAX_SECTIONS`] sections).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Highest supported filter order.
pub const MAX_ORDER: usize = 8;

/// Highest number of sections: ⌈MAX_ORDER/2⌉ (order 7: three biquads and one first-order).
pub const MAX_SECTIONS: usize = 4;

/// What a [`Sos`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum FilterKind {
    /// Pass-through (H = 1); see [`Sos::identity`].
    Identity,
    /// Butterworth low-pass.
    Lowpass,
    /// Butterworth high-pass.
    Highpass,
}

/// A cascade of at most [`MAX_SECTIONS`] second-order (or first-order) sections with their
/// state. Coefficients per section are `[b0, b1, b2, a1, a2]` (a0 = 1); a first-order section
/// has b2 = a2 = 0. Part of an FMU's saved state (serde).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sos {
    kind: FilterKind,
    order: usize,
    fc: f64,
    fs: f64,
    n_sections: usize,
    /// Order of each section's numerator (1 or 2): the section's zeros sit at z = −1 (LP) or
    /// z = +1 (HP), and contribute exactly m/2 samples of group delay.
    sec_order: [u8; MAX_SECTIONS],
    coef: [[f64; 5]; MAX_SECTIONS],
    state: [[f64; 2]; MAX_SECTIONS],
}

/// Checks the design arguments shared by both designs.
fn check_design(order: usize, fc: f64, fs: f64) -> Result<(), String> {
    if order == 0 || order > MAX_ORDER {
        return Err(format!("Butterworth filter order must be 1..={MAX_ORDER}, got {order}"));
    }
    if !fs.is_finite() || fs <= 0.0 {
        return Err(format!("sampling rate fs must be finite and positive, got {fs}"));
    }
    if !fc.is_finite() || fc <= 0.0 {
        return Err(format!("cut-off fc must be finite and positive, got {fc}"));
    }
    if fc >= 0.5 * fs {
        return Err(format!("cut-off fc = {fc} Hz must lie below the Nyquist frequency fs/2 = {} Hz", 0.5 * fs));
    }
    Ok(())
}

impl Sos {
    /// The pass-through filter (no sections): `process(x) = x`, H = 1, zero delay.
    pub fn identity() -> Sos {
        Sos {
            kind: FilterKind::Identity,
            order: 0,
            fc: 0.0,
            fs: 0.0,
            n_sections: 0,
            sec_order: [0; MAX_SECTIONS],
            coef: [[0.0; 5]; MAX_SECTIONS],
            state: [[0.0; 2]; MAX_SECTIONS],
        }
    }

    fn design(kind: FilterKind, order: usize, fc: f64, fs: f64) -> Result<Sos, String> {
        check_design(order, fc, fs)?;
        let w = (PI * fc / fs).tan();
        let w2 = w * w;
        let mut sos = Sos::identity();
        sos.kind = kind;
        sos.order = order;
        sos.fc = fc;
        sos.fs = fs;
        let mut i = 0;
        if order % 2 == 1 {
            // 1/(s + 1) and s/(s + 1): the real pole, lowest Q, first.
            let d = 1.0 + w;
            let a1 = (w - 1.0) / d;
            sos.coef[i] = match kind {
                FilterKind::Lowpass => [w / d, w / d, 0.0, a1, 0.0],
                _ => [1.0 / d, -1.0 / d, 0.0, a1, 0.0],
            };
            sos.sec_order[i] = 1;
            i += 1;
        }
        // Pole pairs k = ⌊n/2⌋ … 1: damping a = 2·sin((2k−1)π/(2n)) decreases, Q rises.
        for k in (1..=order / 2).rev() {
            let a = 2.0 * ((2 * k - 1) as f64 * PI / (2 * order) as f64).sin();
            let d = 1.0 + a * w + w2;
            let a1 = 2.0 * (w2 - 1.0) / d;
            let a2 = (1.0 - a * w + w2) / d;
            sos.coef[i] = match kind {
                FilterKind::Lowpass => [w2 / d, 2.0 * w2 / d, w2 / d, a1, a2],
                _ => [1.0 / d, -2.0 / d, 1.0 / d, a1, a2],
            };
            sos.sec_order[i] = 2;
            i += 1;
        }
        sos.n_sections = i;
        Ok(sos)
    }

    /// Butterworth low-pass of order 1..=8 with −3.01 dB cut-off `fc` at sampling rate `fs`
    /// (bilinear transform, pre-warped). Errors for order 0 or > 8, fc ≤ 0, fc ≥ fs/2.
    pub fn butterworth_lowpass(order: usize, fc: f64, fs: f64) -> Result<Sos, String> {
        Sos::design(FilterKind::Lowpass, order, fc, fs)
    }

    /// Butterworth high-pass of order 1..=8 with −3.01 dB cut-off `fc` at sampling rate `fs`
    /// (bilinear transform, pre-warped). Errors for order 0 or > 8, fc ≤ 0, fc ≥ fs/2.
    pub fn butterworth_highpass(order: usize, fc: f64, fs: f64) -> Result<Sos, String> {
        Sos::design(FilterKind::Highpass, order, fc, fs)
    }

    /// Filters one sample (transposed direct form II, section by section). No allocation.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        let mut v = x;
        for (c, s) in self.coef.iter().zip(self.state.iter_mut()).take(self.n_sections) {
            let y = c[0] * v + s[0];
            s[0] = c[1] * v - c[3] * y + s[1];
            s[1] = c[2] * v - c[4] * y;
            v = y;
        }
        v
    }

    /// A filter read back from untrusted bytes (an FMU state) is `design` (the same filter as
    /// designed from the parameters, any state) with a finite state.
    pub fn check_restored(&self, what: &str, design: &Sos) -> Result<(), String> {
        let (mut a, mut b) = (self.clone(), design.clone());
        a.reset();
        b.reset();
        if a != b {
            return Err(format!("the {what} filter is not the one its parameters design"));
        }
        mems_core::state_check::all_finite(&format!("{what} filter state"), self.state.iter().flatten())
    }

    #[cfg(test)]
    pub(crate) fn coef_mut(&mut self) -> &mut [[f64; 5]; MAX_SECTIONS] {
        &mut self.coef
    }

    #[cfg(test)]
    pub(crate) fn state_mut(&mut self) -> &mut [[f64; 2]; MAX_SECTIONS] {
        &mut self.state
    }

    /// Zeroes the state (the filter then starts as if all past inputs were 0).
    pub fn reset(&mut self) {
        self.state = [[0.0; 2]; MAX_SECTIONS];
    }

    /// Frequency response at `f` \[Hz\] for sampling rate `fs` (normally the design rate):
    /// (|H(e^{jω})|, continuous phase \[rad\]), ω = 2π·f/fs. The phase is the sum of the
    /// sections' principal phases, which for these Butterworth sections is the unwrapped phase
    /// on 0 < f < fs/2 (module doc). The identity filter returns (1, 0).
    pub fn response(&self, f: f64, fs: f64) -> (f64, f64) {
        let w = 2.0 * PI * f / fs;
        let (s1, c1) = w.sin_cos();
        let (s2, c2) = (2.0 * w).sin_cos();
        let mut mag = 1.0;
        let mut phase = 0.0;
        for c in self.coef.iter().take(self.n_sections) {
            // z⁻¹ = c1 − j·s1, z⁻² = c2 − j·s2.
            let nr = c[0] + c[1] * c1 + c[2] * c2;
            let ni = -(c[1] * s1 + c[2] * s2);
            let dr = 1.0 + c[3] * c1 + c[4] * c2;
            let di = -(c[3] * s1 + c[4] * s2);
            mag *= nr.hypot(ni) / dr.hypot(di);
            // arg(N/D) = arg(N·conj(D)).
            phase += (ni * dr - nr * di).atan2(nr * dr + ni * di);
        }
        (mag, phase)
    }

    /// Group delay −dφ/dω at `f` \[Hz\] for sampling rate `fs`, in seconds (analytic, module
    /// doc). The identity filter returns 0.
    pub fn group_delay(&self, f: f64, fs: f64) -> f64 {
        let w = 2.0 * PI * f / fs;
        let (s1, c1) = w.sin_cos();
        let (s2, c2) = (2.0 * w).sin_cos();
        let mut samples = 0.0;
        for (c, m) in self.coef.iter().zip(self.sec_order.iter()).take(self.n_sections) {
            // A = 1 + a1·z⁻¹ + a2·z⁻²,  A_k = Σ k·a_k·z⁻ᵏ = a1·z⁻¹ + 2·a2·z⁻².
            let ar = 1.0 + c[3] * c1 + c[4] * c2;
            let ai = -(c[3] * s1 + c[4] * s2);
            let kr = c[3] * c1 + 2.0 * c[4] * c2;
            let ki = -(c[3] * s1 + 2.0 * c[4] * s2);
            // Re(A_k / A) = Re(A_k·conj(A)) / |A|².
            let tau_a = (kr * ar + ki * ai) / (ar * ar + ai * ai);
            samples += 0.5 * f64::from(*m) - tau_a;
        }
        samples / fs
    }

    /// Low-pass, high-pass or identity.
    pub fn kind(&self) -> FilterKind {
        self.kind
    }

    /// Filter order n (0 for the identity).
    pub fn order(&self) -> usize {
        self.order
    }

    /// Design cut-off \[Hz\] (0 for the identity).
    pub fn cutoff(&self) -> f64 {
        self.fc
    }

    /// Design sampling rate \[Hz\] (0 for the identity).
    pub fn design_rate(&self) -> f64 {
        self.fs
    }

    /// Number of active sections.
    pub fn n_sections(&self) -> usize {
        self.n_sections
    }

    /// Coefficients `[b0, b1, b2, a1, a2]` of the active sections.
    pub fn coefficients(&self) -> &[[f64; 5]] {
        &self.coef[..self.n_sections]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn db(x: f64) -> f64 {
        20.0 * x.log10()
    }

    fn design(kind: FilterKind, n: usize, fc: f64, fs: f64) -> Sos {
        match kind {
            FilterKind::Lowpass => Sos::butterworth_lowpass(n, fc, fs),
            _ => Sos::butterworth_highpass(n, fc, fs),
        }
        .expect("valid design")
    }

    #[test]
    fn errors_for_bad_arguments() {
        assert!(Sos::butterworth_lowpass(0, 1.0, 10.0).is_err());
        assert!(Sos::butterworth_lowpass(9, 1.0, 10.0).is_err());
        assert!(Sos::butterworth_highpass(2, 0.0, 10.0).is_err());
        assert!(Sos::butterworth_highpass(2, -1.0, 10.0).is_err());
        assert!(Sos::butterworth_lowpass(2, 5.0, 10.0).is_err());
        assert!(Sos::butterworth_lowpass(2, 6.0, 10.0).is_err());
        assert!(Sos::butterworth_lowpass(2, f64::NAN, 10.0).is_err());
        assert!(Sos::butterworth_lowpass(2, 1.0, 0.0).is_err());
        assert!(Sos::butterworth_lowpass(8, 4.999, 10.0).is_ok());
        for n in 1..=8 {
            let s = Sos::butterworth_lowpass(n, 1.0, 10.0).expect("valid");
            assert_eq!(s.n_sections(), n.div_ceil(2));
            assert_eq!(s.order(), n);
        }
    }

    /// |H(fc)| = 1/√2 (−3.0103 dB) within 1e-9 for both kinds, orders 1..=8, several fc/fs.
    #[test]
    fn minus_3db_at_cutoff() {
        for kind in [FilterKind::Lowpass, FilterKind::Highpass] {
            for n in 1..=8 {
                for &(fc, fs) in &[(0.1, 1.0), (20e3, 20e6), (200e3, 20e6), (0.45, 1.0)] {
                    let s = design(kind, n, fc, fs);
                    let (m, _) = s.response(fc, fs);
                    assert!(
                        (m - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9,
                        "{kind:?} n={n} fc/fs={}: |H(fc)| = {m}",
                        fc / fs
                    );
                }
            }
        }
    }

    /// DC gain 1 (LP), Nyquist gain 1 (HP), and the opposite ends are zeros.
    #[test]
    fn passband_gain_and_stopband_zero() {
        for n in 1..=8 {
            let lp = design(FilterKind::Lowpass, n, 0.07, 1.0);
            let hp = design(FilterKind::Highpass, n, 0.07, 1.0);
            assert!((lp.response(0.0, 1.0).0 - 1.0).abs() < 1e-13);
            assert!((hp.response(0.5, 1.0).0 - 1.0).abs() < 1e-13);
            assert!(lp.response(0.5, 1.0).0 < 1e-12);
            assert!(hp.response(0.0, 1.0).0 < 1e-12);
            // Monotone (maximally flat): never above 1 anywhere.
            for i in 0..=1000 {
                let f = 0.5 * i as f64 / 1000.0;
                assert!(lp.response(f, 1.0).0 <= 1.0 + 1e-13);
                assert!(hp.response(f, 1.0).0 <= 1.0 + 1e-13);
            }
        }
    }

    /// Roll-off ≈ 20·n dB/decade: between 10·fc and 100·fc (LP) or fc/10 and fc/100 (HP),
    /// at frequencies where the bilinear warping is < 0.04 %. The analog Butterworth itself
    /// gives 10·log10((1 + 10^{4n})/(1 + 10^{2n})), = 20n − 0.043 dB for n = 1; tolerance 0.1 dB.
    #[test]
    fn attenuation_slope() {
        let fs = 1e6;
        for n in 1..=8 {
            let lp = design(FilterKind::Lowpass, n, 100.0, fs);
            let slope = db(lp.response(1e3, fs).0) - db(lp.response(1e4, fs).0);
            assert!((slope - 20.0 * n as f64).abs() < 0.1, "LP n={n}: {slope} dB/dec");
            let hp = design(FilterKind::Highpass, n, 1e4, fs);
            let slope = db(hp.response(1e3, fs).0) - db(hp.response(1e2, fs).0);
            assert!((slope - 20.0 * n as f64).abs() < 0.1, "HP n={n}: {slope} dB/dec");
        }
    }

    /// The impulse response of `process` transformed by a DFT equals `response` (magnitude and
    /// phase, as a complex number) to 1e-12.
    #[test]
    fn impulse_response_matches_frequency_response() {
        for kind in [FilterKind::Lowpass, FilterKind::Highpass] {
            for n in [1, 2, 5, 8] {
                let mut s = design(kind, n, 0.1, 1.0);
                let len = 4000;
                let mut h = [0.0f64; 4000];
                for (i, hi) in h.iter_mut().enumerate() {
                    *hi = s.process(if i == 0 { 1.0 } else { 0.0 });
                }
                assert!(h[len - 1].abs() < 1e-30);
                for &f in &[0.0, 0.03, 0.1, 0.17, 0.3, 0.45] {
                    let (mut re, mut im) = (0.0, 0.0);
                    for (i, hi) in h.iter().enumerate() {
                        let a = -2.0 * PI * f * i as f64;
                        re += hi * a.cos();
                        im += hi * a.sin();
                    }
                    let (m, p) = s.response(f, 1.0);
                    let (er, ei) = (m * p.cos(), m * p.sin());
                    assert!((re - er).hypot(im - ei) < 1e-12, "{kind:?} n={n} f={f}: DFT ({re},{im}) vs ({er},{ei})");
                }
            }
        }
    }

    /// The analytic group delay equals −dφ/dω from a central difference of the (continuous)
    /// phase of `response`; the phase is continuous across the band.
    #[test]
    fn group_delay_matches_phase_derivative() {
        for kind in [FilterKind::Lowpass, FilterKind::Highpass] {
            for n in 1..=8 {
                let fs = 20e6;
                let s = design(kind, n, 40e3, fs);
                let mut prev = s.response(1.0, fs).1;
                for i in 1..2000 {
                    let f = i as f64 * 2e3;
                    let df = 1.0;
                    let p1 = s.response(f + df, fs).1;
                    let p0 = s.response(f - df, fs).1;
                    let tau_num = -(p1 - p0) / (2.0 * PI * 2.0 * df);
                    let tau = s.group_delay(f, fs);
                    assert!(
                        (tau - tau_num).abs() < 1e-6 * tau.abs().max(1e-7),
                        "{kind:?} n={n} f={f}: {tau} vs {tau_num}"
                    );
                    let p = s.response(f, fs).1;
                    assert!((p - prev).abs() < 1.0, "phase jump at {f}: {prev} -> {p}");
                    prev = p;
                }
            }
        }
        // Analog check: an n-th order Butterworth LP has τ(0) = Σ_k −Re(p_k)/(ωc·|p_k|²)
        // = Σ_{k=1}^{n} sin((2k−1)π/(2n))/ωc = 1/(ωc·sin(π/(2n))) (2.6131/ωc for n = 4); at
        // fc/fs = 1e-4 the bilinear warping changes it by < 1e-7.
        let s = design(FilterKind::Lowpass, 4, 1e3, 1e7);
        let wc = 2.0 * PI * 1e3;
        let tau0: f64 = (1..=4).map(|k| ((2 * k - 1) as f64 * PI / 8.0).sin()).sum::<f64>() / wc;
        assert!((tau0 * wc * (PI / 8.0).sin() - 1.0).abs() < 1e-14);
        assert!((s.group_delay(1e-3, 1e7) - tau0).abs() < 1e-6 * tau0);
    }

    /// fc/fs = 1e-3 (20 kHz at 20 MHz), order 8: poles inside the unit circle (Jury test per
    /// section), step response settles to 1 (LP) / 0 (HP) without blow-up.
    #[test]
    fn stable_at_small_cutoff_ratio() {
        for kind in [FilterKind::Lowpass, FilterKind::Highpass] {
            for n in 1..=8 {
                let mut s = design(kind, n, 20e3, 20e6);
                for c in s.coefficients() {
                    assert!(c[4].abs() < 1.0 && c[3].abs() < 1.0 + c[4], "{c:?}");
                }
                let mut y = 0.0;
                let mut ymax: f64 = 0.0;
                for _ in 0..200_000 {
                    y = s.process(1.0);
                    ymax = ymax.max(y.abs());
                    assert!(y.is_finite());
                }
                assert!(ymax < 1.5, "{kind:?} n={n}: peak {ymax}");
                let target = if kind == FilterKind::Lowpass { 1.0 } else { 0.0 };
                assert!((y - target).abs() < 1e-9, "{kind:?} n={n}: final {y}");
            }
        }
    }

    #[test]
    fn reset_identity_and_serde() {
        let mut s = design(FilterKind::Lowpass, 3, 0.1, 1.0);
        let a: [f64; 8] = core::array::from_fn(|i| s.process(i as f64));
        s.reset();
        let b: [f64; 8] = core::array::from_fn(|i| s.process(i as f64));
        assert_eq!(a, b);
        let mut id = Sos::identity();
        assert_eq!(id.process(3.25), 3.25);
        assert_eq!(id.response(0.2, 1.0), (1.0, 0.0));
        assert_eq!(id.group_delay(0.2, 1.0), 0.0);
        let bytes = bincode::serialize(&s).expect("serialize");
        let mut t: Sos = bincode::deserialize(&bytes).expect("deserialize");
        assert_eq!(s, t);
        assert_eq!(s.clone().process(1.0), t.process(1.0));
    }
}
