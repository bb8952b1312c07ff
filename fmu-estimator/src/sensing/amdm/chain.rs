//! AMDM chain of case C: the chain, per internal sample (what [`AmdmChain::advance`] computes).
//!
//! ```text
//! V(τ)     = V_dr(τ) + V_c0·sin(ω_c·τ)                               (94), (96)
//! dV/dτ    = dV_dr/dτ + V_c0·ω_c·cos(ω_c·τ)
//! V_o1     = R_f·d[V·(C_s + C_p)]/dτ
//!          = R_f·(dV/dτ·(C_s + C_p) + V·(dC_s/dθ)·ω)                  (92), (93)
//! V_o2     = HPF(V_o1)              (or V_o1 with the high-pass bypassed)   (99)
//! V_o3     = a_d·V_o2 + b_d·V_o2²                                     (100)
//! y        = lp_gain·LPF(V_o3) + v_offset                              (103)
//! ```
//!
//! Everything is analytic — dV/dτ and dC_s/dτ = C_s'(θ)·ω come from their closed forms, nothing
//! is differentiated numerically. C_s and C_s' come from a closure, so any profile (the
//! estimator's Gaussian, Eq. 105, or a richer truth profile, SPEC §6.1/§7) can be plugged in.
//!
//! **Internal grid.** The chain runs at `f_internal` (≥ 20 MHz: 40 samples per carrier period,
//! so the square law's 2·f_c = 1 MHz product is still 10× below Nyquist) on the absolute grid
//! τ_j = j/f_internal, j an integer counter. A communication step (t_k, t_k + h] processes the
//! grid points inside it (boundary tolerance 1e-9 of a sample, so t = n·h lands exactly) with
//! the inputs extrapolated as SPEC §3.3 requires:
//!
//! ```text
//! θ(τ) = θ_k + ω_k·(τ − t_k),   ω(τ) = ω_k,   V_dr(τ) = v_k + dv_k·(τ − t_k)
//! ```
//!
//! (holding θ and V_dr constant would make d(V·C)/dt a train of impulses at the step rate).
//! Because the grid is absolute, two runs with different h produce their outputs at the same
//! instants from the same filter recursion; they differ only through the extrapolation
//! error, which is O(h²) (see the step-size test). The carrier phase is computed from the
//! integer counter, ω_c·τ_j = 2π·frac(j·f_c/f_internal), so it never drifts.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use super::params::design_filters;
use super::AmdmParams;
use crate::sensing::filters::Sos;

/// Boundary tolerance of the internal grid, as a fraction of one internal sample.
const GRID_TOL: f64 = 1e-9;

/// Two steps are contiguous (the charge-conserving hold joins them) when one starts within
/// this fraction of an internal sample of where the previous one ended (a master's
/// accumulated time t += h drifts by a few ulp).
const JOIN_TOL: f64 = 1e-3;

/// The carrier phasor is re-evaluated exactly whenever j is a multiple of this, and rotated by
/// the exact per-sample increment in between (a deterministic function of j only).
const CARRIER_RESYNC: i64 = 64;

/// Node voltages of Fig. 5.2 at one internal sample \[V\].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Nodes {
    /// TIA output V_o1 (Eq. 92–93).
    pub v_o1: f64,
    /// High-pass output V_o2 (Eq. 99).
    pub v_o2: f64,
    /// Square-law detector output V_o3 (Eq. 100).
    pub v_o3: f64,
    /// Chain output y_cap = lp_gain·LPF(V_o3) + v_offset (Eq. 103).
    pub y: f64,
}

/// The AMDM chain with its state (filters, internal sample counter, latest nodes). Part of an
/// FMU's saved state (serde).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AmdmChain {
    pub(super) p: AmdmParams,
    pub(super) hp: Sos,
    pub(super) lp: Sos,
    /// Index j of the last processed internal sample (valid when `started`).
    pub(super) k: i64,
    pub(super) started: bool,
    pub(super) nodes: Nodes,
    /// End time and charge V·(C_s + C_p) of the previous step's extrapolated path (the
    /// charge-conserving hold, [`AmdmChain::advance`]); `None` before the first step.
    pub(super) q_end: Option<(f64, f64)>,
    /// (t_k, ω_k, dv_k) of the previous step's inputs (the second-order extrapolation).
    pub(super) prev_in: Option<(f64, f64, f64)>,
    /// Carrier phasor (sin, cos)(ω_c·τ_k) at the last processed sample.
    pub(super) car: (f64, f64),
    /// Per-sample carrier rotation (sin, cos)(2π·f_c/f_internal).
    pub(super) rot: (f64, f64),
    /// f_c and f_internal as integers when both are whole numbers of Hz below 2^53 (then the
    /// carrier phase is reduced exactly in integer arithmetic), else 0.
    pub(super) fc_int: u64,
    pub(super) fi_int: u64,
}

