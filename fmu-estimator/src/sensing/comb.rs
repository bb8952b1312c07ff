//! Comb-finger sensing of the case-B micro-scanner (dissertation §4.3.1 and §4.5.2, Eq. 63–64,
//! 71, 74–75; SPEC §3.2, §5.2). Pure math: no FMI types, no allocation.
//!
//! # Readout (Eq. 71)
//!
//! A DC transimpedance stage with feedback resistance R_s and electrode bias V_bias turns the
//! motion current V_bias·dC_s/dt into
//!
//! ```text
//! y_cap = −R_s·V_bias·(dC_s/dθ)·ω = h_cap(θ)·ω,      h_cap(θ) = −R_s·V_bias·dC_s/dθ   (71)
//! ```
//!
//! ([`comb_readout`]). C_s has its maximum at the threshold angle θ_th (0.0037 rad identified,
//! §4.4.2), where h_cap changes sign: that zero crossing is what the threshold detector finds.
//!
//! # Profiles
//!
//! The sensing capacitance C_s(θ) is a [`CapacitanceProfile`](mems_core::profile::CapacitanceProfile) of `mems-core`: the Gaussian
//! `C0·exp(−((θ − θ_th)/θ0)²) + Cb` (the dissertation's fit, §4.4.2 and \[64\]; centred at θ_th
//! per SPEC §5.2) or the logistic gain of Eq. 74 with C_s its integral (Eq. 75), whose readout
//! h_cap is the modelled gain ĥ itself (derivation and numerics in
//! [`mems_core::profile::logistic`]).

/// Transimpedance readout of Eq. 71: y_cap = −R_s·V_bias·(dC_s/dθ)·ω \[V\].
#[inline]
pub fn comb_readout(dc_dtheta: f64, omega: f64, r_s: f64, v_bias: f64) -> f64 {
    -r_s * v_bias * dc_dtheta * omega
}

#[cfg(test)]
mod tests {
    use super::*;
    use mems_core::profile::CapacitanceProfile;

    /// Eq. 71 with the gain of the logistic profile: the readout is ĥ = ½·N_g·tanh(N_θ·x/2).
    #[test]
    fn readout_of_eq_71() {
        assert_eq!(comb_readout(-2e-11, 3.0, 10e6, 10.0), 6e-3);
        let p = CapacitanceProfile::Logistic {
            n_g: 0.0125,
            n_theta: 200.0,
            theta_th: 0.0037,
            c0: 10e-12,
            cb: 10e-12,
            r_s: 10e6,
            v_bias: 10.0,
        };
        for th in [-0.1, 0.0, 0.0037, 0.01, 0.2] {
            let h = comb_readout(p.eval(th).1, 1.0, 10e6, 10.0);
            let gain = 0.5 * 0.0125 * (0.5 * 200.0 * (th - 0.0037)).tanh();
            assert!((h - gain).abs() <= 1e-15, "θ = {th}: {h} vs {gain}");
        }
    }
}
