//! Scanner EKF/UKF of case C: the streaming step's fast path (issue 17: real time at 10 MHz
//! with margin).
//!
//! [`ScannerFilter::step`] spends its time on the common sample: explicit Euler (Eq. 82), a
//! finite measurement, a plain slide of the present estimate, a filter step that needs no
//! guard. [`ScannerFilter::try_step_hot`] does that sample as one straight-line computation in
//! scalars on the symmetric covariances' three entries, with every check folded into one test
//! at the end, and commits only if the test passes; otherwise nothing has changed and the
//! general step (the reference, [`ScannerFilter::with_reference_step`]) does the sample. The
//! same filters, in forms that cost less:
//!
//! - **EKF**: the prediction and the measurement Jacobian as in
//!   [`ScannerModel::ekf_step_from_kernel`]; the posterior covariance in the simple form
//!   `P⁻ − K·(P⁻Hᵀ)ᵀ` (symmetric by construction, three entries) instead of the Joseph form,
//!   which is the same matrix for the optimal gain; a posterior that is not positive definite
//!   goes to the general step (Joseph form).
//! - **UKF**: the unscented step of [`ScannerModel::ukf_core`] with the structure of the
//!   explicit-Euler model used: the sigma points 2 and 4 share the angle of 0, so their
//!   propagated points are X₀ ± d₂·(Ts, a) exactly, and the points 1 and 3 are X₀ ± L plus their
//!   own torque terms; the weighted mean is X₀ plus the torque's curvature term; the
//!   deviations from it are formed directly (no sums of five points that cancel). A Cholesky
//!   factor that needs repair, a non-positive S or a posterior that is not positive definite
//!   (the guard's cases) go to the general step.
//! - **Slide**: [`ScannerFilter::advance_present_explicit`]'s formulas.
//!
//! The tests (`tests.rs`) run both paths over long records with missing samples, both filters,
//! and bound their distance; the estimate of one path is not the bits of the other's.
#![allow(non_snake_case)]

use mems_core::fma::{all_finite, Fused, MulAdd, Separate};
use mems_core::profile::exp_series_with;
use nalgebra::{Matrix2, Vector2};

use super::streaming::{ScannerFilter, StepReport, PRESENT_RESYNC};
use super::{Estimate, Euler, FilterKind, ScannerModel, UpdateInfo};

/// The fast path's multiply-adds ([`mems_core::fma`]) and what else differs between its builds:
/// the exact recomputation, out of line in the build of `A`.
pub(super) trait Build: MulAdd {
    /// [`ScannerFilter::resync_hot`] in this build, out of line (inlined into the step, its loop
    /// kept the step's values in registers and spilled its own).
    fn resync(f: &mut ScannerFilter);
}

impl Build for Separate {
    #[inline(never)]
    fn resync(f: &mut ScannerFilter) {
        f.resync_hot::<Separate>()
    }
}

