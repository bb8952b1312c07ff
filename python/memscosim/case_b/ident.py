"""Case B identification from simulated experiments only (SPEC §5.1-5.5, dissertation §4.4.2).

Inputs are records of the coupled chain (`case_b.cosim.run_trial`: MicroScannerPlant ->
CombSensor, estimators off) and their simulated PSD reference. The plant's and sensor's true
parameters are never read here (`TRUTH_FOR_REPORT` is printed beside the identified values only).

Steps (each a function):
  (a) `identify_noise`: a zero-input record (mirror at rest, bias on): R_cap = var(y_cap), and the
      DOG detection floor = FLOOR_K standard deviations of the detector's response to it;
  (b) `identify_ringdown`: the free decay of the PSD reference after the cut fitted with
      c + A e^{-sigma t} cos(omega_d t + phi) (linear viscous damping, [67]) -> omega_n, zeta and
      the PSD offset (bias);
  (c) `identify_delay`: C_s(t) = -int y_cap dt / (R_s V_bias) (Eq. 73) against theta_PSD(t + d):
      the d that lets one smooth function of the angle (an even+odd polynomial and a drift)
      explain C_s best, refined by a parabola;
  (d) `identify_profile`: the Gaussian C0 exp(-((theta - c)/theta0)^2) + Cb + drift fitted to
      C_s(t) vs the delay-corrected reference; theta_th as the mean reference angle at the
      peaks of C_s(t) (section 4.4.2);
  (e) `detection_errors` / `identify_R_theta_th`: the estimator FMU's detections on the training
      records against the reference: e_t,th, e_theta,th, R_theta_th = mean(e_theta,th^2)
      (bias included);
  (f) `identify_Q`: Q_omega by the plain EKF's theta RMSE against the reference over a grid.
Training records and test records are disjoint trials (`TRAIN_TRIALS`).
"""
import json
import math
import os

import numpy as np

from .. import RESULTS, identification
from . import cosim as C
from ..instruments import Reference
from ..plants import fit_ringdown

TRAIN_TRIALS = (101, 102, 103)
FLOOR_K = 5.0
Q_GRID = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1)
#: sigma_DOG candidates [samples] (the dissertation's sweep reaches 45; w = 400 throughout)
SIGMA_GRID = (15.0, 30.0, 45.0)
FIT_WINDOW = 40e-3          # the high-SNR first half of the record is used for the profile
#: design values: what the estimator takes from the device's design because no experiment of ours
#: identifies it (named here, never read from the simulated sensor or plant, and never left to the
#: FMU's start values):
#:   R_s, V_bias    the sensing circuit's known components (Table 4.2: 10 MOhm, 10 V), the gain of
#:                  Eq. 73 that turns the integrated y_cap into C_s;
#:   Cb             the sensing capacitance's bias: Eq. 73 gives C_s only up to a constant, and the
#:                  estimator uses dC_s/dtheta alone (y_cap = -R_s V_bias dC_s/dtheta omega);
#:   J, Cdr0, theta0_dr  the inertia and the drive capacitance (SPEC 5.1's feasible point,
#:                  mjcf/scanner_ch4/README.md): they enter only the drive torque, which is zero
#:                  after the cut (V_dr = 0), where the estimator runs.
DESIGN = dict(R_s=10e6, V_bias=10.0, Cb=5e-12, J=1e-12, Cdr0=3e-11, theta0_dr=0.2)
#: sigma_DOG [samples] of Table 4.2: the detector's width while the Q_omega grid runs (hybrid =
#: false there: no detection is fused), before `identify` chooses sigma_DOG from SIGMA_GRID
DOG_SIGMA_TABLE_4_2 = 15.0
def gain_slope(sensor):
    """d(y_cap/omega)/dtheta at theta_th [V s/rad^2]: the one property of the comb that a Gaussian
    fitted to any truth can be compared on (Gaussian 2 R_s V_bias C0/theta0^2; logistic gain of
    Eq. 74 N_g N_theta/4)."""
    if sensor['profile'] == 2:
        return 0.25 * sensor['N_g'] * sensor['N_theta']
    return 2.0 * sensor['R_s'] * sensor['V_bias'] * sensor['C0'] / sensor['theta0'] ** 2


