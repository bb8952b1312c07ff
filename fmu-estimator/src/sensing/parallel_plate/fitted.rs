//! Parallel-plate sensor of case A: C′(θ) and C″(θ) of up to four channels from piecewise
//! polynomials fitted once to the closed form ([`FittedBank`], the stage EKF's default
//! linearisation).
//!
//! # Representation
//!
//! The table spans the stage's admissible angles |θ| < θ_s, where θ_s = min over the enabled
//! channels of atan(D_n / max(|w1|, |w2|)) is the first angle at which an electrode edge of
//! one of them touches (for the default geometry 13.81 mrad, the outer channels 1A/2A;
//! capped at 0.25 rad). The singularities of a channel's C′, C″ (simple and double poles plus
//! logarithmic branch points where its gap closes, Eq. 46) are real and lie at |θ| ≥ θ_s, so
//! every function is analytic on the table and the pieces are sized by their distance to ±θ_s:
//!
//! ```text
//! central: |θ| < θ_s/2, CENTRAL_PIECES = 24 uniform pieces, degree CENTRAL_DEGREE = 8
//! outer:   r = θ_s − |θ| ∈ [θ_s/256, θ_s/2) (OUTER_OCTAVES = 7 octaves), per side
//!          OUTER_PER_OCTAVE = 4 pieces per octave of r (index from the exponent and top
//!          mantissa bits of r/θ_s), degree OUTER_DEGREE = 11
//! beyond:  |θ| within θ_s/256 of θ_s (53.9 µrad, a gap of 75 nm at the touching edge), past
//!          it, or not finite: the closed form [`capacitance_single_d2`] itself
//! ```
//!
//! On every piece the nearest singularity, measured in the piece's half-widths from its
//! centre, is at least 25 (central) or 9 (outer), so the Chebyshev coefficients decay at
//! least like 49⁻ᵏ resp. 17.9⁻ᵏ; the degrees make the truncation ≤ 1e-13 relative. Each
//! piece is the Chebyshev interpolant at the first-kind nodes of the closed form
//! ([`capacitance_single_d2`], the same C′, C″ the series bank gives to 2e-15), converted to
//! monomials in u = θ − θ_mid (the coefficients decay fast enough that the monomial sum
//! loses nothing: its terms shrink geometrically) and evaluated by Estrin's scheme for all
//! channels at once. Tested against the closed form densely over the whole admissible range
//! and at the ends of every piece (`fitted_bank_matches_the_closed_form_…`): ≤ 1e-12 relative
//! (measured: central 5.6e-15 for C′, 2.0e-14 for C″; outer 8e-14 and 1.7e-13, which is the
//! closed form's own rounding, growing like θ_s/r towards contact — raising the outer degree
//! does not lower it).
//!
//! Building costs CENTRAL_PIECES·(CENTRAL_DEGREE+1) + 2·OUTER_OCTAVES·OUTER_PER_OCTAVE·
//! (OUTER_DEGREE+1) = 888 closed-form evaluations per channel and function — bounded,
//! ≈ 1.5 ms for four channels with C″ (the closed form's adaptive series is longest near
//! contact); it runs once when the sensor is built (fmi2ExitInitializationMode, or a
//! restored FMU state). Evaluation allocates nothing.
// index loops over the lanes and coefficients of structure-of-arrays tables read like the layout
#![allow(clippy::needless_range_loop)]
use std::sync::Arc;

use super::closed_form::capacitance_single_d2;
use super::geometry::Limits;

/// Uniform pieces on |θ| < θ_s/2.
pub const CENTRAL_PIECES: usize = 24;
/// Degree of the central pieces.
pub const CENTRAL_DEGREE: usize = 8;
/// Octaves of r = θ_s − |θ| covered by the graded outer pieces, from θ_s/2 down to θ_s/2^8
/// (closer to contact the closed form's own rounding, ≈ 1e-16·θ_s/r, nears 1e-12).
pub const OUTER_OCTAVES: usize = 7;
/// Outer pieces per octave (2 mantissa bits).
pub const OUTER_PER_OCTAVE: usize = 4;
/// Degree of the outer pieces.
pub const OUTER_DEGREE: usize = 11;
/// Largest θ_s of the table \[rad\].
pub const THETA_S_MAX: f64 = 0.25;

