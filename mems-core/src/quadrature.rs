//! Adaptive Gauss–Kronrod quadrature (G7–K15 panels on QUADPACK's `qk15` nodes), the reference
//! integrals the closed forms are checked against (the parallel-plate capacitance of Eq. 40, the
//! logistic comb capacitance of Eq. 75). Slow and exact to rounding; not for hot paths.
//!
//! - [`gk15`]: one panel: the K15 value, |K15 − G7| and the K15 integral of |f|;
//! - [`integrate_abs`]: bisection to an absolute tolerance (halved with every split) or the
//!   round-off floor of the panel;
//! - [`integrate_rel`]: bisection until every panel's |K15 − G7| is `rel` of its value.

/// Kronrod 15-point abscissae on [−1, 1] (QUADPACK qk15), outermost first; odd indices are the
/// 7 Gauss nodes, the last is the centre.
#[allow(clippy::excessive_precision)] // QUADPACK's published digits
const XGK: [f64; 8] = [
    0.991455371120812639206854697526329,
    0.949107912342758524526189684047851,
    0.864864423359769072789712788640926,
    0.741531185599394439863864773280788,
    0.586087235467691130294144845693013,
    0.405845151377397166906606412076961,
    0.207784955007898467600689403773245,
    0.000000000000000000000000000000000,
];
/// Kronrod weights of [`XGK`].
#[allow(clippy::excessive_precision)] // QUADPACK's published digits
const WGK: [f64; 8] = [
    0.022935322010529224963732008058970,
    0.063092092629978553290700663189204,
    0.104790010322250183839876322541518,
    0.140653259715525918745189590510238,
    0.169004726639267902826583426598550,
    0.190350578064785409913256402421014,
    0.204432940075298892414161999234649,
    0.209482141084727828012999174891714,
];
/// Gauss weights of the odd-indexed nodes of [`XGK`] and of the centre.
#[allow(clippy::excessive_precision)] // QUADPACK's published digits
const WG: [f64; 4] = [
    0.129484966168869693270611432679082,
    0.279705391489276667901467771423780,
    0.381830050505118944950369775488975,
    0.417959183673469387755102040816327,
];

/// One G7–K15 panel over [a, b].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Panel {
    /// the K15 value of ∫f
    pub value: f64,
    /// |K15 − G7|, the error estimate (for smooth integrands a large over-estimate of the K15
    /// error, which is ≈ (|K15 − G7|/|K15|)^1.5 relative, QUADPACK)
    pub error: f64,
    /// the K15 value of ∫|f| (the scale of the round-off)
    pub abs: f64,
}

/// One G7–K15 panel of `f` over [a, b].
pub fn gk15<F: Fn(f64) -> f64>(f: &F, a: f64, b: f64) -> Panel {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let fc = f(c);
    let mut rk = WGK[7] * fc;
    let mut rg = WG[3] * fc;
    let mut ra = WGK[7] * fc.abs();
    for i in 0..7 {
        let dx = h * XGK[i];
        let f1 = f(c - dx);
        let f2 = f(c + dx);
        rk += WGK[i] * (f1 + f2);
        ra += WGK[i] * (f1.abs() + f2.abs());
        if i % 2 == 1 {
            rg += WG[i / 2] * (f1 + f2);
        }
    }
    Panel { value: rk * h, error: ((rk - rg) * h).abs(), abs: ra * h.abs() }
}

/// ∫ₐᵇ f by bisection until each panel's |K15 − G7| is at most its share of the absolute
/// tolerance `tol` (halved with every split) or the round-off floor 50ε·∫|f| of the panel, at most
/// `depth` levels deep.
pub fn integrate_abs<F: Fn(f64) -> f64>(f: &F, a: f64, b: f64, tol: f64, depth: u32) -> f64 {
    let p = gk15(f, a, b);
    if p.error <= tol.max(50.0 * f64::EPSILON * p.abs) || depth == 0 {
        return p.value;
    }
    let m = 0.5 * (a + b);
    integrate_abs(f, a, m, 0.5 * tol, depth - 1) + integrate_abs(f, m, b, 0.5 * tol, depth - 1)
}

/// ∫ₐᵇ f by bisection until each panel's |K15 − G7| is at most `rel` of its |K15| value, at
/// most `depth` levels deep. Since |K15 − G7| over-estimates the K15 error by orders of
/// magnitude for smooth integrands ([`Panel::error`]), `rel` bounds the G7 difference directly
/// and the result is far more accurate than `rel`.
pub fn integrate_rel<F: Fn(f64) -> f64>(f: &F, a: f64, b: f64, rel: f64, depth: u32) -> f64 {
    let p = gk15(f, a, b);
    if p.error <= rel * p.value.abs() || depth == 0 {
        return p.value;
    }
    let m = 0.5 * (a + b);
    integrate_rel(f, a, m, rel, depth - 1) + integrate_rel(f, m, b, rel, depth - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(v: f64, r: f64) -> f64 {
        if v == r {
            0.0
        } else {
            (v - r).abs() / r.abs()
        }
    }

    /// K15 integrates polynomials up to degree 22 exactly, G7 up to degree 13; the Kronrod
    /// weights sum to the length of [−1, 1].
    #[test]
    fn gauss_kronrod_nodes_are_exact_on_polynomials() {
        for deg in 0..=22 {
            let f = |x: f64| x.powi(deg);
            let k = gk15(&f, 0.0, 1.0).value;
            let exact = 1.0 / (deg as f64 + 1.0);
            assert!(rel(k, exact) < 1e-14, "K15 deg {deg}: {k} vs {exact}");
            // G7 = K15 − (K15 − G7): recompute G7 directly
            let mut g = WG[3] * f(0.5);
            for i in (1..7).step_by(2) {
                g += WG[i / 2] * (f(0.5 - 0.5 * XGK[i]) + f(0.5 + 0.5 * XGK[i]));
            }
            g *= 0.5;
            if deg <= 13 {
                assert!(rel(g, exact) < 1e-14, "G7 deg {deg}: {g} vs {exact}");
            }
        }
        let sw: f64 = WGK[7] + 2.0 * WGK[..7].iter().sum::<f64>();
        assert!((sw - 2.0).abs() < 1e-15);
        // ∫|f| of a sign-changing integrand: ∫₋₁¹ x³ = 0, ∫₋₁¹ |x³| = ½ (K15 is exact on x³ and,
        // by the symmetry of the nodes, on |x|³ too)
        let p = gk15(&|x: f64| x * x * x, -1.0, 1.0);
        assert!(p.value.abs() < 1e-16 && (p.abs - 0.5).abs() < 1e-2, "{p:?}");
    }

    #[test]
    fn adaptive_integrals_of_a_peaked_function() {
        // ∫₋₁¹ 1/(1 + 100x²) dx = (2/10)·atan(10)
        let f = |x: f64| 1.0 / (1.0 + 100.0 * x * x);
        let exact = 0.2 * 10f64.atan();
        let a = integrate_abs(&f, -1.0, 1.0, 1e-14, 30);
        let r = integrate_rel(&f, -1.0, 1.0, 1e-11, 30);
        assert!((a - exact).abs() < 1e-14, "{a} vs {exact}");
        assert!((r - exact).abs() < 1e-14, "{r} vs {exact}");
    }
}