def truth_for_report(sensor=None):
    """The truth beside the identified values (printed only, never given to the estimator); C0 and
    theta0 only when the truth is the estimator's Gaussian (None otherwise)."""
    s = C.SENSOR if sensor is None else sensor
    gauss = s['profile'] == 1
    return dict(f_n_free=625.0, zeta=0.0066, theta_th=s['theta_th'], C0=s['C0'] if gauss else None,
                theta0=s['theta0'] if gauss else None, gain_slope=gain_slope(s), sigma_n=s['noise_sigma'],
                psd_delay=C.PSD_DELAY, psd_bias=C.PSD_BIAS)


TRUTH_FOR_REPORT = truth_for_report()


def gain_fit_error(ident, sensor=None, theta_max=0.16):
    """The identified Gaussian's y_cap gain h(theta) = y_cap/omega against the truth's over
    |theta| <= theta_max (the motion after the cut): RMS of the difference over RMS of the truth's
    (for the report and the tests only; the truth is never given to the estimator). For a truth in
    the estimator's family it is the fit's error; for the logistic truth, mostly the family's."""
    s = C.SENSOR if sensor is None else sensor
    th = np.linspace(-theta_max, theta_max, 4001)
    fit = dict(profile=1, C0=ident['C0'], theta0=ident['theta0'], theta_th=ident['theta_center'], R_s=DESIGN['R_s'],
               V_bias=DESIGN['V_bias'])
    h_fit = C.clean_y(th, np.ones_like(th), fit)
    h_true = C.clean_y(th, np.ones_like(th), s)
    return float(np.sqrt(np.mean((h_fit - h_true) ** 2) / np.mean(h_true ** 2)))


def zero_input_record(duration=20e-3, seed=77, sensor=None):
    """Plant at rest (no drive, thermal noise, 10 V bias) -> CombSensor: y_cap is the noise."""
    from .. import fmu_path
    from ..slave import Slave
    n = int(round(duration / C.TS))
    sen = dict(C.SENSOR, **(sensor or {}))
    sen['seed'] = seed
    y = np.empty(n)
    with Slave(fmu_path('MicroScannerPlant'), 'plant', seed=seed, **C.PLANT) as pl, \
            Slave(fmu_path('CombSensor'), 'sensor', **sen) as se:
        vr_x = [pl.vr['theta'], pl.vr['omega']]
        vr_in = [se.vr['theta'], se.vr['omega']]
        for k in range(n):
            x = pl.fmu.getReal(vr_x)
            se.fmu.setReal(vr_in, x)
            y[k] = se.fmu.getReal([se.vr['y_cap']])[0]
            se.step(C.TS)
            pl.step(C.TS)
    return y


def identify_noise(y0, dog_width=400, dog_sigma=15.0):
    """(R_cap, dog_min_response): the noise variance and FLOOR_K standard deviations of the DOG
    response to the zero-input record (through the estimator FMU, floor disabled)."""
    n = len(y0)
    rec = dict(v=np.zeros(n), y=np.asarray(y0), n_pre=0, t_cut=0.0)
    out, _, _ = C.replay(rec, dict(dog_width=dog_width, dog_sigma=dog_sigma, dog_min_response=1e9))
    r = out[2 * dog_width:, C.EST_OUT.index('dog_response')]
    return float(np.var(y0)), float(FLOOR_K * np.std(r))


def identify_ringdown(recs):
    """omega_n, zeta and the reference offset from the PSD free decay of each record (mean over
    records; per-record values returned too)."""
    fits = []
    for r in recs:
        t = C.after_cut(r, 't')
        fits.append(fit_ringdown(t, C.after_cut(r, 'psd')))
    f = float(np.mean([x['f_n'] for x in fits]))
    return dict(omega_n=2 * math.pi * f, f_n=f, zeta=float(np.mean([x['zeta'] for x in fits])),
                psd_offset=float(np.mean([x['c'] for x in fits])), per_record=fits)


