"""Case C identification from simulated experiments (SPEC §6.5; dissertation §5.4.2, §5.5.1-5.5.2).

What the estimator gets, and from where (never from the plant's parameters):
- J: the design value (Table 5.2, 'calculated using the dimensions of design parameter'); the
  one parameter taken from the design rather than a measurement, as in the dissertation.
- omega_n, zeta: a ring-down (drive swept down to 31.10 kHz, locked, then switched from AC to the
  23.76 V DC bias of Table 5.1, carrier off) measured by the reference instrument; fitted on the
  small-amplitude tail (|theta| < RD_SMALL) where the decay is linear. k_eff = J*omega_n^2 is the
  stiffness *under the bias*; the estimator's model writes the comb torque explicitly, so its
  k = k_eff - V_bias^2 * kappa_hat with kappa_hat = C0/theta0^2 of the identified Gaussian
  (mjcf/scanner_ch5/README.md, 'For the estimators'); b = 2*zeta*omega_n*J.
- the capacitance profile: Eq. 108, C_s(t) = int v_o1 dt / (R_f*V_bias) during the ring-down (the
  TIA output on the shared electrodes under the DC bias, DAQ noise added), paired with the
  reference angle; the reference's delay is found as the one that makes C(theta) single-valued
  (least Gaussian-fit residual) and its bias from the ring-down's rest level; Gaussian fit
  C0, theta0 (Eq. 105). The integration constant comes from a capacitance-meter reading of the
  electrodes at rest (Cb = C_meter - C0); only a_cir*Cb + b_cir enters the filters.
- a_cir, b_cir, delay: least squares y_cap = a_cir*C_hat(theta_ref(t - d)) + b_cir on the
  steady-state training sweep, d on a grid refined by a parabola (the circuit's phase delay).
- R: the residual variance of the lumped model on the training sweep (what the filters meet:
  circuit noise + profile mismatch + the lumped model's error); the zero-motion record's variance
  (the circuit noise alone) is reported beside it.
- Q_theta: the process noise that makes the EKF consistent on the training sweep: mean NIS = 1
  (bisection in log10 Q_theta). Table 5.2's 1e11 is reported beside it. (The covariance matching
  against the reference of case A, `identify_Q_cov`, has no root here; see there.)
- delay: the lumped fit's delay, then calibrated on the training sweep so that the EKF's mean
  phase against the reference's vanishes (`calibrate_delay`).

The reference instrument (the dissertation's PSD) is simulated: theta_psd(t) = theta(t - d_psd) +
bias + N(0, sigma_psd^2), with its own seed; the identification finds and removes d_psd and the
bias. Scoring uses MuJoCo's truth itself.
"""
import math

import numpy as np

from . import cosim as C
from ..plants import fit_ringdown
from .. import fmu_path
from ..instruments import Reference
from ..qsearch import log_bisect
from ..slave import Slave

#: our reference instrument (SPEC §7), on the record's grid t = k Ts from the record's start
PSD = Reference(delay=0.8e-6, bias=2e-4, noise=1e-4)
#: the estimators' prior at a start state taken from the corrected reference
P_INIT = dict(P_theta_init=(5 * PSD.noise) ** 2, P_omega_init=100.0 ** 2)
DAQ_SIGMA_VO1 = 0.5e-3        # V, noise of the TIA record in the ring-down
METER_SIGMA = 0.01e-12        # F, capacitance meter at rest
RD_SMALL = 0.012              # rad: the ring-down's linear tail
R_F = 17.86e3                 # Table 5.1 (the TIA's feedback resistor, a design value)
#: design value: the mirror's inertia, 'calculated using the dimensions of design parameter'
#: (Table 5.2). No experiment identifies J apart from k and b (a ring-down gives omega_n and zeta
#: only), so it is the one mechanical parameter the estimator takes from the design, as in the
#: dissertation; k and b are identified given it
J_DESIGN = 1.15e-14
#: Table 5.2 (the dissertation's identified values), printed beside ours
TABLE_5_2 = dict(J=J_DESIGN, k=1.10e-4, b=5.95e-12, Q_theta=1e11, theta0=0.2, C0=5.71e-12, Cb=9.79e-12,
                 a_cir=-0.3574e12, b_cir=6.3945, R=1.92e-4)