const NC: usize = CENTRAL_DEGREE + 1;
const NO: usize = OUTER_DEGREE + 1;
const OUTER_PIECES: usize = OUTER_OCTAVES * OUTER_PER_OCTAVE;

/// The fitted coefficients (shared between copies of a sensor).
#[derive(Debug, PartialEq)]
struct Tables {
    /// θ_s/2 and CENTRAL_PIECES/θ_s
    half: f64,
    inv_w: f64,
    theta_s: f64,
    inv_theta_s: f64,
    /// centres of the central pieces
    mid_c: [f64; CENTRAL_PIECES],
    /// centres of the outer pieces, side + (θ > 0) then side −
    mid_o: Vec<f64>,
    /// C′ and C″ coefficients, \[piece·(degree+1) + k\]\[lane\]
    c1: Vec<[f64; 4]>,
    c2: Vec<[f64; 4]>,
    o1: Vec<[f64; 4]>,
    o2: Vec<[f64; 4]>,
}

/// C′(θ), C″(θ) of up to four channels (θ_X = 0, as [`capacitance_single_d2`]) from the fitted
/// table (module docs). Cheap to clone (the table is shared); built by [`FittedBank::new`].
#[derive(Clone, Debug)]
pub struct FittedBank {
    n: usize,
    slot: [usize; 4],
    limits: [Limits; 4],
    d_n: [f64; 4],
    eps_r: f64,
    /// with C″ (else `eval_d1` only and `eval` gives NaN C″ from the table)
    with_d2: bool,
    /// None: no usable table (θ_s not positive and finite): everything by the closed form
    tables: Option<Arc<Tables>>,
}

impl PartialEq for FittedBank {
    fn eq(&self, o: &Self) -> bool {
        self.n == o.n
            && self.slot == o.slot
            && self.limits == o.limits
            && self.d_n.map(f64::to_bits) == o.d_n.map(f64::to_bits)
            && self.eps_r.to_bits() == o.eps_r.to_bits()
            && self.with_d2 == o.with_d2
    }
}

/// Chebyshev interpolant of `f` on [mid − h, mid + h] at the D first-kind nodes, as monomial
/// coefficients in u = θ − mid (`out[k]` multiplies uᵏ).
fn fit_piece<const D: usize>(mid: f64, h: f64, f: &dyn Fn(f64) -> f64, out: &mut [f64; D]) {
    let n = D as f64;
    let mut vals = [0.0; D];
    for (j, v) in vals.iter_mut().enumerate() {
        let x = (std::f64::consts::PI * (j as f64 + 0.5) / n).cos();
        *v = f(mid + h * x);
    }
    // Chebyshev coefficients b_k = (2/D) Σ_j f_j cos(πk(j + ½)/D), b_0 halved
    let mut b = [0.0; D];
    for (k, bk) in b.iter_mut().enumerate() {
        let mut s = 0.0;
        for (j, v) in vals.iter().enumerate() {
            s += v * (std::f64::consts::PI * k as f64 * (j as f64 + 0.5) / n).cos();
        }
        *bk = 2.0 * s / n;
    }
    b[0] *= 0.5;
    // Σ b_k T_k(t) as monomials in t: T_{k+1} = 2t·T_k − T_{k−1}
    let mut a = [0.0; D];
    let (mut tm, mut t0) = ([0.0; D], [0.0; D]);
    t0[0] = 1.0; // T_0
    for (k, bk) in b.iter().enumerate() {
        let tk = if k == 0 {
            t0
        } else if k == 1 {
            let mut t1 = [0.0; D];
            t1[1] = 1.0;
            tm = t0;
            t0 = t1;
            t1
        } else {
            let mut tn = [0.0; D];
            for i in 0..D {
                tn[i] = if i > 0 { 2.0 * t0[i - 1] } else { 0.0 } - tm[i];
            }
            tm = t0;
            t0 = tn;
            tn
        };
        for i in 0..D {
            a[i] += bk * tk[i];
        }
    }
    // t = u/h
    let mut s = 1.0;
    for (o, ai) in out.iter_mut().zip(a.iter()) {
        *o = ai * s;
        s /= h;
    }
}