def capacitance(r, sensor_gain):
    """Eq. 73: C_s(t) - C_s(t_cut) = -int y_cap dt / (R_s V_bias) (trapezoid) after the cut."""
    y = C.after_cut(r, 'y')
    c = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]))]) * C.TS
    return -c / sensor_gain


def reference(r, delay, offset):
    """theta_ref(t) = theta_PSD(t + delay) - offset on the record's grid (NaN past its end)."""
    return Reference.corrected(r['t'], r['psd'], delay, offset, past_end=np.nan)


def _poly_residual(cs, th, t):
    X = [np.ones_like(th), t - t.mean()] + [th ** p for p in range(1, 9)]
    X = np.column_stack(X)
    coef, res, *_ = np.linalg.lstsq(X, cs, rcond=None)
    return float(np.mean((X @ coef - cs) ** 2))


def identify_delay(recs, offset, sensor_gain, d_max=0.3e-3):
    """The PSD delay (module doc (c)): a grid of every 5th sample over 0 .. d_max, then every
    sample around the best, then a parabola through the best three."""
    n = int(round(FIT_WINDOW / C.TS))
    data = [(capacitance(r, sensor_gain)[:n:2], C.after_cut(r, 't')[:n:2], r) for r in recs]

    def cost(d):
        c = 0.0
        for cs, t, r in data:
            th = reference(r, d, offset)[r['n_pre']:][:n:2]
            c += _poly_residual(cs, th, t)
        return c
    m = int(round(d_max / C.TS))
    coarse = list(range(0, m + 1, 5))
    cc = [cost(i * C.TS) for i in coarse]
    i0 = coarse[int(np.argmin(cc))]
    fine = list(range(max(0, i0 - 5), min(m, i0 + 5) + 1))
    cf = [cost(i * C.TS) for i in fine]
    j = int(np.argmin(cf))
    frac = 0.0
    if 0 < j < len(fine) - 1:
        a, b, c = cf[j - 1], cf[j], cf[j + 1]
        frac = 0.5 * (a - c) / (a - 2 * b + c)
    ds = np.array(coarse + fine, float) * C.TS
    return float((fine[j] + frac) * C.TS), ds, np.array(cc + cf)


def identify_profile(recs, delay, offset, sensor_gain):
    """Gaussian fit of C_s(t) vs theta_ref(t) (plus Cb and a drift per record) over the first
    FIT_WINDOW of each record, jointly; theta_th from the peaks of C_s(t)."""
    from scipy.optimize import least_squares
    from scipy.signal import find_peaks
    n = int(round(FIT_WINDOW / C.TS))
    data = []
    for r in recs:
        cs = capacitance(r, sensor_gain)[:n]
        th = reference(r, delay, offset)[r['n_pre']:][:n]
        t = C.after_cut(r, 't')[:n]
        data.append((cs, th, t - t[0]))
    sub = [(cs[::4], th[::4], t[::4]) for cs, th, t in data]
    m = len(data)

    def res(p):
        c0, th0, thc = p[:3]
        out = []
        for j, (cs, th, t) in enumerate(sub):
            cb, drift = p[3 + 2 * j], p[4 + 2 * j]
            out.append((c0 * np.exp(-((th - thc) / th0) ** 2) + cb + drift * t - cs) * 1e12)
        return np.concatenate(out)
    # the start and the bounds: the centre from where C_s(t) peaks (the median reference angle of
    # its smoothed local maxima), the width between 1 mrad and 1 rad. Unbounded, from a centre of
    # 0, a device whose comb peaks off the start can run to a degenerate fit (device 13 of the
    # population: a 111 rad wide Gaussian 0.57 rad off the motion, a constant plus a parabola)
    cand = []
    for cs, th, t in data:
        k = np.convolve(cs, np.ones(9) / 9, mode='same')
        pk, _ = find_peaks(k[60:-60], distance=60)
        cand.extend(th[pk + 60])
    lo = min(float(th.min()) for _, th, _ in data)
    hi = max(float(th.max()) for _, th, _ in data)
    thc0 = float(np.clip(np.median(cand), lo, hi)) if cand else 0.0
    p0 = [float(np.ptp(data[0][0])), 0.1, thc0] + [float(-np.ptp(data[0][0])), 0.0] * m
    bounds = ([0.0, 1e-3, lo] + [-np.inf, -np.inf] * m, [np.inf, 1.0, hi] + [np.inf, np.inf] * m)
    fit = least_squares(res, p0, x_scale='jac', bounds=bounds)
    c0, th0, thc = fit.x[:3]
    # theta_th: the reference angle at each local maximum of the drift-corrected C_s(t)
    peaks = []
    for j, (cs, th, t) in enumerate(data):
        cb, drift = fit.x[3 + 2 * j], fit.x[4 + 2 * j]
        c = cs - drift * t
        k = np.convolve(c, np.ones(9) / 9, mode='same')       # 18 us smoothing
        w = 60                                                   # +-120 us: a sixth of a period
        pk, _ = find_peaks(k[w:-w], distance=w)
        for i in pk + w:
            if k[i] == k[i - w:i + w + 1].max() and abs(th[i] - thc) < 0.02:
                peaks.append(th[i])
    return dict(C0=float(c0), theta0=float(abs(th0)), theta_center=float(thc),
                theta_th=float(np.mean(peaks)), theta_th_sd=float(np.std(peaks)), n_peaks=len(peaks),
                rms_pF=float(np.sqrt(np.mean(fit.fun ** 2))))