def psd(theta, seed, dt=C.TS):
    """The reference angle of a record theta (rows k at k dt): `PSD.measure`."""
    return PSD.measure(np.arange(len(theta)) * dt, theta, seed)


def corrected_ref(theta_psd, d_psd, bias, dt=C.TS):
    """The reference with its identified delay and bias removed: theta_c(t) = theta_psd(t + d) - bias."""
    return Reference.corrected(np.arange(len(theta_psd)) * dt, theta_psd, d_psd, bias)


def gauss(th, C0, th0, Cb):
    return C0 * np.exp(-(th / th0) ** 2) + Cb


def fit_gaussian(th, c, t=None):
    """Least squares c = C0 exp(-(th/th0)^2) + D (+ E*t when t is given: the drift of an integrated
    readout whose offset is unknown) in pF (conditioned); returns (C0, th0, D, rms, E)."""
    from scipy.optimize import least_squares
    cp = c * 1e12
    tt = None if t is None else (np.asarray(t) - t[0]) / max(t[-1] - t[0], 1e-300)

    def res(q):
        r = q[0] * np.exp(-(th / q[1]) ** 2) + q[2] - cp
        return r if tt is None else r + q[3] * tt
    best = None
    for w0 in (0.02, 0.05, 0.2):
        q0 = [cp.max() - cp.min(), w0, cp.min()] + ([] if tt is None else [0.0])
        r = least_squares(res, q0, x_scale='jac')
        if best is None or r.cost < best.cost:
            best = r
    q = best.x
    E = 0.0 if tt is None else q[3] * 1e-12 / max(t[-1] - t[0], 1e-300)
    return q[0] * 1e-12, abs(q[1]), q[2] * 1e-12, float(np.sqrt(np.mean(best.fun ** 2))) * 1e-12, E


# ---- experiments -----------------------------------------------------------------------------
def noise_record(duration=1e-3, settle=0.3e-3, seed=21, v_c0=C.V_CARRIER):
    """Zero-motion record: the AmdmCircuit with the mirror at rest (theta = omega = 0), drive off,
    carrier on; returns the y_cap samples after the filters settled."""
    n = int(round(duration / C.TS))
    y = np.empty(n)
    with Slave(fmu_path('AmdmCircuit'), 'noise', **C.circuit_params(v_c0=v_c0, seed=seed)) as s:
        vr = [s.vr['y_cap']]
        for k in range(n):
            s.fmu.doStep(currentCommunicationPoint=k * C.TS, communicationStepSize=C.TS)
            y[k] = s.fmu.getReal(vr)[0]
    return y[int(round(settle / C.TS)):]


def ringdown_experiment(duration=8e-3, plant_seed=3, seed=31):
    """Section 5.4.2: the climb ends locked at 31.10 kHz (carrier off), the drive switches to the
    23.76 V DC bias; the TIA output v_o1 (the AmdmCircuit's first node with V_c0 = 0, i.e. a DC
    transimpedance readout on the shared electrodes) and the reference angle are recorded."""
    rec = C.run_chain(duration, v_carrier=0.0, plant_seed=plant_seed, circuit=dict(V_c0=0.0, seed=seed),
                      hold_v=C.V_BIAS_RINGDOWN)
    rng = np.random.default_rng(seed)
    rec['v_o1_daq'] = rec['v_o1'] + rng.normal(0.0, DAQ_SIGMA_VO1, len(rec['t']))
    rec['theta_psd'] = psd(rec['theta'], seed + 1)
    c_rest = C.climb(0.0, plant_seed)[4]
    rec['c_meter'] = c_rest + rng.normal(0.0, METER_SIGMA)
    return rec