/// `f` as an integer if it is a whole number in (0, 2^53), else 0.
fn whole_hz(f: f64) -> u64 {
    if f > 0.0 && f < 9.007_199_254_740_992e15 && f.fract() == 0.0 {
        f as u64
    } else {
        0
    }
}

impl AmdmChain {
    /// Builds the chain (filters designed at f_internal) after [`AmdmParams::validate`].
    pub fn new(p: &AmdmParams) -> Result<Self, String> {
        p.validate()?;
        let (hp, lp) = design_filters(p)?;
        Ok(AmdmChain {
            p: p.clone(),
            hp,
            lp,
            k: 0,
            started: false,
            nodes: Nodes::default(),
            q_end: None,
            prev_in: None,
            car: (0.0, 1.0),
            rot: (2.0 * PI * p.f_c / p.f_internal).sin_cos(),
            fc_int: if whole_hz(p.f_internal) > 0 { whole_hz(p.f_c) } else { 0 },
            fi_int: if whole_hz(p.f_c) > 0 { whole_hz(p.f_internal) } else { 0 },
        })
    }

    /// Back to the freshly built state: filters at rest, no sample processed, nodes zero.
    pub fn reset(&mut self) {
        self.hp.reset();
        self.lp.reset();
        self.k = 0;
        self.started = false;
        self.nodes = Nodes::default();
        self.q_end = None;
        self.prev_in = None;
        self.car = (0.0, 1.0);
    }

    /// The parameters the chain was built with.
    pub fn params(&self) -> &AmdmParams {
        &self.p
    }

    /// Node values at the last processed internal sample (zero before the first one).
    pub fn nodes(&self) -> Nodes {
        self.nodes
    }

    /// A chain read back from untrusted bytes (an FMU state), against `fresh` (the chain built
    /// from the same parameters) at instance time `now`: the same parameters, filter designs
    /// and carrier constants; a finite filter state and nodes; a unit carrier phasor; and an
    /// internal grid index that agrees with `now` (the last processed sample is the last one
    /// at or before `now`, ±1 for the rounding of a master's time), with the charge-conserving
    /// hold's and the second-order terms' times at and before `now`. A chain that has not
    /// stepped must be `fresh` itself.
    pub fn check_restored(&self, fresh: &AmdmChain, now: f64) -> Result<(), String> {
        use mems_core::state_check::{all_finite, ensure, finite, same};
        same("the AMDM parameters", &self.p, &fresh.p)?;
        self.hp.check_restored("high-pass", &fresh.hp)?;
        self.lp.check_restored("low-pass", &fresh.lp)?;
        same("the carrier rotation", &self.rot, &fresh.rot)?;
        same("the integer carrier frequencies", &(self.fc_int, self.fi_int), &(fresh.fc_int, fresh.fi_int))?;
        if !self.started {
            let mut reset = fresh.clone();
            reset.reset();
            return ensure(*self == reset, || "the AMDM chain has not stepped but is not at rest".into());
        }
        let n = &self.nodes;
        all_finite("the AMDM nodes", &[n.v_o1, n.v_o2, n.v_o3, n.y])?;
        let (cs, cc) = self.car;
        ensure(cs.is_finite() && cc.is_finite() && (cs * cs + cc * cc - 1.0).abs() <= 1e-9, || {
            format!("the carrier phasor ({cs:e}, {cc:e}) is not a unit phasor")
        })?;
        let fi = self.p.f_internal;
        let j_now = (now * fi + GRID_TOL).floor();
        ensure(j_now.abs() < 9e15 && (self.k as f64 - j_now).abs() <= 1.0, || {
            format!(
                "the AMDM grid index {} does not agree with the instance time {now:?} s (index {j_now} at {fi:e} Hz)",
                self.k
            )
        })?;
        let Some((t_e, q)) = self.q_end else {
            return Err("a stepped AMDM chain holds no end charge".into());
        };
        finite("the end charge", q)?;
        ensure((t_e - now).abs() <= JOIN_TOL / fi + 1e-9 * now.abs(), || {
            format!("the end time of the last step {t_e:?} s is not the instance time {now:?} s")
        })?;
        let Some((t_p, w_p, dv_p)) = self.prev_in else {
            return Err("a stepped AMDM chain holds no previous inputs".into());
        };
        all_finite("the previous inputs", &[w_p, dv_p])?;
        ensure(t_p.is_finite() && t_p <= t_e, || {
            format!("the previous step's start {t_p:?} s is after its end {t_e:?} s")
        })
    }