def init_from_reference(r, delay, offset, half=10):
    """theta_init, omega_init at the cut from the delay-corrected reference (quadratic fit over
    +-half samples) and their variances from the fit's residual (SPEC §6.6: the estimate's sign
    comes from here)."""
    th = reference(r, delay, offset)
    n0 = r['n_pre']
    s = slice(n0 - half, n0 + half + 1)
    tt = (np.arange(-half, half + 1)) * C.TS
    X = np.column_stack([np.ones_like(tt), tt, tt * tt])
    coef, *_ = np.linalg.lstsq(X, th[s], rcond=None)
    resid = th[s] - X @ coef
    s2 = float(np.sum(resid ** 2) / (len(tt) - 3))
    cov = s2 * np.linalg.inv(X.T @ X)
    return dict(theta_init=float(coef[0]), omega_init=float(coef[1]),
                P_theta_init=max(float(cov[0, 0]), 1e-10), P_omega_init=max(float(cov[1, 1]), 1e-2))


#: what an identification (`identify`, or the file the report writes) must hold for the estimator
IDENTIFIED_KEYS = ('omega_n', 'zeta_model', 'C0', 'theta0', 'Cb', 'theta_th', 'R_cap', 'R_theta_th', 'Q_omega',
                   'dog_sigma', 'dog_min_response')


def estimator_params(ident, **over):
    """ThresholdEstimator parameters from an identification and the named design values
    (`DESIGN`; nothing from the truth, nothing left to the FMU's start values). A key missing from
    `ident` is a MissingIdentification naming it."""
    identification.require(ident, IDENTIFIED_KEYS, 'the case B identification')
    p = dict(Ts=C.TS, omega_n=ident['omega_n'], zeta=ident['zeta_model'], profile=1, C0=ident['C0'],
             theta0=ident['theta0'], Cb=ident['Cb'], theta_th=ident['theta_th'], R_s=DESIGN['R_s'],
             V_bias=DESIGN['V_bias'], J=DESIGN['J'], Cdr0=DESIGN['Cdr0'], theta0_dr=DESIGN['theta0_dr'],
             R_cap=ident['R_cap'], R_theta_th=ident['R_theta_th'], Q_theta=0.0,
             Q_omega=ident['Q_omega'], dog_width=400, dog_sigma=ident['dog_sigma'],
             dog_min_response=ident['dog_min_response'],
             discretisation=1, crossing_fusion=2, crossing_model=2)
    p.update(over)
    return p