def steady_experiment(duration, plant_seed, seed, estimators=(), est_start=0.0, sweep_rate=2.5e3, v_carrier=C.V_CARRIER):
    """The steady-state sweep: 0-60 V from 31.10 kHz upward at sweep_rate [Hz/s] (2.5 Hz/ms: the
    band 31.10 -> 31.15 kHz in 20 ms), carrier 6 V at 500 kHz, y_cap sampled at 10 MHz; the reference
    angle recorded beside it. estimators: as case_c.cosim.run_chain."""
    knots = ((0.0, C.BAND[0]), (duration, C.BAND[0] + sweep_rate * duration))
    rec = C.run_chain(duration, knots=knots, v_carrier=v_carrier, plant_seed=plant_seed, circuit=dict(seed=seed),
                      estimators=estimators, est_start=est_start)
    rec['theta_psd'] = psd(rec['theta'], seed + 1)
    return rec


# ---- identification steps --------------------------------------------------------------------
def identify_ringdown(rd, J=J_DESIGN, skip=20e-6, cap_window=3e-3):
    """omega_n, zeta (linear tail), the reference's bias and delay, and the Gaussian profile."""
    t = rd['t'] - rd['t'][0]
    th = rd['theta_psd']
    env = np.abs(th - np.median(th))
    # the linear tail: from where a running max of |theta| stays below RD_SMALL
    w = int(round(1.0 / 15.4e3 / C.TS))
    runmax = np.array([env[i:i + w].max() for i in range(0, len(env) - w, w)])
    if not (runmax < RD_SMALL).any():
        raise RuntimeError(f'(ring-down) the oscillation never decays below {RD_SMALL} rad in the {t[-1] * 1e3:.1f} ms '
                           f'record (its smallest period maximum {runmax.min():.3g} rad): no linear tail to fit the '
                           'resonance and damping on')
    first = int(np.argmax(runmax < RD_SMALL)) * w
    if len(t) - first < 20 * w:
        raise RuntimeError(f'(ring-down) only {(len(t) - first) // w} periods below {RD_SMALL} rad at the end of the '
                           f'record: too few to fit the resonance and damping on')
    fit = fit_ringdown(t[first:], th[first:])
    bias = fit['c']
    wn = 2 * math.pi * fit['f_n']
    # the capacitance from the TIA record (Eq. 108), after the switching transient; sampled by the
    # ring-down DAQ at 1 MHz (section 5.4.1), integrated by the trapezoid rule at 10 MHz before it
    i0 = int(round(skip / C.TS))
    i1 = i0 + int(round(cap_window / C.TS))
    v = rd['v_o1_daq'][i0:i1]
    dC_full = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))]) * C.TS / (R_F * C.V_BIAS_RINGDOWN)
    dec = int(round(1e-6 / C.TS))
    dC = dC_full[::dec]
    tc = t[i0:i1][::dec]

    def cap_fit(d):
        thc = corrected_ref(th, max(d, 0.0), bias)[i0:i1][::dec]
        return thc, fit_gaussian(thc, dC, tc)
    grid = np.arange(0.0, 3.01e-6, 0.1e-6)
    rs = [cap_fit(d)[1][3] for d in grid]
    j = int(np.argmin(rs))
    d_psd = grid[j]
    if 0 < j < len(grid) - 1:
        den = rs[j - 1] - 2 * rs[j] + rs[j + 1]
        if den > 0:
            d_psd += 0.5 * 0.1e-6 * (rs[j - 1] - rs[j + 1]) / den
    thc, (C0, th0, D, rms, E) = cap_fit(d_psd)
    Cb = rd['c_meter'] - C0
    k_eff = J * wn * wn
    kappa = C0 / th0 ** 2
    return dict(J=J, f_n_bias=fit['f_n'], zeta_bias=fit['zeta'], k_eff=k_eff, kappa=kappa,
                k=k_eff - C.V_BIAS_RINGDOWN ** 2 * kappa, b=2 * fit['zeta'] * wn * J,
                psd_bias=bias, psd_delay=d_psd, C0=C0, theta0=th0, Cb=Cb, cap_fit_rms=rms,
                cap_theta_range=float(np.max(np.abs(thc))), ringdown_tail_from=float(t[first]),
                cap_drift=E, _cap=(thc, dC - D - E * (tc - tc[0]) + Cb))