impl Build for Fused {
    fn resync(f: &mut ScannerFilter) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Fused` is the arithmetic of the AVX2 + FMA build only, which runs on a
        // processor with both (ScannerFilter::step checks).
        unsafe {
            f.resync_fused()
        }
        #[cfg(not(target_arch = "x86_64"))]
        f.resync_hot::<Fused>()
    }
}

/// The range |x| ≤ 2⁻⁸ of [`exp_series_with`].
const SERIES_RANGE: f64 = mems_core::profile::EXP_SERIES_RANGE;

/// Four lanes (the UKF's sigma points 1..4), element by element: written so that the compiler
/// keeps them in one vector register where the build has them (AVX2).
#[inline(always)]
fn lanes(f: impl Fn(usize) -> f64) -> [f64; 4] {
    [f(0), f(1), f(2), f(3)]
}

/// (a₀ + a₁) + (a₂ + a₃)
#[inline(always)]
fn sum(a: [f64; 4]) -> f64 {
    (a[0] + a[1]) + (a[2] + a[3])
}

/// Σ aᵢ·bᵢ as (a₀b₀ + a₁b₁) + (a₂b₂ + a₃b₃)
#[inline(always)]
fn dot<A: MulAdd>(a: [f64; 4], b: [f64; 4]) -> f64 {
    A::ma(a[0], b[0], a[1] * b[1]) + A::ma(a[2], b[2], a[3] * b[3])
}

/// What a fast filter step hands the streaming step: posterior (θ, ω) and the covariance's
/// entries (0,0), (0,1), (1,1), the NIS, the prior mean ξ = g(x⁺, V) (the slide's), and an
/// anchor (θ_a, e_a) for the next sample's kernel.
struct HotStep {
    x: (f64, f64),
    p: (f64, f64, f64),
    nis: f64,
    xi: (f64, f64),
    anchor: (f64, f64),
}

/// The posterior of a fast step is usable: S > 0, the mean and the symmetric covariance
/// (p00, p01, p11) finite, the covariance positive definite.
#[inline(always)]
fn usable(S: f64, x: (f64, f64), p: (f64, f64, f64)) -> bool {
    let det = p.0 * p.2 - p.1 * p.1;
    all_finite([S, x.0, x.1, p.0, p.1, p.2]) && S > 0.0 && p.0 > 0.0 && det > 0.0
}

/// G·P·Gᵀ + Q for G = [[1, Ts], [g, a]] and symmetric P, Q (three entries each); with
/// [`Separate`] the general step's arithmetic, bit for bit.
#[inline(always)]
fn propagate<A: MulAdd>(p: (f64, f64, f64), Ts: f64, g: f64, a: f64, q: (f64, f64, f64)) -> (f64, f64, f64) {
    let (p00, p01, p11) = p;
    let (n00, n01) = (A::ma(Ts, p01, p00), A::ma(Ts, p11, p01));
    let (n10, n11) = (A::ma(g, p00, a * p01), A::ma(g, p01, a * p11));
    (A::ma(Ts, n01, n00) + q.0, A::ma(Ts, n11, n10) + q.1, A::ma(g, n10, a * n11) + q.2)
}

/// The exact recomputation's recursion over the window (explicit Euler): the propagated mean,
/// P, Φ = ∂x_n/∂x_j, W (three entries of the symmetric ones) and the Gaussian kernel at the mean.
/// With [`Separate`] it is the general step's (`ScannerFilter::resync_present_explicit` and the
/// warm-up's extension); the fast path's recomputation runs it with its own multiply-adds.
pub(super) struct Recursion {
    pub(super) x: (f64, f64),
    pub(super) p: (f64, f64, f64),
    pub(super) f: (f64, f64, f64, f64),
    pub(super) w: (f64, f64, f64),
    pub(super) e: f64,
}

impl Recursion {
    /// One step with the drive `v`; returns its g = ∂ω⁺/∂θ.
    #[inline(always)]
    pub(super) fn step<A: MulAdd>(&mut self, m: &ScannerModel, v: f64) -> f64 {
        let (Ts, a) = (m.params.Ts, m.a22);
        let q = (m.Q[(0, 0)], m.Q[(0, 1)], m.Q[(1, 1)]);
        let (th, om) = self.x;
        let (th1, om1, g) = m.predict_explicit::<A>(th, om, self.e, v);
        self.p = propagate::<A>(self.p, Ts, g, a, q);
        let f = self.f;
        self.f = (A::ma(Ts, f.2, f.0), A::ma(Ts, f.3, f.1), A::ma(g, f.0, a * f.2), A::ma(g, f.1, a * f.3));
        self.w = propagate::<A>(self.w, Ts, g, a, q);
        // the kernel at the next step's angle, moved from this one's
        self.e = m.kernel_moved::<A>(self.e, th, th1);
        self.x = (th1, om1);
        g
    }
}

impl ScannerModel {
    /// The Gaussian kernel at `to` from the kernel `e` at `from`
    /// ([`mems_core::profile::CentredGaussian::kernel_moved`]; beyond the series' range, a jump,
    /// the kernel at `to` by `exp`, as there; with [`Separate`], its bits).
    #[inline(always)]
    fn kernel_moved<A: MulAdd>(&self, e: f64, from: f64, to: f64) -> f64 {
        let x = -(to - from) * (to + from) * self.measurement.inv_w2;
        if x.abs() <= SERIES_RANGE {
            e * exp_series_with::<A>(x)
        } else {
            self.gauss(to)
        }
    }

    /// The prediction of explicit Euler from (θ, ω) with the kernel e at θ:
    /// (θ + Ts·ω, ω⁺, g = ∂ω⁺/∂θ) ([`ScannerModel::transition_linearized_with`]; with
    /// [`Separate`], its bits).
    #[inline(always)]
    fn predict_explicit<A: MulAdd>(&self, th: f64, om: f64, e: f64, v: f64) -> (f64, f64, f64) {
        let v2 = self.Ts_over_2J * v * v;
        let cap = self.capacitance_profile();
        let kap = cap.inv_w2;
        let s = th * th * kap;
        let ae = cap.amplitude * e;
        let c1 = -2.0 * th * kap * ae;
        let c2 = -2.0 * kap * ae * A::ma(-2.0, s, 1.0);
        let om1 = A::ma(v2, c1, A::ma(self.a21, th, self.a22 * om));
        (A::ma(self.params.Ts, om, th), om1, A::ma(v2, c2, self.a21))
    }

    /// The kernel at `to` from the kernel `e` at `from` as [`kernel_moved`](Self::kernel_moved)
    /// with κ folded into the sum, −(to − from)·(to·κ + from·κ): one operation less on the chain
    /// from a posterior angle to its kernel (from·κ is known before `to`). The fast path's own
    /// (it rounds differently from the general step's move).
    #[inline(always)]
    fn kernel_moved_hot<A: MulAdd>(&self, e: f64, from: f64, to: f64) -> f64 {
        let kap = self.measurement.inv_w2;
        let x = -(to - from) * A::ma(to, kap, from * kap);
        if x.abs() <= SERIES_RANGE {
            e * exp_series_with::<A>(x)
        } else {
            self.gauss(to)
        }
    }

    /// The EKF step of [`ekf_step_from_kernel`](Self::ekf_step_from_kernel) for explicit Euler
    /// and a finite measurement, with the simple-form covariance (module docs). None: the
    /// general step is needed.
    ///
    /// Arranged for a short chain of dependent operations from the kernel e at the posterior
    /// angle to the next posterior: the prediction's torque terms as coefficient·e (the
    /// coefficients known before e); the measurement's slope as K·z with z the series of the
    /// kernel's move to θ_b and K = e·a·(−2κ·θ_b); P⁻·Hᵀ = dh·α and S = dh²·β + R with α = P⁻·c,
    /// β = c·α (c = the delay row) computed beside the kernel; the gain's ν/S by one division.
    #[inline(always)]
    fn ekf_hot<A: MulAdd>(&self, x: (f64, f64), p: (f64, f64, f64), e: f64, v: f64, y: f64) -> Option<HotStep> {
        let Ts = self.params.Ts;
        let (th, om) = x;
        // the prediction (predict_explicit's), the kernel's factor last
        let v2 = self.Ts_over_2J * v * v;
        let cap = self.capacitance_profile();
        let kap = cap.inv_w2;
        let s = th * th * kap;
        let k1 = v2 * (-2.0 * th * kap * cap.amplitude);
        let k2 = v2 * (-2.0 * kap * cap.amplitude * A::ma(-2.0, s, 1.0));
        let th1 = A::ma(Ts, om, th);
        let om1 = A::ma(k1, e, A::ma(self.a21, th, self.a22 * om));
        let g = A::ma(k2, e, self.a21);
        let q = &self.Q;
        let (m00, m01, m11) = propagate::<A>(p, Ts, g, self.a22, (q[(0, 0)], q[(0, 1)], q[(1, 1)]));
        // measurement at the delayed angle θ_b = c·x⁻, its kernel moved from θ's (beyond the
        // series' range, by exp: kernel_moved)
        let (cd0, cd1) = (self.c_delay[0], self.c_delay[1]);
        let thb = A::ma(cd1, om1, cd0 * th1);
        let m = &self.measurement;
        let xz = -(thb - th) * A::ma(thb, m.inv_w2, th * m.inv_w2);
        let (z, eb) = if xz.abs() <= SERIES_RANGE { (exp_series_with::<A>(xz), e) } else { (m.kernel(thb), 1.0) };
        let ae = eb * m.amplitude;
        let dh = (ae * (-2.0 * m.inv_w2 * thb)) * z;
        let (al0, al1) = (A::ma(m00, cd0, m01 * cd1), A::ma(m01, cd0, m11 * cd1));
        let beta = A::ma(cd0, al0, cd1 * al1);
        let S = A::ma(dh * dh, beta, self.params.R);
        let nu = A::ma(-ae, z, y - m.base);
        let qn = nu / S;
        let r = 1.0 / S;
        let (ph0, ph1) = (dh * al0, dh * al1);
        let xp = (A::ma(ph0, qn, th1), A::ma(ph1, qn, om1));
        let (k0, k1) = (ph0 * r, ph1 * r);
        let pp = (A::ma(-k0, ph0, m00), A::ma(-k0, ph1, m01), A::ma(-k1, ph1, m11));
        usable(S, xp, pp).then_some(HotStep { x: xp, p: pp, nis: nu * qn, xi: (th1, om1), anchor: (thb, eb * z) })
    }

    /// The unscented step of [`ukf_core`](Self::ukf_core) for explicit Euler and a finite
    /// measurement, by the model's structure (module docs). None: the general step is needed
    /// (a Cholesky factor to repair, the guard).
    #[inline(always)]
    fn ukf_hot<A: MulAdd>(&self, x: (f64, f64), p: (f64, f64, f64), e0: f64, v: f64, y: f64) -> Option<HotStep> {
        let Ts = self.params.Ts;
        let (a21, a) = (self.a21, self.a22);
        let (th, om) = x;
        let (p00, p01, p11) = p;
        // Cholesky factor (chol2), no repair here
        let l00 = p00.sqrt();
        let l10 = p01 / l00;
        let s = A::ma(-l10, l10, p11);
        if !(all_finite([p00, s]) && p00 > 0.0 && s > 0.0) {
            return None;
        }
        let l11 = s.sqrt();
        let w = &self.weights;
        let (u, d1, d2) = (w.gamma * l00, w.gamma * l10, w.gamma * l11);
        let meas = &self.measurement;
        let kap = meas.inv_w2;
        // the kernels at θ ± u, moved from θ's (CentredGaussian::kernel_offset)
        let xe = [-(2.0 * th + u) * u * kap, (2.0 * th - u) * u * kap];
        // the sigma points 1..4 as lanes [1, 3, 2, 4] (the angles θ + u, θ − u, θ, θ): their
        // kernels, rates, torque terms (Ts/2J)·V²·C′(θ) = kv·θ·e
        let t = [th + u, th - u, th, th];
        let o = [om + d1, om - d1, om + d2, om - d2];
        let kv = self.Ts_over_2J * v * v * self.capacitance_profile().slope_coefficient();
        let e = [e0 * exp_series_with::<A>(xe[0]), e0 * exp_series_with::<A>(xe[1]), e0, e0];
        // propagated points X_i = g(sigma point i) and the centre X₀
        let xt = lanes(|i| A::ma(Ts, o[i], t[i]));
        let xo = lanes(|i| A::ma(a21, t[i], A::ma(a, o[i], kv * t[i] * e[i])));
        let x0 = (A::ma(Ts, om, th), A::ma(a21, th, A::ma(a, om, kv * th * e0)));
        // measured angles c·X_i, their kernels moved from each point's own (term_moved)
        let (cd0, cd1) = (self.c_delay[0], self.c_delay[1]);
        let tb = lanes(|i| A::ma(cd0, xt[i], cd1 * xo[i]));
        let tb0 = A::ma(cd0, x0.0, cd1 * x0.1);
        let ex = lanes(|i| -(tb[i] - t[i]) * (tb[i] + t[i]) * kap);
        let ex0 = -(tb0 - th) * (tb0 + th) * kap;
        // one range test for every exponent of the step (a wider one: the general step)
        let small = |x: f64| x.abs() <= SERIES_RANGE;
        if !(small(ex0) & small(ex[0]) & small(ex[1]) & small(ex[2]) & small(ex[3]) & small(xe[0]) & small(xe[1])) {
            return None;
        }
        let b = meas.base;
        let z = lanes(|i| exp_series_with::<A>(ex[i]));
        let Y = lanes(|i| A::ma(meas.amplitude * e[i], z[i], b));
        let z0 = exp_series_with::<A>(ex0);
        let Y0 = A::ma(meas.amplitude * e0, z0, b);
        // unscented statistics (ukf_core's sums, the points 1..4 in lanes)
        let (wm0, wc0, wi) = (w.wm0, w.wc0, w.wi);
        let xm = (A::ma(wm0, x0.0, wi * sum(xt)), A::ma(wm0, x0.1, wi * sum(xo)));
        let ym = A::ma(wm0, Y0, wi * sum(Y));
        let dt = lanes(|i| xt[i] - xm.0);
        let dw = lanes(|i| xo[i] - xm.1);
        let dy = lanes(|i| Y[i] - ym);
        let (dt0, dw0, dy0) = (x0.0 - xm.0, x0.1 - xm.1, Y0 - ym);
        let q = &self.Q;
        let m00 = A::ma(wi, dot::<A>(dt, dt), A::ma(wc0, dt0 * dt0, q[(0, 0)]));
        let m01 = A::ma(wi, dot::<A>(dt, dw), A::ma(wc0, dt0 * dw0, q[(0, 1)]));
        let m11 = A::ma(wi, dot::<A>(dw, dw), A::ma(wc0, dw0 * dw0, q[(1, 1)]));
        let pxy0 = A::ma(wi, dot::<A>(dt, dy), wc0 * (dt0 * dy0));
        let pxy1 = A::ma(wi, dot::<A>(dw, dy), wc0 * (dw0 * dy0));
        let S = A::ma(wi, dot::<A>(dy, dy), A::ma(wc0, dy0 * dy0, self.params.R));
        let r = 1.0 / S;
        let nu = y - ym;
        let (k0, k1) = (pxy0 * r, pxy1 * r);
        let xp = (A::ma(k0, nu, xm.0), A::ma(k1, nu, xm.1));
        let pp = (A::ma(-k0, pxy0, m00), A::ma(-k0, pxy1, m01), A::ma(-k1, pxy1, m11));
        usable(S, xp, pp).then_some(HotStep { x: xp, p: pp, nis: nu * nu * r, xi: x0, anchor: (tb0, e0 * z0) })
    }
}

impl ScannerFilter {
    /// The common sample by the fast path (module docs): Some with the step's report, the
    /// sample consumed; None if this sample is not one the fast path does, nothing changed.
    #[inline(always)]
    pub(super) fn try_step_hot<A: Build>(&mut self, v: f64, y: f64) -> Option<StepReport> {
        let m = &self.model;
        let lag = m.lag as u64;
        let k = self.n;
        // the conditions of a plain explicit slide after this sample (advance_present), a
        // finite sample, the production paths
        if self.reference_step
            || self.reference_slide
            || self.reference_kernels
            || m.params.euler != Euler::Explicit
            || !all_finite([v, y])
            || k < lag + 2
        {
            return None;
        }
        // the present estimate is recomputed exactly after this sample instead of slid
        let resync = self.since_sync >= PRESENT_RESYNC * (lag + 1);
        let (Ts, a) = (m.params.Ts, m.a22);
        let j = k - lag;
        // the ring's slots (len = lag + 2, head = n mod len): the new sample goes to head,
        // sample j − 1 = n − len + 1 is at head + 1, sample j at head + 2 (mod len)
        let len = self.drive.len();
        let wrap = |s: usize| if s >= len { s - len } else { s };
        let (s_new, s_prev) = (self.head, wrap(self.head + 1));
        let s_j = wrap(s_prev + 1);
        // the slide's outgoing Jacobian, of sample j − 1
        let gp = self.jac[s_prev];
        let det = A::ma(-Ts, gp, a);
        if !(det.abs() > 1e-12 || resync) {
            return None;
        }
        let P = &self.est.P;
        let est = (self.est.x[0], self.est.x[1]);
        // (P and W are stored symmetric: (P₀₁ + P₁₀)/2 is P₀₁, bit for bit)
        let pe = (P[(0, 0)], P[(0, 1)], P[(1, 1)]);
        let v_prev = self.drive[s_prev];
        let st = match m.params.filter {
            FilterKind::Ekf => m.ekf_hot::<A>(est, pe, self.e_est, v_prev, y),
            FilterKind::Ukf => m.ukf_hot::<A>(est, pe, self.e_est, v_prev, y),
        }?;
        let (ta, ea) = st.anchor;
        let e_est = m.kernel_moved_hot::<A>(ea, ta, st.x.0);
        // commit the filter's part (nothing can fail from here on; committed early, the values
        // are not kept in registers through the slide)
        let (p00, p01, p11) = st.p;
        let dx = (st.x.0 - st.xi.0, st.x.1 - st.xi.1);
        self.push_drive(v);
        self.est = Estimate { x: Vector2::new(st.x.0, st.x.1), P: Matrix2::new(p00, p01, p01, p11) };
        self.e_est = e_est;
        self.stats.samples += 1;
        self.stats.updates += 1;
        let info = UpdateInfo { nis: st.nis, fused: true, ..UpdateInfo::default() };
        // sample_time(j) by a signed conversion (one instruction; n < 2⁶², check_restored)
        let t_j = self.t_start + (j as i64) as f64 * Ts;
        let period = self.metrics.push(t_j, self.drive[s_j], st.x.0).is_some();
        if resync {
            A::resync(self);
            return Some(StepReport { info: Some(info), period });
        }
        // the slide (advance_present_explicit's formulas)
        let m = &self.model;
        let r = 1.0 / det;
        let (th_old, om_old) = (self.present.x[0], self.present.x[1]);
        let (xf0, xf1, g) = m.predict_explicit::<A>(th_old, om_old, self.e_present, v);
        let f = &self.phi;
        // M = G_in·Φ, Φ = M·G_out⁻¹ (G_out⁻¹ = [[a, −Ts], [−g′, 1]]/det)
        let (m00, m01) = (A::ma(Ts, f[(1, 0)], f[(0, 0)]), A::ma(Ts, f[(1, 1)], f[(0, 1)]));
        let (m10, m11) = (A::ma(g, f[(0, 0)], a * f[(1, 0)]), A::ma(g, f[(0, 1)], a * f[(1, 1)]));
        let f00 = A::ma(m00, a, -(m01 * gp)) * r;
        let f01 = A::ma(-m00, Ts, m01) * r;
        let f10 = A::ma(m10, a, -(m11 * gp)) * r;
        let f11 = A::ma(-m10, Ts, m11) * r;
        self.phi = Matrix2::new(f00, f01, f10, f11);
        // W = G_in·W·G_inᵀ + Q − Q_θ·(Φb)(Φb)ᵀ, b = [Ts²/2, Ts] (Eq. 84)
        let w = &self.w;
        let q = &m.Q;
        let (gw00, gw01, gw11) =
            propagate::<A>((w[(0, 0)], w[(0, 1)], w[(1, 1)]), Ts, g, a, (q[(0, 0)], q[(0, 1)], q[(1, 1)]));
        let hts = 0.5 * Ts * Ts;
        let (pb0, pb1) = (A::ma(f00, hts, f01 * Ts), A::ma(f10, hts, f11 * Ts));
        let qt = m.params.Q_theta;
        let (qb0, qb1) = (pb0 * qt, pb1 * qt);
        let w00 = A::ma(-qb0, pb0, gw00);
        let w01 = A::ma(-qb0, pb1, gw01);
        let w11 = A::ma(-qb1, pb1, gw11);
        self.w = Matrix2::new(w00, w01, w01, w11);
        // x = x_front + Φ·(x_j⁺ − ξ_j), P = Φ·P_j·Φᵀ + W
        let x = (xf0 + A::ma(f00, dx.0, f01 * dx.1), xf1 + A::ma(f10, dx.0, f11 * dx.1));
        let (a00, a01) = (A::ma(f00, p00, f01 * p01), A::ma(f00, p01, f01 * p11));
        let (a10, a11) = (A::ma(f10, p00, f11 * p01), A::ma(f10, p01, f11 * p11));
        let P00 = A::ma(a00, f00, A::ma(a01, f01, w00));
        let P01 = A::ma(a00, f10, A::ma(a01, f11, w01));
        let P11 = A::ma(a10, f10, A::ma(a11, f11, w11));
        self.e_present = m.kernel_moved::<A>(self.e_present, th_old, x.0);
        self.present = Estimate { x: Vector2::new(x.0, x.1), P: Matrix2::new(P00, P01, P01, P11) };
        self.jac[s_new] = g;
        self.since_sync += 1;
        Some(StepReport { info: Some(info), period })
    }

    /// [`resync_hot`](Self::resync_hot) with fused multiply-adds, compiled for AVX2 + FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn resync_fused(&mut self) {
        self.resync_hot::<Fused>()
    }

    /// The exact recomputation of the present estimate, Φ, W and the window's Jacobians
    /// (explicit Euler: [`Recursion`] over the window from the delayed posterior) with the
    /// multiply-adds of `A`; with [`Separate`] it is the general step's
    /// ([`ScannerFilter::resync_present_explicit`]).
    #[inline(always)]
    pub(super) fn resync_hot<A: MulAdd>(&mut self) {
        let m = self.model;
        let mut r = self.recursion_from_posterior();
        self.e_est = r.e;
        let start = self.window_start();
        let len = self.drive.len();
        let mut s = self.slot(start);
        for _ in start..self.n {
            self.jac[s] = r.step::<A>(&m, self.drive[s]);
            s = if s + 1 == len { 0 } else { s + 1 };
        }
        self.store_recursion(&r);
    }
}