def detection_errors(r, est, events, delay, offset, theta_th):
    """Per detection of one run: time [s], e_t,th [s] (detected instant - the reference's
    crossing of theta_th), e_theta,th [rad] (reference angle at the detected instant - the
    angle fused), and the same against the truth (for the report; not used to identify)."""
    n0 = r['n_pre']
    t = r['t']
    ref = reference(r, delay, offset)
    idx = np.nonzero(events)[0]
    i_t, i_a = C.EST_OUT.index('threshold_time'), C.EST_OUT.index('threshold_angle')
    rows = []
    for k in idx:
        td, ang = est[k, i_t], est[k, i_a]
        th_ref = float(np.interp(td, t, ref))
        th_true = float(np.interp(td, t, r['truth_theta']))
        # nearest crossing of theta_th by the reference and by the truth
        tc = []
        for series in (ref, r['truth_theta']):
            j = int(round((td - t[0]) / C.TS))
            lo, hi = max(n0, j - 150), min(len(t) - 1, j + 150)
            s = series[lo:hi + 1] - theta_th
            z = np.nonzero(np.sign(s[1:]) != np.sign(s[:-1]))[0]
            if len(z):
                zz = z[np.argmin(np.abs(z + lo - j))]
                a, b = s[zz], s[zz + 1]
                tc.append(t[lo + zz] + C.TS * a / (a - b))
            else:
                tc.append(np.nan)
        rows.append((td, td - tc[0], th_ref - ang, td - tc[1], th_true - ang, ang))
    return np.array(rows).reshape(-1, 6)


def identify_R_theta_th(recs, params, delay, offset, passes=2):
    """R_theta_th = mean square of e_theta,th over the training detections (bias included);
    iterated (the peak-slope angle depends on the filter's amplitude, which depends on R)."""
    R = params['R_theta_th']
    for _ in range(passes):
        errs = []
        for r in recs:
            p = dict(params, R_theta_th=R, hybrid=True, **init_from_reference(r, delay, offset))
            est, ev, _ = C.replay(r, p)
            errs.append(detection_errors(r, est, ev, delay, offset, params['theta_th']))
        e = np.concatenate(errs)
        R = float(np.mean(e[:, 2] ** 2))
    return R, e


def theta_rmse(r, est, delay, offset):
    """theta RMSE of an estimate against the delay-corrected reference over the record."""
    ref = reference(r, delay, offset)[r['n_pre'] + 1:]
    e = est[r['n_pre']:-1, 0] - ref
    ok = np.isfinite(e)
    return float(np.sqrt(np.mean(e[ok] ** 2)))


def identify_Q(recs, params, delay, offset, grid=Q_GRID):
    """Q_omega of the grid with the smallest plain-EKF theta RMSE against the reference."""
    costs = []
    for q in grid:
        c = 0.0
        for r in recs:
            p = dict(params, Q_omega=q, hybrid=False, **init_from_reference(r, delay, offset))
            est, _, _ = C.replay(r, p)
            c += theta_rmse(r, est, delay, offset) ** 2
        costs.append(math.sqrt(c / len(recs)))
    return float(grid[int(np.argmin(costs))]), list(zip(grid, costs))


#: the smallest reference amplitude at the cut that the identification accepts [rad]: the
#: design's trials reach 0.16 rad; a drive that misses the parametric resonance leaves ~1 mrad
MIN_CUT_AMPLITUDE = 0.02