def identify_lumped(rec, prof, d_psd, bias, i0, i1, y=None, grid=np.arange(5e-6, 30e-6, 0.1e-6)):
    """a_cir, b_cir and the delay from a steady-state record (rows i0:i1): least squares
    y = a*C_hat(theta_c(t - d)) + b over a delay grid, refined by a parabola. Returns dict."""
    y = rec['y'] if y is None else y
    thc = corrected_ref(rec['theta_psd'], d_psd, bias)
    t = np.arange(len(thc)) * C.TS
    yy = y[i0:i1]

    def fit(d):
        th = np.interp(t[i0:i1] - d, t, thc)
        c = gauss(th, prof['C0'], prof['theta0'], prof['Cb']) * 1e12
        A = np.column_stack([c, np.ones_like(c)])
        coef, *_ = np.linalg.lstsq(A, yy, rcond=None)
        r = yy - A @ coef
        return float(np.sqrt(np.mean(r ** 2))), coef[0] * 1e12, coef[1]
    rs = [fit(d)[0] for d in grid]
    j = int(np.argmin(rs))
    d = grid[j]
    if 0 < j < len(grid) - 1:
        den = rs[j - 1] - 2 * rs[j] + rs[j + 1]
        if den > 0:
            d += 0.5 * (grid[1] - grid[0]) * (rs[j - 1] - rs[j + 1]) / den
    rms, a, b = fit(d)
    return dict(a_cir=a, b_cir=b, delay=d, lumped_fit_rms=rms)


def initial_state(rec, k, d_psd, bias, sign=1.0, half=20):
    """theta, omega at row k from the corrected reference: a quadratic through the 2*half + 1
    samples of the corrected reference ending at row k - d_psd/Ts (it uses the reference's samples up
    to row k only: causal), extrapolated to row k."""
    thc = corrected_ref(rec['theta_psd'], d_psd, bias)
    lag = int(math.ceil(d_psd / C.TS))
    sl = slice(max(k - 2 * half - lag, 0), k - lag + 1)
    tt = (np.arange(len(thc))[sl] - k) * C.TS
    c = np.polyfit(tt, thc[sl], 2)
    return sign * float(c[2]), sign * float(c[1])


def estimator_params(ident, filter_kind, Q_theta=None, **kw):
    p = dict(J=ident['J'], k=ident['k'], b=ident['b'], C0=ident['C0'], theta0=ident['theta0'], Cb=ident['Cb'],
             a_cir=ident['a_cir'], b_cir=ident['b_cir'], R=ident['R'], delay=ident['delay'],
             Q_theta=ident['Q_theta'] if Q_theta is None else Q_theta, filter=filter_kind, euler=ident.get('euler', 1))
    p.update(kw)
    return p