impl FittedBank {
    /// A bank of the channels given as `Some((limits, D_n))` (positions as in
    /// [`super::SingleAxisBank::new`]); `with_d2` also fits C″ (the full Jacobian needs it).
    /// Non-finite parameters give a bank that evaluates everything by the closed form (NaN).
    pub fn new(channels: [Option<(Limits, f64)>; 4], eps_r: f64, with_d2: bool) -> Self {
        let zero = Limits { w1: 0.0, w2: 0.0, w3: 0.0, w4: 0.0 };
        let mut b =
            FittedBank { n: 0, slot: [0; 4], limits: [zero; 4], d_n: [f64::NAN; 4], eps_r, with_d2, tables: None };
        let mut theta_s = THETA_S_MAX;
        for (i, ch) in channels.iter().enumerate() {
            let Some((lim, d_n)) = *ch else { continue };
            let k = b.n;
            b.slot[k] = i;
            b.limits[k] = lim;
            b.d_n[k] = d_n;
            b.n += 1;
            let wmax = lim.w1.abs().max(lim.w2.abs());
            // NaN-propagating: a NaN anywhere makes θ_s NaN
            let tc = (d_n / wmax).atan();
            theta_s = if tc.is_nan() || tc < theta_s { tc } else { theta_s };
        }
        let usable = b.n > 0 && theta_s > 0.0 && theta_s.is_finite() && eps_r.is_finite() && eps_r > 0.0;
        if usable {
            b.tables = Some(Arc::new(b.fit(theta_s)));
        }
        b
    }

    fn fit(&self, theta_s: f64) -> Tables {
        let half = 0.5 * theta_s;
        let w = theta_s / CENTRAL_PIECES as f64;
        let mut t = Tables {
            half,
            inv_w: CENTRAL_PIECES as f64 / theta_s,
            theta_s,
            inv_theta_s: 1.0 / theta_s,
            mid_c: [0.0; CENTRAL_PIECES],
            mid_o: vec![0.0; 2 * OUTER_PIECES],
            c1: vec![[f64::NAN; 4]; CENTRAL_PIECES * NC],
            c2: vec![[f64::NAN; 4]; if self.with_d2 { CENTRAL_PIECES * NC } else { 0 }],
            o1: vec![[f64::NAN; 4]; 2 * OUTER_PIECES * NO],
            o2: vec![[f64::NAN; 4]; if self.with_d2 { 2 * OUTER_PIECES * NO } else { 0 }],
        };
        for (i, m) in t.mid_c.iter_mut().enumerate() {
            *m = -half + (i as f64 + 0.5) * w;
        }
        // outer piece (side, q = octave·OUTER_PER_OCTAVE + m): r/θ_s ∈ 2^(−2−octave)·[1 + m/4, 1 + (m+1)/4)
        let mut outer = [(0.0, 0.0); 2 * OUTER_PIECES];
        for side in 0..2 {
            for q in 0..OUTER_PIECES {
                let (oct, m) = (q / OUTER_PER_OCTAVE, q % OUTER_PER_OCTAVE);
                let scale = theta_s * (-2.0 - oct as f64).exp2();
                let (r0, r1) = (
                    scale * (1.0 + m as f64 / OUTER_PER_OCTAVE as f64),
                    scale * (1.0 + (m + 1) as f64 / OUTER_PER_OCTAVE as f64),
                );
                let (mid, h) = (theta_s - 0.5 * (r0 + r1), 0.5 * (r1 - r0));
                let mid = if side == 0 { mid } else { -mid };
                outer[side * OUTER_PIECES + q] = (mid, h);
                t.mid_o[side * OUTER_PIECES + q] = mid;
            }
        }
        for k in 0..self.n {
            let (lim, d_n, eps_r) = (self.limits[k], self.d_n[k], self.eps_r);
            let d1 = move |th: f64| capacitance_single_d2(&lim, d_n, eps_r, th).1;
            let d2 = move |th: f64| capacitance_single_d2(&lim, d_n, eps_r, th).2;
            let mut buf_c = [0.0; NC];
            let mut buf_o = [0.0; NO];
            for i in 0..CENTRAL_PIECES {
                let h = 0.5 * w;
                fit_piece::<NC>(t.mid_c[i], h, &d1, &mut buf_c);
                for j in 0..NC {
                    t.c1[i * NC + j][k] = buf_c[j];
                }
                if self.with_d2 {
                    fit_piece::<NC>(t.mid_c[i], h, &d2, &mut buf_c);
                    for j in 0..NC {
                        t.c2[i * NC + j][k] = buf_c[j];
                    }
                }
            }
            for (i, &(mid, h)) in outer.iter().enumerate() {
                fit_piece::<NO>(mid, h, &d1, &mut buf_o);
                for j in 0..NO {
                    t.o1[i * NO + j][k] = buf_o[j];
                }
                if self.with_d2 {
                    fit_piece::<NO>(mid, h, &d2, &mut buf_o);
                    for j in 0..NO {
                        t.o2[i * NO + j][k] = buf_o[j];
                    }
                }
            }
        }
        t
    }