def identify(train_recs, y0, euler_matched=True, log=print):
    """Runs (a)-(f); returns the identified parameters (JSON-serialisable) and diagnostics."""
    gain = DESIGN['R_s'] * DESIGN['V_bias']   # the circuit's known components (10 MOhm, 10 V)
    R_cap, floor = identify_noise(y0, dog_sigma=DOG_SIGMA_TABLE_4_2)
    log(f'(a) R_cap = {R_cap:.4e} V^2 (sigma {math.sqrt(R_cap):.5f} V), DOG floor {floor:.3e} V/sample')
    amps = [float(np.max(np.abs(C.after_cut(r, 'psd')))) for r in train_recs]
    if min(amps) < MIN_CUT_AMPLITUDE:
        raise RuntimeError(f'(b) the power-cut trials reached {min(amps):.3g} rad at the cut (< {MIN_CUT_AMPLITUDE} rad on '
                           f'the reference): the drive schedule did not lock the parametric resonance on this device, '
                           f'there is no free decay to identify from')
    rd = identify_ringdown(train_recs)
    log(f"(b) ring-down: f_n = {rd['f_n']:.4f} Hz, zeta = {rd['zeta']:.6f}, PSD offset {rd['psd_offset']:.3e} rad")
    offset = rd['psd_offset']
    delay, ds, cost = identify_delay(train_recs, offset, gain)
    log(f'(c) PSD delay = {delay * 1e3:.4f} ms')
    prof = identify_profile(train_recs, delay, offset, gain)
    log(f"(d) C0 = {prof['C0'] * 1e12:.4f} pF, theta0 = {prof['theta0']:.5f} rad, centre {prof['theta_center'] * 1e3:.4f} mrad, "
        f"theta_th (mean angle of peak C) = {prof['theta_th'] * 1e3:.4f} mrad over {prof['n_peaks']} peaks")
    wn = rd['omega_n']
    # the Euler model's damping fitted to the same decay: det(Phi) = 1 - 2 zeta wn Ts + wn^2 Ts^2
    zeta_model = rd['zeta'] + wn * C.TS / 2 if euler_matched else rd['zeta']
    ident = dict(omega_n=wn, f_n=rd['f_n'], zeta=rd['zeta'], zeta_model=zeta_model, psd_offset=offset, psd_delay=delay,
                 C0=prof['C0'], theta0=prof['theta0'], Cb=DESIGN['Cb'], theta_center=prof['theta_center'],
                 theta_th=prof['theta_th'], theta_th_sd=prof['theta_th_sd'], n_peaks=prof['n_peaks'],
                 R_cap=R_cap, dog_sigma=DOG_SIGMA_TABLE_4_2, dog_min_response=floor,
                 # starting values of the two searches below, replaced by what they identify
                 R_theta_th=1e-6, Q_omega=1e-3)
    p = estimator_params(ident)
    q, qcost = identify_Q(train_recs, p, delay, offset)
    ident['Q_omega'] = q
    log('(f) Q_omega grid (plain EKF theta RMSE vs reference): ' + ', '.join(f'{a:g}: {b:.5f}' for a, b in qcost)
        + f' -> {q:g}')
    # sigma_DOG, its floor and R_theta_th: each candidate's floor from the zero-input record and
    # R from the training detections; the one whose HYB has the smallest theta RMSE against the
    # reference on the training records is kept (Figs. 4.11-4.12 explore the same choice)
    cands = []
    for sg in SIGMA_GRID:
        _, fl = identify_noise(y0, dog_sigma=sg)
        p = estimator_params(dict(ident, dog_sigma=sg, dog_min_response=fl))
        R, errs = identify_R_theta_th(train_recs, p, delay, offset)
        c = 0.0
        for r in train_recs:
            est, _, _ = C.replay(r, dict(p, R_theta_th=R, hybrid=True, **init_from_reference(r, delay, offset)))
            c += theta_rmse(r, est, delay, offset) ** 2
        cands.append((math.sqrt(c / len(train_recs)), sg, fl, R, errs))
        log(f'(e) sigma_DOG {sg:g}: floor {fl:.3e} V/sample, R_theta_th = {R:.3e} rad^2 (rms {math.sqrt(R) * 1e3:.3f} mrad, '
            f'mean {np.mean(errs[:, 2]) * 1e3:+.3f} mrad, {len(errs)} detections), HYB theta RMSE vs reference {cands[-1][0]:.6f} rad')
    best = min(cands, key=lambda c: c[0])
    _, sg, fl, R, errs = best
    ident.update(dog_sigma=sg, dog_min_response=fl, R_theta_th=R,
                 sigma_candidates=[dict(sigma=c[1], floor=c[2], R_theta_th=c[3], train_rmse=c[0]) for c in cands])
    log(f'(e) chosen sigma_DOG = {sg:g}')
    diag = dict(delay_grid=ds.tolist(), delay_cost=cost.tolist(), Q_cost=qcost, ringdown=rd['per_record'],
                train_errors=errs.tolist())
    return ident, diag


def write_params(ident, tag='default'):
    os.makedirs(RESULTS, exist_ok=True)
    path = os.path.join(RESULTS, f'case_b_params_{tag}.json')
    with open(path, 'w') as fh:
        json.dump(ident, fh, indent=2)
    return path