def identify_Q_cov(rec, ident, i0, i1, bounds=(9.0, 17.0), iters=8, decimate=1, y=None, skip=0.5e-3):
    """Q_theta by covariance matching against the reference (SPEC 4.6's rule, as case A's
    identify_Q): the EKF's predicted variance P_theta of its output theta (the estimate at t_{k+1},
    predicted over the delay) equals its realised squared error against the corrected reference
    minus the reference's noise variance, mean over the training rows after `skip`; bisection in
    log10 Q_theta. Returns (Q_theta, [(log10 Q, gap, rms error)]). Measured on case C's training
    sweeps: no root in 1e9..1e17 (the realised error stays above P_theta: the error is dominated by
    the profile mismatch, which no Q makes white), so `identify` uses the NIS rule by default."""
    thc = corrected_ref(rec['theta_psd'], ident['psd_delay'], ident['psd_bias'])
    th0, om0 = initial_state(rec, i0, ident['psd_delay'], ident['psd_bias'])
    P0 = dict(theta_init=th0, omega_init=om0, **P_INIT)
    n_skip = int(round(skip / (decimate * C.TS)))

    def gap(lq):
        r = C.replay(rec, estimator_params(ident, 1, 10 ** lq, **P0), i0, i1, decimate=decimate, y=y)
        nxt = np.minimum(r['idx'] + decimate, len(thc) - 1)
        e2 = (r['theta'] - thc[nxt])[n_skip:] ** 2
        mse = float(np.mean(e2)) - PSD.noise ** 2
        return float(np.mean(r['P_theta'][n_skip:])) - mse, math.sqrt(max(mse, 0.0))
    glo = gap(bounds[0])[0]
    lq, trace = log_bisect(gap, bounds, iters, lambda v: (v[0] > 0) == (glo > 0))
    return 10 ** lq, trace