    /// Number of enabled channels.
    pub fn n_channels(&self) -> usize {
        self.n
    }

    /// θ_s of the table (None: no table, everything by the closed form).
    pub fn theta_s(&self) -> Option<f64> {
        self.tables.as_ref().map(|t| t.theta_s)
    }

    /// Whether C″ is fitted.
    pub fn has_d2(&self) -> bool {
        self.with_d2
    }

    /// dC/dθ \[F/rad\] of every channel at `theta`, in the positions given to
    /// [`FittedBank::new`] (NaN for disabled channels, outside the physical domain and for
    /// non-finite input).
    #[inline(always)]
    pub fn eval_d1(&self, theta: f64) -> [f64; 4] {
        if self.n == 4 {
            // all four enabled: the packed lanes are the positions (no scatter through memory)
            return self.lanes_d1::<4>(theta);
        }
        let mut out = [f64::NAN; 4];
        let packed = match self.n {
            1 => self.lanes_d1::<1>(theta),
            2 => self.lanes_d1::<2>(theta),
            3 => self.lanes_d1::<3>(theta),
            4 => self.lanes_d1::<4>(theta),
            _ => return out,
        };
        for k in 0..self.n {
            out[self.slot[k]] = packed[k];
        }
        out
    }

    /// (dC/dθ, d²C/dθ²) of every channel at `theta` (C″ from the table if fitted, else from
    /// the closed form).
    #[inline]
    pub fn eval_d12(&self, theta: f64) -> [(f64, f64); 4] {
        let mut out = [(f64::NAN, f64::NAN); 4];
        if !self.with_d2 {
            for k in 0..self.n {
                let (_, c1, c2) = capacitance_single_d2(&self.limits[k], self.d_n[k], self.eps_r, theta);
                out[self.slot[k]] = (c1, c2);
            }
            return out;
        }
        let packed = match self.n {
            1 => self.lanes_d12::<1>(theta),
            2 => self.lanes_d12::<2>(theta),
            3 => self.lanes_d12::<3>(theta),
            4 => self.lanes_d12::<4>(theta),
            _ => return out,
        };
        for k in 0..self.n {
            out[self.slot[k]] = packed[k];
        }
        out
    }

    #[inline(always)]
    fn lanes_d1<const N: usize>(&self, theta: f64) -> [f64; 4] {
        let mut out = [0.0; 4];
        if let Some(t) = self.tables.as_deref() {
            if theta.abs() < t.half {
                let i = (((theta + t.half) * t.inv_w) as usize).min(CENTRAL_PIECES - 1);
                let u = theta - t.mid_c[i];
                estrin9::<N>(&t.c1[i * NC..(i + 1) * NC], u, &mut out);
                return out;
            }
        }
        self.outer_d1::<N>(theta)
    }

    #[inline(always)]
    fn lanes_d12<const N: usize>(&self, theta: f64) -> [(f64, f64); 4] {
        let mut out = [(0.0, 0.0); 4];
        if let Some(t) = self.tables.as_deref() {
            if theta.abs() < t.half {
                let i = (((theta + t.half) * t.inv_w) as usize).min(CENTRAL_PIECES - 1);
                let u = theta - t.mid_c[i];
                let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
                estrin9::<N>(&t.c1[i * NC..(i + 1) * NC], u, &mut a);
                estrin9::<N>(&t.c2[i * NC..(i + 1) * NC], u, &mut b);
                for l in 0..N {
                    out[l] = (a[l], b[l]);
                }
                return out;
            }
        }
        let (a, b) = self.outer_d12(theta);
        for l in 0..N {
            out[l] = (a[l], b[l]);
        }
        out
    }

