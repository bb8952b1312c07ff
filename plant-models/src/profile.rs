//! Capacitance profiles of the comb electrodes as the MJCF defines them: a base value plus a sum
//! of Gaussians, `C(θ) = Cb + Σ Cᵢ·exp(−((θ − cᵢ)/wᵢ)²)`, whose derivative gives the electrostatic
//! torque `τ = ½·dC/dθ·V²`. The terms are read from the MJCF (`<numeric name="<prefix>_C">`
//! amplitudes, `_width`, `_center`, `_Cb`), so the device file holds the whole profile; the math
//! is `mems_core::profile::GaussianSum`'s (its plants' evaluation order: `capacitance`, `slope`).
pub use mems_core::profile::{GaussianSum, GaussianTerm, MAX_TERMS};

/// Checks and assembles the profile `name` from the MJCF arrays (centres default to 0).
pub fn from_mjcf(name: &str, cb: f64, c: &[f64], width: &[f64], center: Option<&[f64]>) -> Result<GaussianSum, String> {
    if c.len() != width.len() || center.is_some_and(|x| x.len() != c.len()) || c.is_empty() {
        return Err(format!(
            "capacitance profile {name}: {name}_C, {name}_width (and {name}_center) must have the same non-zero length"
        ));
    }
    if c.len() > MAX_TERMS {
        return Err(format!("capacitance profile {name}: {} terms, at most {MAX_TERMS} are supported", c.len()));
    }
    let mut terms = Vec::with_capacity(c.len());
    for i in 0..c.len() {
        let t = GaussianTerm { amplitude: c[i], center: center.map_or(0.0, |x| x[i]), width: width[i] };
        if t.validate().is_err() {
            return Err(format!(
                "capacitance profile {name}: term {i} ({t:?}) needs a positive width and finite values"
            ));
        }
        terms.push(t);
    }
    if !cb.is_finite() {
        return Err(format!("capacitance profile {name}: {name}_Cb = {cb} is not finite"));
    }
    GaussianSum::new(cb, &terms).map_err(|e| format!("capacitance profile {name}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_matches_central_difference() {
        let p = from_mjcf("t", 9.79e-12, &[3e-12, 3e-12], &[0.03, 0.2], Some(&[0.0, 0.01])).expect("valid");
        for &th in &[-0.3, -0.05, 0.0, 0.0037, 0.02, 0.1] {
            let h = 1e-6;
            let num = (p.capacitance(th + h) - p.capacitance(th - h)) / (2.0 * h);
            assert!(
                (p.slope(th) - num).abs() <= 1e-7 * p.slope(th).abs().max(1e-12),
                "theta {th}: {} vs {num}",
                p.slope(th)
            );
        }
        // −½C''(0) for a centred Gaussian is C/w²
        let g = from_mjcf("g", 0.0, &[2e-12], &[0.1], None).expect("valid");
        assert!((g.stiffness_per_v2() - 2e-12 / 0.01).abs() < 1e-20);
    }

    #[test]
    fn bad_profiles_are_refused() {
        assert!(from_mjcf("x", 0.0, &[1.0], &[0.0], None).is_err());
        assert!(from_mjcf("x", 0.0, &[1.0, 2.0], &[0.1], None).is_err());
        assert!(from_mjcf("x", f64::NAN, &[1.0], &[0.1], None).is_err());
        assert!(from_mjcf("x", 0.0, &[1.0; MAX_TERMS + 1], &[0.1; MAX_TERMS + 1], None).is_err());
    }
}