def identify_Q(rec, ident, i0, i1, bounds=(9.0, 17.0), iters=8, decimate=1, y=None):
    """Q_theta with mean NIS = 1 for the EKF over the second half of the training rows i0:i1."""
    th0, om0 = initial_state(rec, i0, ident['psd_delay'], ident['psd_bias'])
    P0 = dict(theta_init=th0, omega_init=om0, **P_INIT)
    # the estimator's theta_ref input (its reference period metrics, not read here) is the
    # corrected reference, never the plant's truth
    thc = corrected_ref(rec['theta_psd'], ident['psd_delay'], ident['psd_bias'])

    def mean_nis(lq):
        try:
            r = C.replay(rec, estimator_params(ident, 1, 10 ** lq, **P0), i0, i1, theta_ref=thc, decimate=decimate, y=y)
        except C.FMICallException:
            return (math.inf,)  # the filter diverged (a refused step): not consistent at this Q
        nis = r['nis'][len(r['nis']) // 2:]
        return (float(np.mean(nis)),)
    lq, trace = log_bisect(mean_nis, bounds, iters, lambda v: v[0] > 1.0)
    return 10 ** lq, trace


def calibrate_delay(rec, ident, i0, i1, step=0.2e-6, skip=0.5e-3, decimate=1, y=None):
    """The circuit's delay calibrated from steady state (section 6.5): the EKF on the training rows
    with the lumped fit's delay d and with d + step; the mean phase error of its periods against the
    periods of the corrected reference (computed by the FMU from theta_ref) is linear in the delay
    near d; the delay where it vanishes is returned with the two measured biases and the slope as a
    fraction of a pure time shift's (1: the estimate follows the measurement's timing; near 0: its model)."""
    thc = corrected_ref(rec['theta_psd'], ident['psd_delay'], ident['psd_bias'])
    th0, om0 = initial_state(rec, i0, ident['psd_delay'], ident['psd_bias'])
    P0 = dict(theta_init=th0, omega_init=om0, **P_INIT)
    t_from = rec['t'][i0] + skip

    def bias(d):
        r = C.replay(rec, estimator_params(ident, 1, delay=d, **P0), i0, i1, theta_ref=thc, decimate=decimate, y=y)
        s = C._score_periods(r['periods'], r['ref_periods'], t_from, rec['t'][i1 - 1], float('nan'), float('nan'))
        return s['phase_bias_deg']
    d0 = ident['delay']
    b0, b1 = bias(d0), bias(d0 + step)
    slope = (b1 - b0) / step
    d = d0 - b0 / slope if slope != 0 and math.isfinite(slope) else d0
    # a pure time shift of the estimate moves its phase by -360 deg per motion period of delay
    follow = float(-slope * (2.0 / C.band()[0]) / 360.0)
    return float(d), b0, b1, follow


def identify(train, rd, noise_y, settle=0.3e-3, decimate=1, y=None, q_iters=8, euler=1, ringdown=None, q_rule='nis',
             delay_start=None):
    """The whole identification (dict of the estimator's parameters and the diagnostics).
    y: another readout of the training sweep (the bypass); decimate: a slower DAQ (Ts = decimate*1e-7);
    ringdown: a previous identify_ringdown result to reuse; delay_start: the delay at which Q_theta
    is identified instead of the lumped fit's (a delay already calibrated on this readout by
    another filter variant: the lumped fit's delay can be far enough off for the Q rule to lose its
    root — a filter whose Q sits on a bound follows its model rather than the measurement, and the
    calibration's phase-vs-delay slope then collapses; 'delay_cal_follow' reports that slope as a
    fraction of a pure time shift's)."""
    ident = dict(ringdown) if ringdown is not None else identify_ringdown(rd)
    i0 = int(round(settle / C.TS))
    i1 = len(train['t'])
    ident.update(identify_lumped(train, ident, ident['psd_delay'], ident['psd_bias'], i0, i1, y=y))
    # R: the circuit noise of the zero-motion record, and the variance the filters meet — the
    # residual of the lumped model on the training sweep (circuit noise + profile mismatch +
    # the lumped model's own error + reference noise); the filters use the latter
    ident['R_noise'] = float(np.var(noise_y))
    ident['R'] = max(ident['lumped_fit_rms'] ** 2, ident['R_noise'])
    ident['euler'] = euler
    ident['delay_lumped'] = ident['delay']
    if delay_start is not None:
        ident['delay'] = float(delay_start)
    if q_rule == 'nis':
        q, trace = identify_Q(train, ident, i0, i1, iters=q_iters, decimate=decimate, y=y)
    else:
        q, trace = identify_Q_cov(train, ident, i0, i1, iters=q_iters, decimate=decimate, y=y)
    ident['Q_rule'] = q_rule
    ident['Q_theta'] = q
    ident['Q_trace'] = trace
    ident['Q_at_bound'] = q_bound_hit(trace) if q_rule == 'nis' else ''
    d_q = ident['delay']
    (ident['delay'], ident['delay_cal_bias0'], ident['delay_cal_bias1'],
     ident['delay_cal_follow']) = calibrate_delay(train, ident, i0, i1, decimate=decimate, y=y)
    ident['delay_Q_at'] = d_q
    return ident


def q_bound_hit(trace):
    """'lower' / 'upper' when identify_Q's bisection (target mean NIS = 1) never crossed its
    target: every step moved the same way and the result sits at that bound of the bracket (mean
    NIS below 1 down to the lower bound: the filter's innovations are smaller than R at any Q in
    the bracket); else ''."""
    above = [t[1] > 1.0 for t in trace]
    if trace and all(above):
        return 'upper'
    if trace and not any(above):
        return 'lower'
    return ''


def truth_profile_mismatch(ident, theta_max):
    """The Gaussian fit against the plant's truth profile over |theta| <= theta_max: rms and max
    of C_hat - C_true [F] (the capacitance offset removed: only shape enters a_cir*C + b_cir)."""
    p = C.truth_profile()
    th = np.linspace(-theta_max, theta_max, 801)
    ct = np.array([p.c(x) for x in th])
    ch = gauss(th, ident['C0'], ident['theta0'], ident['Cb'])
    d = ch - ct
    d0 = d - d.mean()
    return dict(rms_abs=float(np.sqrt(np.mean(d ** 2))), rms_shape=float(np.sqrt(np.mean(d0 ** 2))),
                max_shape=float(np.max(np.abs(d0))), theta_max=theta_max, theta=th, c_true=ct, c_hat=ch)