    /// The outer piece of `theta` (|θ| ≥ θ_s/2): Some((piece, u)), None beyond the table.
    #[inline]
    fn outer_piece(t: &Tables, theta: f64) -> Option<(usize, f64)> {
        let r = t.theta_s - theta.abs();
        let rho = r * t.inv_theta_s;
        // ρ ∈ [2^−(OUTER_OCTAVES+1), ½]: ρ = ½ exactly (θ = θ_s/2) joins the last piece of the first octave
        if !(rho >= (-(OUTER_OCTAVES as f64) - 1.0).exp2() && rho <= 0.5) {
            return None;
        }
        let bits = rho.to_bits();
        let e = ((bits >> 52) & 0x7ff) as i64 - 1023; // −(OUTER_OCTAVES+1) ..= −1
        let m = ((bits >> 50) & 3) as usize;
        let (oct, m) = if e >= -1 { (0, OUTER_PER_OCTAVE - 1) } else { ((-2 - e) as usize, m) };
        let q = oct * OUTER_PER_OCTAVE + m;
        let i = if theta > 0.0 { q } else { OUTER_PIECES + q };
        Some((i, theta - t.mid_o[i]))
    }

    #[cold]
    #[inline(never)]
    fn outer_d1<const N: usize>(&self, theta: f64) -> [f64; 4] {
        let mut out = [0.0; 4];
        if let Some(t) = self.tables.as_deref() {
            if let Some((i, u)) = Self::outer_piece(t, theta) {
                estrin12::<N>(&t.o1[i * NO..(i + 1) * NO], u, &mut out);
                return out;
            }
        }
        for (k, o) in out.iter_mut().enumerate().take(N) {
            *o = capacitance_single_d2(&self.limits[k], self.d_n[k], self.eps_r, theta).1;
        }
        out
    }

    #[cold]
    #[inline(never)]
    fn outer_d12(&self, theta: f64) -> ([f64; 4], [f64; 4]) {
        let (mut a, mut b) = ([f64::NAN; 4], [f64::NAN; 4]);
        if let Some(t) = self.tables.as_deref() {
            if let Some((i, u)) = Self::outer_piece(t, theta) {
                estrin12::<4>(&t.o1[i * NO..(i + 1) * NO], u, &mut a);
                estrin12::<4>(&t.o2[i * NO..(i + 1) * NO], u, &mut b);
                return (a, b);
            }
        }
        for k in 0..self.n {
            let (_, c1, c2) = capacitance_single_d2(&self.limits[k], self.d_n[k], self.eps_r, theta);
            (a[k], b[k]) = (c1, c2);
        }
        (a, b)
    }
}

/// Σ c_k·uᵏ, 9 coefficients, lanes 0..N (Estrin's scheme: four levels).
#[inline(always)]
fn estrin9<const N: usize>(c: &[[f64; 4]], u: f64, out: &mut [f64; 4]) {
    let c: &[[f64; 4]; NC] = c.try_into().unwrap_or_else(|_| unreachable!());
    let u2 = u * u;
    let u4 = u2 * u2;
    let u8 = u4 * u4;
    for l in 0..N {
        let e0 = c[0][l] + c[1][l] * u;
        let e1 = c[2][l] + c[3][l] * u;
        let e2 = c[4][l] + c[5][l] * u;
        let e3 = c[6][l] + c[7][l] * u;
        let f0 = e0 + e1 * u2;
        let f1 = e2 + e3 * u2;
        out[l] = (f0 + f1 * u4) + c[8][l] * u8;
    }
}

/// Σ c_k·uᵏ, 12 coefficients, lanes 0..N.
#[inline(always)]
fn estrin12<const N: usize>(c: &[[f64; 4]], u: f64, out: &mut [f64; 4]) {
    let c: &[[f64; 4]; NO] = c.try_into().unwrap_or_else(|_| unreachable!());
    let u2 = u * u;
    let u4 = u2 * u2;
    let u8 = u4 * u4;
    for l in 0..N {
        let e0 = c[0][l] + c[1][l] * u;
        let e1 = c[2][l] + c[3][l] * u;
        let e2 = c[4][l] + c[5][l] * u;
        let e3 = c[6][l] + c[7][l] * u;
        let e4 = c[8][l] + c[9][l] * u;
        let e5 = c[10][l] + c[11][l] * u;
        let f0 = e0 + e1 * u2;
        let f1 = e2 + e3 * u2;
        let f2 = e4 + e5 * u2;
        out[l] = (f0 + f1 * u4) + f2 * u8;
    }
}
