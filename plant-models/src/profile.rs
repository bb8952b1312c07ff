//! Capacitance profiles of the comb electrodes: a base value plus a sum of Gaussians,
//! `C(θ) = Cb + Σ Cᵢ·exp(−((θ − cᵢ)/wᵢ)²)`, with its derivative for the electrostatic torque
//! `τ = ½·dC/dθ·V²`. The terms are read from the MJCF (`<numeric name="<prefix>_C">` amplitudes,
//! `_width`, `_center`, `_Cb`), so the device file holds the whole profile.
use serde::{Deserialize, Serialize};

/// One Gaussian term: amplitude [F], centre [rad], width [rad].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Term {
    pub c: f64,
    pub center: f64,
    pub width: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaussianSum {
    pub cb: f64,
    pub terms: Vec<Term>,
}

impl GaussianSum {
    /// Checks and assembles a profile from the MJCF arrays (centres default to 0).
    pub fn new(name: &str, cb: f64, c: &[f64], width: &[f64], center: Option<&[f64]>) -> Result<Self, String> {
        if c.len() != width.len() || center.is_some_and(|x| x.len() != c.len()) || c.is_empty() {
            return Err(format!(
                "capacitance profile {name}: {name}_C, {name}_width (and {name}_center) must have the same non-zero length"
            ));
        }
        let mut terms = Vec::with_capacity(c.len());
        for i in 0..c.len() {
            let t = Term { c: c[i], center: center.map_or(0.0, |x| x[i]), width: width[i] };
            if !(t.width > 0.0 && t.width.is_finite() && t.c.is_finite() && t.center.is_finite()) {
                return Err(format!("capacitance profile {name}: term {i} ({t:?}) needs a positive width and finite values"));
            }
            terms.push(t);
        }
        if !cb.is_finite() {
            return Err(format!("capacitance profile {name}: {name}_Cb = {cb} is not finite"));
        }
        Ok(GaussianSum { cb, terms })
    }

    /// `C(θ)` [F].
    pub fn c(&self, theta: f64) -> f64 {
        self.cb + self.terms.iter().map(|t| {
            let u = (theta - t.center) / t.width;
            t.c * (-u * u).exp()
        }).sum::<f64>()
    }

    /// `dC/dθ` [F/rad].
    pub fn dc(&self, theta: f64) -> f64 {
        self.terms.iter().map(|t| {
            let u = (theta - t.center) / t.width;
            -2.0 * t.c * u / t.width * (-u * u).exp()
        }).sum()
    }

    /// Small-angle electrostatic stiffness per volt² at θ = 0: `−½·C''(0)` [N·m/(rad·V²)].
    pub fn stiffness_per_v2(&self) -> f64 {
        self.terms.iter().map(|t| {
            let u = -t.center / t.width;
            // C'' = C·(4u² − 2)/w²
            -0.5 * t.c * (4.0 * u * u - 2.0) / (t.width * t.width) * (-u * u).exp()
        }).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_matches_central_difference() {
        let p = GaussianSum::new("t", 9.79e-12, &[3e-12, 3e-12], &[0.03, 0.2], Some(&[0.0, 0.01])).expect("valid");
        for &th in &[-0.3, -0.05, 0.0, 0.0037, 0.02, 0.1] {
            let h = 1e-6;
            let num = (p.c(th + h) - p.c(th - h)) / (2.0 * h);
            assert!((p.dc(th) - num).abs() <= 1e-7 * p.dc(th).abs().max(1e-12), "theta {th}: {} vs {num}", p.dc(th));
        }
        // −½C''(0) for a centred Gaussian is C/w²
        let g = GaussianSum::new("g", 0.0, &[2e-12], &[0.1], None).expect("valid");
        assert!((g.stiffness_per_v2() - 2e-12 / 0.01).abs() < 1e-20);
    }

    #[test]
    fn bad_profiles_are_refused() {
        assert!(GaussianSum::new("x", 0.0, &[1.0], &[0.0], None).is_err());
        assert!(GaussianSum::new("x", 0.0, &[1.0, 2.0], &[0.1], None).is_err());
        assert!(GaussianSum::new("x", f64::NAN, &[1.0], &[0.1], None).is_err());
    }
}