    /// Index j and time j/f_internal of the last processed internal sample.
    pub fn last_sample(&self) -> Option<(i64, f64)> {
        if self.started {
            Some((self.k, self.k as f64 / self.p.f_internal))
        } else {
            None
        }
    }

    /// Exact carrier phasor (sin, cos)(2π·frac(j·f_c/f_internal)): the fractional cycle is
    /// reduced in exact integer arithmetic for whole-Hz frequencies (so the phase error does
    /// not grow with t), else from (j·f_c)/f_internal in f64 (exact product up to j·f_c < 2^53).
    pub(super) fn carrier_exact(&self, j: i64) -> (f64, f64) {
        let frac = if self.fi_int > 0 {
            let rem = (i128::from(j) * i128::from(self.fc_int)).rem_euclid(i128::from(self.fi_int));
            rem as f64 / self.fi_int as f64
        } else {
            let cyc = (j as f64 * self.p.f_c) / self.p.f_internal;
            cyc - cyc.floor()
        };
        (2.0 * PI * frac).sin_cos()
    }

    /// Advances over the communication step (t_k, t_k + h]: processes every internal sample
    /// τ_j = j/f_internal with t_k < τ_j ≤ t_k + h (tolerance 1e-9 of a sample) using the
    /// extrapolated inputs θ(τ) = θ_k + ω_k·s, ω = ω_k, V_dr(τ) = v_k + dv_k·s, dV_dr/dτ = dv_k
    /// (s = τ − t_k; `input_order` 1, SPEC §3.3), and returns the nodes at the last internal
    /// sample ≤ t_k + h. `cap(θ)` returns (C_s \[F\], dC_s/dθ \[F/rad\]).
    ///
    /// **Second-order extrapolation** (`input_order` 2). With ω held at ω_k the node V_o1 at
    /// the end of a step, R_f·V·C_s'·ω_k, carries the rate of t_k at t_k + h: the motion current
    /// lags by h in its ω factor (an error −R_f·V·C_s'·θ̈·h, 1 % of the current at 15.5 kHz and
    /// h = 0.1 µs), which in the ring-down of Eq. 108 biases the capacitance integrated from the
    /// sampled V_o1 by a drift and a ≈ 30 ns shift against θ. Order 2 estimates θ̈ ≈ (ω_k −
    /// ω_{k−1})/(t_k − t_{k−1}) and V̈_dr from the dv inputs of the previous contiguous step and
    /// extrapolates θ(τ) = θ_k + ω_k·s + ½θ̈·s², ω(τ) = ω_k + θ̈·s (and V_dr alike): the error
    /// becomes O(h²). The first step, and a step after a gap, fall back to order 1.
    ///
    /// **Charge-conserving hold** (both orders). The extrapolated path of a step does not end
    /// at the θ_{k+1} the next step starts from (order 1: they differ by ½·θ̈·h²), and likewise
    /// for V_dr, so the drive-side charge Q_dr = V_dr·(C_s + C_p) jumps at every communication
    /// point. The derivative of the path alone never sees those jumps: ∫V_o1 dτ would drift
    /// from R_f·ΔQ by (h/2)·R_f·∫(V_dr·C_s'·θ̈ + V̈_dr·C_t) dτ, which does not average out
    /// (C_s'·θ̈ ≥ 0 for a profile peaked at θ = 0). So the jump ΔQ_dr found at the start of a
    /// step (when it starts where the previous one ended) is spread over the step as the
    /// constant current ΔQ_dr/h added to V_o1/R_f: ∫V_o1 dτ then telescopes to R_f·ΔQ over
    /// contiguous steps up to the carrier's share of the jumps, V_c·ΔC_s, which oscillates at
    /// f_c and has no mean (it is left out: held over a step it would distort the carrier band
    /// at long steps). Each jump is released one step late; two profile evaluations per step.
    ///
    /// Samples are counted, not re-derived from t_k: a step that starts (by rounding of a
    /// master's accumulated time) a hair after an unprocessed grid point still processes it,
    /// and no grid point is processed twice. A forward jump of more than one sample beyond the
    /// last processed one (a master that skipped time) restarts the counting at t_k; a step
    /// ending before the last processed sample processes nothing and returns the last nodes
    /// (as does a non-finite t_k or h). No allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn advance<F: Fn(f64) -> (f64, f64)>(
        &mut self,
        t_k: f64,
        h: f64,
        theta_k: f64,
        omega_k: f64,
        v_k: f64,
        dv_k: f64,
        cap: &F,
    ) -> Nodes {
        let fi = self.p.f_internal;
        if !(t_k.is_finite() && h.is_finite() && self.grid_exact_at(t_k) && self.grid_exact_at(t_k + h)) {
            return self.nodes;
        }
        let j_first_t = ((t_k * fi + GRID_TOL).floor() as i64).saturating_add(1);
        let j_end = ((t_k + h) * fi + GRID_TOL).floor() as i64;
        // so a step never processes more samples than its own length holds (plus the one a
        // rounded start may have left): an index behind t_k restarts the counting
        if !self.started || j_first_t > self.k.saturating_add(2) {
            self.k = j_first_t - 1;
            self.started = true;
            self.car = self.carrier_exact(self.k);
        }
        let (v_c0, w_c, r_f, c_p) = (self.p.v_c0, 2.0 * PI * self.p.f_c, self.p.r_f, self.p.c_p);
        let (a_d, b_d, g, off) = (self.p.a_d, self.p.b_d, self.p.lp_gain, self.p.v_offset);
        let bypass = self.p.hp_bypass;
        let (rs, rc) = self.rot;
        let contiguous = matches!(self.q_end, Some((t_e, _)) if (t_e - t_k).abs() <= JOIN_TOL / fi);
        // Second-order terms θ̈, V̈_dr from the previous inputs (input_order 2, contiguous steps).
        let (acc, vdd) = match self.prev_in {
            Some((t_p, w_p, dv_p)) if self.p.input_order == 2 && contiguous && t_k > t_p => {
                ((omega_k - w_p) / (t_k - t_p), (dv_k - dv_p) / (t_k - t_p))
            }
            _ => (0.0, 0.0),
        };
        self.prev_in = Some((t_k, omega_k, dv_k));
        // Charge-conserving hold (doc above): the jump of Q_dr at t_k, spread over this step.
        let q_start = v_k * (cap(theta_k).0 + c_p);
        let i_jump = match self.q_end {
            Some((_, q_e)) if h > 0.0 && contiguous => (q_start - q_e) / h,
            _ => 0.0,
        };
        let t_e = t_k + h;
        let theta_e = theta_k + (omega_k + 0.5 * acc * h) * h;
        let v_e = v_k + (dv_k + 0.5 * vdd * h) * h;
        self.q_end = Some((t_e, v_e * (cap(theta_e).0 + c_p)));
        // a range, not `j += 1` up to `j_end`: at i64::MAX that would wrap and never end
        for j in self.k.saturating_add(1)..=j_end {
            let tau = j as f64 / fi;
            let s = tau - t_k;
            // Carrier phasor at j: exact at multiples of CARRIER_RESYNC, else rotated from j − 1.
            let (cs, cc) = if j % CARRIER_RESYNC == 0 {
                self.carrier_exact(j)
            } else {
                let (ps, pc) = self.car;
                (ps * rc + pc * rs, pc * rc - ps * rs)
            };
            self.car = (cs, cc);
            let omega = omega_k + acc * s;
            let theta = theta_k + (omega_k + 0.5 * acc * s) * s;
            let v = v_k + (dv_k + 0.5 * vdd * s) * s + v_c0 * cs; // (94)
            let dv = dv_k + vdd * s + v_c0 * w_c * cc;
            let (c_s, dc_s) = cap(theta);
            let v_o1 = r_f * (dv * (c_s + c_p) + v * dc_s * omega + i_jump); // (93)
            let v_o2 = if bypass { v_o1 } else { self.hp.process(v_o1) }; // (99)
            let v_o3 = a_d * v_o2 + b_d * v_o2 * v_o2; // (100)
            let y = g * self.lp.process(v_o3) + off; // (103)
            self.nodes = Nodes { v_o1, v_o2, v_o3, y };
            self.k = j;
        }
        self.nodes
    }

    /// Whether a step ending at `t_end` keeps the internal grid exact: `t_end·f_internal` below
    /// 2^53 (4.5e8 s at 20 MHz), so that each grid index is an exact integer in f64 and
    /// fits i64. Beyond it [`AmdmChain::advance`] would compute garbage indices.
    pub fn grid_exact_at(&self, t_end: f64) -> bool {
        (t_end.abs() * self.p.f_internal) < 9.007_199_254_740_992e15
    }
}
