"""Case B for the main report: identification, the power-cut-off co-simulation (Table 4.3),
detection-error statistics (Fig. 4.9, Eq. 65) and the parametric studies (Figs. 4.6 a/b, 4.11,
4.12). `section(out_dir, quick)` returns (markdown lines, params dict) and writes PNG and CSV
files into out_dir.

Parametric studies are pure per-point functions `study_point(kind, value, seed) -> dict` (a Dask
task graph can fan them out):
  kind 'fs_x0.1' | 'fs_x1' | 'fs_x10'  value = sampling rate [Hz]: the dissertation's §4.5
      simulation (sinusoidal 625 Hz motion of 0.15 rad through the identified Gaussian sensor,
      noise sigma_n times the factor), DOG width and sigma scaled with the rate (400 and 15 at
      500 kHz), the crossings found by the detector of the co-simulation (the ThresholdEstimator
      FMU, hybrid = false: the Rust streaming DOG and its non-maximum suppression); returns
      var(e_theta,th), var(e_t,th), the Canny prediction (Eq. 65, for the detector's kernel);
  kind 'n_theta'  value = multiplier of the baseline N_theta: the logistic gain of Eq. 74 (N_g
      and the baseline N_theta matched to the identified Gaussian's peak gain and slope), same
      simulation at 500 kHz;
  kind 'sigma_dog'  value = sigma_DOG [samples]: the co-simulated power-cut-off trial `seed`
      replayed through the ThresholdEstimator FMU (hybrid) with that sigma (w = 400): per-segment
      var(e_theta,th) and NRMSE (Figs. 4.11, 4.12); needs the identified parameters
      (build/results/case_b_params_report.json, written by `section`).
"""
import functools
import json
import math
import os

import numpy as np

from .. import RESULTS, claims, identification
from . import cosim as C
from . import ident as I
from ..output import pyplot, save_figure, write_rows

TABLE_4_3 = dict(EKF=[0.0050, 0.0029, 0.0026, 0.0025, 0.0034], HYB=[0.0047, 0.0023, 0.0019, 0.0018, 0.0029],
                 EKF_th=[0.0055, 0.0051, 0.0050, 0.0049, 0.0051], HYB_th=[0.0041, 0.0045, 0.0049, 0.0045, 0.0045],
                 # the reductions as printed in Table 4.3 (computed there from unrounded RMSEs)
                 red=[6.9, 21.4, 27.6, 30.3, 15.1], red_th=[26.0, 11.6, 2.6, 8.1, 12.3])
TEST_TRIALS = tuple(range(1, 11))
#: the suffix of the Table 4.3 rows of the full-Jacobian estimator (ThresholdEstimator jacobian = 2)
FULL_J = 'full Jacobian'
TH_SAMPLES = 50
PARAMS_FILE = os.path.join(RESULTS, 'case_b_params_report.json')


# ---------------------------------------------------------------------------------------------
# metrics (Eq. 76-77, Table 4.3)
def trial_errors(rec, est, events):
    """(squared-error sums and counts per segment + overall, the same for the TH_SAMPLES samples
    after each step in which a crossing became known, amplitude per segment). Estimates are
    compared with the MuJoCo truth at the instant they describe (`case_b.cosim.aligned`)."""
    truth, th = C.aligned(dict(rec, est=[est]), 0)
    e = th - truth
    n = len(e)
    q = n // C.SEGMENTS
    seg = np.minimum(np.arange(n) // q, C.SEGMENTS - 1)
    se = np.array([np.sum(e[seg == s] ** 2) for s in range(C.SEGMENTS)] + [np.sum(e ** 2)])
    cnt = np.array([np.sum(seg == s) for s in range(C.SEGMENTS)] + [n], float)
    ev = np.nonzero(events[rec['n_pre']:-1])[0]
    mask = np.zeros(n, bool)
    for k in ev:
        mask[k:k + TH_SAMPLES] = True
    se_th = np.array([np.sum(e[mask & (seg == s)] ** 2) for s in range(C.SEGMENTS)] + [np.sum(e[mask] ** 2)])
    cnt_th = np.array([np.sum(mask & (seg == s)) for s in range(C.SEGMENTS)] + [np.sum(mask)], float)
    amp = np.array([np.max(np.abs(truth[seg == s])) for s in range(C.SEGMENTS)])
    return se, cnt, se_th, cnt_th, amp


def table(results, events_from):
    """RMSE rows from per-trial errors: results[name] = list of trial_errors; the theta_RMSE,th
    windows of every estimator are those of `events_from` (the HYB run's detections)."""
    out = {}
    for name, rows in results.items():
        se = sum(r[0] for r in rows)
        cnt = sum(r[1] for r in rows)
        amp = np.mean([r[4] for r in rows], axis=0)
        out[name] = dict(rmse=np.sqrt(se / cnt), nrmse=np.sqrt(se / cnt)[:4] / amp)
    return out


def reduction(a, b):
    return [100.0 * (x - y) / x for x, y in zip(a, b)]


# ---------------------------------------------------------------------------------------------
# the experiment
def variants(ident):
    """Estimator configurations compared on the same records (name -> parameters)."""
    base = I.estimator_params(ident)
    s15 = next(c for c in ident['sigma_candidates'] if c['sigma'] == 15.0)
    v = {'EKF': dict(base, hybrid=False), 'HYB': dict(base, hybrid=True)}
    v['HYB σ15 (Table 4.2)'] = dict(base, hybrid=True, dog_sigma=15.0, dog_min_response=s15['floor'], R_theta_th=s15['R_theta_th'])
    v['EKF exact'] = dict(base, hybrid=False, discretisation=2, zeta=ident['zeta'])
    v['HYB exact'] = dict(base, hybrid=True, discretisation=2, zeta=ident['zeta'], R_theta_th=ident['R_theta_th_exact'])
    v['EKF Eq.70 literal'] = dict(base, hybrid=False, zeta=ident['zeta'])
    v['HYB Eq.70 literal'] = dict(base, hybrid=True, zeta=ident['zeta'])
    v['HYB Table 4.1'] = dict(base, hybrid=True, crossing_model=1, crossing_fusion=1, R_theta_th=ident['R_theta_th_t41'])
    # the y_cap row's linearisation: the rows above use jacobian = 1 (Table 4.1's pseudo-linear
    # H = [0, h_cap]); these the full Jacobian [h_cap' omega, h_cap], same identified parameters
    for name in ('EKF', 'HYB'):
        v[f'{name} {FULL_J}'] = dict(v[name], jacobian=2)
    return v


def run_experiment(n_test=10, n_train=3, names=None, log=print):
    """Identification on training trials, then every variant on the test trials. Returns dict
    with ident, diag, tables, per-trial errors, detection statistics and the records' SNR."""
    state = C.hold_state(1)
    train = [C.run_trial(t, state=state) for t in I.TRAIN_TRIALS[:n_train]]
    y0 = I.zero_input_record()
    ident, diag = I.identify(train, y0, log=log)
    d, off = ident['psd_delay'], ident['psd_offset']
    R41, _ = I.identify_R_theta_th(train, I.estimator_params(ident, crossing_model=1, crossing_fusion=1), d, off, passes=1)
    ident['R_theta_th_t41'] = R41
    Rex, _ = I.identify_R_theta_th(train, I.estimator_params(ident, discretisation=2, zeta=ident['zeta']), d, off, passes=1)
    ident['R_theta_th_exact'] = Rex
    vs = variants(ident)
    if names:
        vs = {k: v for k, v in vs.items() if k in names}
    res = {k: [] for k in vs}
    det, snr, recs_events = [], [], []
    first = None
    for t in TEST_TRIALS[:n_test]:
        rec = C.run_trial(t, state=state)
        init = I.init_from_reference(rec, d, off)
        snr.append(C.segment_snr(rec))
        runs = {}
        for name, p in vs.items():
            runs[name] = C.replay(rec, dict(p, **init))
        ev = runs['HYB'][1]
        for name, (est, _, _) in runs.items():
            res[name].append(trial_errors(rec, est, ev))
        e = I.detection_errors(rec, runs['HYB'][0], ev, d, off, ident['theta_th'])
        seg = np.minimum(((e[:, 0] - rec['t_cut']) / (C.RECORD / C.SEGMENTS)).astype(int), C.SEGMENTS - 1)
        wn = ident['omega_n']
        amp = np.interp(e[:, 0], rec['t'], np.hypot(rec['truth_theta'], rec['truth_omega'] / wn))
        kern = detector_kernel(C.TS, 400, ident['dog_sigma'])
        can = [canny_amplitude(a, kern, math.sqrt(ident['R_cap']), ident, wn) for a in amp]
        det.append(np.column_stack([e, seg, amp, can]))
        if first is None:
            first = (rec, runs)
    tab = table(res, 'HYB')
    th = {}
    for name, rows in res.items():
        se = sum(r[2] for r in rows)
        cnt = sum(r[3] for r in rows)
        th[name] = np.sqrt(se / np.maximum(cnt, 1))
    return dict(ident=ident, diag=diag, table=tab, th=th, det=np.concatenate(det), snr=np.mean(snr, axis=0),
                first=first, train=train, variants=vs)


def own_family_experiment(n_test=10, n_train=3, log=print):
    """The side study: the truth in the estimator's own family, CombSensor with the Gaussian
    profile and no feedthrough (`case_b.cosim.SENSOR_GAUSSIAN`), identified and tested as Table 4.3
    (whose truth is the logistic gain with feedthrough). EKF vs HYB on the test trials."""
    sen = C.SENSOR_GAUSSIAN
    state = C.hold_state(1)
    train = [C.run_trial(t, state=state, sensor=sen) for t in I.TRAIN_TRIALS[:n_train]]
    ident, _ = I.identify(train, I.zero_input_record(sensor=sen), log=log)
    d, off = ident['psd_delay'], ident['psd_offset']
    base = I.estimator_params(ident)
    res = {'EKF': [], 'HYB': []}
    snr = []
    for t in TEST_TRIALS[:n_test]:
        rec = C.run_trial(t, state=state, sensor=sen)
        snr.append(C.segment_snr(rec, sen))
        init = I.init_from_reference(rec, d, off)
        runs = {k: C.replay(rec, dict(base, hybrid=(k == 'HYB'), **init)) for k in res}
        for k in res:
            res[k].append(trial_errors(rec, runs[k][0], runs['HYB'][1]))
    tab = table(res, 'HYB')
    th = {k: np.sqrt(sum(r[2] for r in v) / np.maximum(sum(r[3] for r in v), 1)) for k, v in res.items()}
    return dict(ident=ident, table=tab, th=th, snr=np.mean(snr, axis=0))


# ---------------------------------------------------------------------------------------------
# parametric studies (pure per-point functions)
def _sensor_gaussian(ident):
    return dict(C0=ident['C0'], theta0=ident['theta0'], theta_th=ident['theta_th'])


def _params():
    """This run's identification (PARAMS_FILE, written by `section`); a MissingIdentification
    naming the file if it has not been written (the studies never fall back to the sensor's true
    values)."""
    return identification.read(PARAMS_FILE, 'written by the case B report section (case_b.report.section, '
                                            'or ./run report)')


#: the gain R_s V_bias of the identified Gaussian sensor (the circuit's design values, case_b.ident.DESIGN)
GAIN = I.DESIGN['R_s'] * I.DESIGN['V_bias']


def _h_gauss(th, s):
    u = (th - s['theta_th']) / s['theta0']
    return -GAIN * (-2.0 * u / s['theta0'] * s['C0'] * np.exp(-u * u))


def _dh_gauss(th, s):
    u = (th - s['theta_th']) / s['theta0']
    return -GAIN * ((4 * u * u - 2) / s['theta0'] ** 2 * s['C0'] * np.exp(-u * u))


def logistic_baseline(s):
    """N_g, N_theta0 of Eq. 74 matched to the Gaussian: the same peak |h| (N_g/2 = max|h|) and the
    same slope at theta_th (N_g N_theta/4 = h'(theta_th))."""
    hmax = GAIN * 2 * s['C0'] / s['theta0'] * math.exp(-0.5) / math.sqrt(2)
    ng = 2 * hmax
    slope = GAIN * 2 * s['C0'] / s['theta0'] ** 2
    return ng, 4 * slope / ng


@functools.lru_cache(maxsize=None)
def detector_kernel(ts, width, sigma):
    """The kernel of the FMU's detector at (ts, width, sigma) (`case_b.cosim.detector_kernel`),
    read once per process: what the floor (sqrt(sum g^2) is the sd of its response to white noise
    of unit variance) and Canny's prediction (Eq. 65) are computed for."""
    g = C.detector_kernel(ts, width, sigma)
    g.flags.writeable = False
    return g


def canny_rtheta(sigma_n, kernel, ydot, omega_c, Ts):
    """Eq. 65 in samples (f' of the kernel by central differences) and as an angle variance."""
    fd = 0.5 * (np.concatenate([kernel[1:], [0]]) - np.concatenate([[0], kernel[:-1]]))
    rt = sigma_n ** 2 * np.sum(fd * fd) / np.sum(fd * ydot[::-1]) ** 2
    return rt, (omega_c * Ts) ** 2 * rt


def sinusoid_detection(fs, sigma_n, seed, h_fn, dh_fn, theta_th, periods=40, amp=0.15, f=625.0,
                       width=None, sigma=None):
    """The §4.5 simulation: theta = amp sin(2 pi f t + phase), y = h(theta) omega + noise, the
    crossings found by the ThresholdEstimator FMU's DOG detector (`case_b.cosim.detect`: the Rust
    detector of the co-simulation, at width and sigma scaled with the rate; floor FLOOR_K standard
    deviations of its response to the noise); returns (e_t [s], e_theta [rad], Canny R_theta
    [rad^2]: Eq. 65 for that detector's kernel)."""
    rng = np.random.default_rng(seed)
    scale = fs / 500e3
    width = width or max(5, int(round(400 * scale)))
    sigma = sigma or 15.0 * scale
    Ts = 1.0 / fs
    n = int(periods / f * fs)
    w = 2 * math.pi * f
    ph = rng.uniform(0, 2 * math.pi)
    t = np.arange(n) * Ts
    th = amp * np.sin(w * t + ph)
    om = amp * w * np.cos(w * t + ph)
    y = h_fn(th) * om + rng.normal(0, sigma_n, n)
    g = detector_kernel(Ts, width, sigma)
    floor = I.FLOOR_K * sigma_n * math.sqrt(float(np.sum(g * g)))
    times = C.detect(y, C.detector_params(Ts, width, sigma, floor))
    # true crossings of theta_th
    pc = math.asin(theta_th / amp)
    et, eth = [], []
    for td in times:
        phase = w * td + ph
        # nearest crossing (rising: phase = pc + 2 pi m; falling: pi - pc + 2 pi m)
        cands = []
        for base in (pc, math.pi - pc):
            m = round((phase - base) / (2 * math.pi))
            cands.append((base + 2 * math.pi * m - ph) / w)
        tc = min(cands, key=lambda c: abs(c - td))
        if abs(tc - td) > 0.25 / f:
            continue
        et.append(td - tc)
        eth.append(amp * math.sin(w * td + ph) - theta_th)
    # Canny at the rising crossing
    hh = len(g) // 2
    o = np.arange(-hh, hh + 1)
    phs = pc + w * Ts * o
    tho, omo = amp * np.sin(phs), amp * w * np.cos(phs)
    ydot = (dh_fn(tho) * omo * omo + h_fn(tho) * (-w * w * tho)) * Ts
    _, rth = canny_rtheta(sigma_n, g, ydot, amp * w * math.cos(pc), Ts)
    return np.array(et), np.array(eth), rth


@functools.lru_cache(maxsize=None)
def _sigma_calibration(sigma):
    """(floor, R_theta_th) for a sigma_DOG, from the zero-input record and the first training
    trial, as the identification does (deterministic; cached within a process)."""
    s = _params()
    _, fl = I.identify_noise(I.zero_input_record(), dog_sigma=sigma)
    train = [C.run_trial(I.TRAIN_TRIALS[0])]
    R, _ = I.identify_R_theta_th(train, I.estimator_params(s, dog_sigma=sigma, dog_min_response=fl), s['psd_delay'],
                                 s['psd_offset'])
    return fl, R


def canny_amplitude(amp, kernel, sigma_n, s, wn):
    """Eq. 65 for a crossing of the free oscillation of amplitude `amp` through the Gaussian
    sensor `s` (C0, theta0, theta_th) at 500 kHz: var(e_theta,th) [rad^2]."""
    if not amp > 2 * abs(s['theta_th']):
        return math.nan
    Ts = C.TS
    pc = math.asin(s['theta_th'] / amp)
    hh = len(kernel) // 2
    phs = pc + wn * Ts * np.arange(-hh, hh + 1)
    tho, omo = amp * np.sin(phs), amp * wn * np.cos(phs)
    ydot = (_dh_gauss(tho, s) * omo * omo + _h_gauss(tho, s) * (-wn * wn * tho)) * Ts
    return canny_rtheta(sigma_n, kernel, ydot, amp * wn * math.cos(pc), Ts)[1]


def study_point(kind, value, seed, params=None):
    """One point of a parametric study (module doc). Pure: depends only on its arguments and the
    identified parameters (`params`, by default this run's file PARAMS_FILE: a
    MissingIdentification naming it if it has not been written)."""
    s = _params() if params is None else params
    sg = _sensor_gaussian(s)
    sigma_n = math.sqrt(s['R_cap'])
    if kind.startswith('fs_x'):
        factor = float(kind[4:])
        et, eth, rth = sinusoid_detection(value, sigma_n * factor, seed, lambda th: _h_gauss(th, sg),
                                          lambda th: _dh_gauss(th, sg), sg['theta_th'])
        return dict(kind=kind, value=value, seed=seed, n=len(eth), var_theta=float(np.var(eth)) if len(eth) > 2 else math.nan,
                    mean_theta=float(np.mean(eth)) if len(eth) else math.nan,
                    var_t=float(np.var(et)) if len(et) > 2 else math.nan, canny_theta=float(rth))
    if kind == 'n_theta':
        ng, n0 = logistic_baseline(sg)
        nt = n0 * value
        th0 = sg['theta_th']

        def h(th):
            return 0.5 * ng * np.tanh(0.5 * nt * (th - th0))

        def dh(th):
            e = np.exp(-np.abs(nt * (th - th0)))
            return ng * nt * e / (1 + e) ** 2
        out = {}
        for factor in (0.1, 1.0, 10.0):
            et, eth, rth = sinusoid_detection(500e3, sigma_n * factor, seed, h, dh, th0)
            out[f'x{factor:g}'] = dict(n=len(eth), var_theta=float(np.var(eth)) if len(eth) > 2 else math.nan, canny_theta=float(rth))
        return dict(kind=kind, value=value, seed=seed, N_g=ng, N_theta=nt, **{f'var_theta_{k}': v['var_theta'] for k, v in out.items()},
                    **{f'canny_{k}': v['canny_theta'] for k, v in out.items()})
    if kind == 'sigma_dog':
        fl, R = _sigma_calibration(value)
        rec = C.run_trial(seed)
        p = dict(I.estimator_params(s), dog_sigma=value, dog_min_response=fl, R_theta_th=R,
                 **I.init_from_reference(rec, s['psd_delay'], s['psd_offset']))
        est, ev, _ = C.replay(rec, p)
        se, cnt, _, _, amp = trial_errors(rec, est, ev)
        e = I.detection_errors(rec, est, ev, s['psd_delay'], s['psd_offset'], s['theta_th'])
        seg = np.minimum(((e[:, 0] - rec['t_cut']) / (C.RECORD / C.SEGMENTS)).astype(int), C.SEGMENTS - 1)
        var = [float(np.var(e[seg == k, 4])) if np.sum(seg == k) > 2 else math.nan for k in range(C.SEGMENTS)]
        nrmse = (np.sqrt(se[:4] / cnt[:4]) / amp).tolist()
        return dict(kind=kind, value=value, seed=seed, var_theta_seg=var, nrmse_seg=nrmse, detections=len(e),
                    floor=fl, R_theta_th=R)
    raise ValueError(f'unknown study kind {kind!r}')


def run_studies(quick, scheduler=None, workers=None):
    """Every study point as one task of a Dask task graph (memscosim.sweeps: a local cluster by
    default, `scheduler` an address or 'serial'), then the per-figure aggregation."""
    from ..sweeps import run_sweep
    fs = [50e3, 125e3, 250e3, 500e3, 1.25e6, 2.5e6, 5e6] if not quick else [50e3, 500e3, 2.5e6]
    seeds = range(3) if not quick else range(1)
    nth = [0.2, 0.5, 1.0, 2.0, 5.0] if not quick else [0.2, 1.0, 5.0]
    sig = [1.5, 5, 15, 30, 45] if not quick else [5, 15, 45]
    sig_seeds = range(1, 4) if not quick else range(1, 2)
    todo = ([(k, f, sd) for k in ('fs_x0.1', 'fs_x1', 'fs_x10') for f in fs for sd in seeds]
            + [('n_theta', m, sd) for m in nth for sd in seeds] + [('sigma_dog', g, sd) for g in sig for sd in sig_seeds])
    res = run_sweep(study_point, [dict(kind=k, value=v, seed=sd) for k, v, sd in todo], scheduler=scheduler,
                    workers=workers, label='case B studies')
    done = dict(zip(todo, res))

    def done_point(kind, value, seed):
        return done[(kind, value, seed)]
    out = dict(fs=[], n_theta=[], sigma_dog=[])
    for kind in ('fs_x0.1', 'fs_x1', 'fs_x10'):
        for f in fs:
            pts = [done_point(kind, f, s) for s in seeds]
            out['fs'].append(dict(kind=kind, fs=f, var_theta=float(np.nanmean([p['var_theta'] for p in pts])),
                                  canny=pts[0]['canny_theta'], n=sum(p['n'] for p in pts)))
    for m in nth:
        pts = [done_point('n_theta', m, s) for s in seeds]
        row = dict(multiplier=m, N_theta=pts[0]['N_theta'])
        for k in ('x0.1', 'x1', 'x10'):
            row[f'var_{k}'] = float(np.nanmean([p[f'var_theta_{k}'] for p in pts]))
            row[f'canny_{k}'] = pts[0][f'canny_{k}']
        out['n_theta'].append(row)
    for sgm in sig:
        pts = [done_point('sigma_dog', sgm, s) for s in sig_seeds]
        out['sigma_dog'].append(dict(sigma=sgm, var=np.nanmean([p['var_theta_seg'] for p in pts], axis=0).tolist(),
                                     nrmse=np.mean([p['nrmse_seg'] for p in pts], axis=0).tolist()))
    return out


# ---------------------------------------------------------------------------------------------
# figures and tables
def plots(out_dir, ex, st):
    plt = pyplot()
    ident = ex['ident']
    files = []
    # Fig. 4.5: ring-down and sensor gain
    rec = ex['train'][0]
    t = C.after_cut(rec, 't') - rec['t_cut']
    psd = C.after_cut(rec, 'psd')
    fit = ex['diag']['ringdown'][0]
    fig, ax = plt.subplots(1, 2, figsize=(12, 4))
    ax[0].plot(t * 1e3, psd, lw=0.3, label='PSD reference (simulated)')
    env = fit['A'] * np.exp(-fit['zeta'] * 2 * math.pi * fit['f_n'] * t)
    ax[0].plot(t * 1e3, fit['c'] + env, 'r', lw=1, label=f"fit: f_n {fit['f_n']:.2f} Hz, ζ {fit['zeta']:.5f}")
    ax[0].plot(t * 1e3, fit['c'] - env, 'r', lw=1)
    ax[0].set_xlabel('time after the cut [ms]')
    ax[0].set_ylabel('θ [rad]')
    ax[0].legend(fontsize=8)
    ax[0].set_title('Fig. 4.5a: free oscillation after the power cut-off')
    ref = I.reference(rec, ident['psd_delay'], ident['psd_offset'])[rec['n_pre']:]
    cs = I.capacitance(rec, GAIN)
    dcs = np.gradient(cs, ref)
    n = int(I.FIT_WINDOW / C.TS)
    sel = np.isfinite(ref[:n]) & (np.abs(np.gradient(ref[:n])) > 1e-5)
    h_data = -GAIN * dcs[:n][sel]
    ax[1].plot(ref[:n][sel], h_data, ',', alpha=0.3, label='from ∫y_cap (Eq. 73) vs reference')
    g = np.linspace(-0.17, 0.17, 400)
    ax[1].plot(g, _h_gauss(g, ident), 'r', label='identified Gaussian')
    ax[1].set_ylim(np.percentile(h_data, 1) * 1.5, np.percentile(h_data, 99) * 1.5)
    ax[1].set_xlabel('θ [rad]')
    ax[1].set_ylabel('h_cap [V·s/rad]')
    ax[1].legend(fontsize=8)
    ax[1].set_title('Fig. 4.5b: identified sensor gain')
    files.append(save_figure(fig, os.path.join(out_dir, 'case_b_fig4_5.png')))
    # Fig. 4.6 a/b
    fig, ax = plt.subplots(1, 2, figsize=(12, 4))
    for kind in ('fs_x0.1', 'fs_x1', 'fs_x10'):
        rows = [r for r in st['fs'] if r['kind'] == kind]
        ax[0].loglog([r['fs'] for r in rows], [r['var_theta'] for r in rows], 'o-', label=f'σ_n × {kind[4:]}')
        ax[0].loglog([r['fs'] for r in rows], [r['canny'] for r in rows], 'k:', lw=0.8)
    ax[0].set_xlabel('sampling rate [Hz]')
    ax[0].set_ylabel('var(e_θ,th) [rad²]')
    ax[0].set_title('Fig. 4.6a (dotted: Canny, Eq. 65)')
    ax[0].legend(fontsize=8)
    for k in ('x0.1', 'x1', 'x10'):
        ax[1].loglog([r['multiplier'] for r in st['n_theta']], [r[f'var_{k}'] for r in st['n_theta']], 'o-', label=f'σ_n {k}')
    ms = [r['multiplier'] for r in st['n_theta']]
    ax[1].set_xticks(ms, [f'{m:g}' for m in ms])
    ax[1].minorticks_off()
    ax[1].set_xlabel('N_θ / N_θ,baseline')
    ax[1].set_ylabel('var(e_θ,th) [rad²]')
    ax[1].set_title('Fig. 4.6b: vs maximum gain slope')
    ax[1].legend(fontsize=8)
    files.append(save_figure(fig, os.path.join(out_dir, 'case_b_fig4_6.png')))
    # Fig. 4.9: distributions of e_theta,th per segment with normal fits
    from scipy import stats
    det = ex['det']
    fig, ax = plt.subplots(1, 4, figsize=(14, 3.2))
    for s in range(C.SEGMENTS):
        e = det[det[:, 6] == s, 2] * 1e3
        if len(e) < 3:
            continue
        ax[s].hist(e, bins=20, density=True, alpha=0.6)
        x = np.linspace(e.min(), e.max(), 200)
        ax[s].plot(x, stats.norm.pdf(x, e.mean(), e.std()), 'r')
        ax[s].set_title(f'segment {s + 1} (SNR {ex["snr"][s]:.1f})', fontsize=9)
        ax[s].set_xlabel('e_θ,th [mrad]')
    files.append(save_figure(fig, os.path.join(out_dir, 'case_b_fig4_9.png')))
    # Fig. 4.10: detections and estimates of the first test trial
    rec, runs = ex['first']
    t = (rec['t'] - rec['t_cut']) * 1e3
    fig, ax = plt.subplots(3, 1, figsize=(12, 8))
    ax[0].plot(t, rec['truth_theta'], 'k', lw=0.6, label='truth (MuJoCo)')
    for name in ('EKF', 'HYB'):
        est = runs[name][0]
        ax[0].plot(t[1:], est[:-1, 0], lw=0.6, label=name)
    ax[0].set_xlim(0, 80)
    ax[0].legend(fontsize=8)
    ax[0].set_ylabel('θ [rad]')
    ax[0].set_title('Fig. 4.10: estimates, y_cap and the DOG response (test trial 1)')
    for name, c in (('EKF', 'C0'), ('HYB', 'C1')):
        est = runs[name][0]
        ax[1].plot(t[1:], est[:-1, 0] - rec['truth_theta'][1:], c, lw=0.5, label=f'{name} error')
    evt = np.nonzero(runs['HYB'][1])[0]
    ax[1].plot(t[evt], np.zeros(len(evt)), 'k|', ms=10, label='crossing known (fused)')
    ax[1].set_ylabel('θ̂ − θ [rad]')
    ax[1].set_xlim(0, 80)
    ax[1].legend(fontsize=8)
    ax[2].plot(t, rec['y'], lw=0.3, label='y_cap')
    ax[2].plot(t, runs['HYB'][0][:, C.EST_OUT.index('dog_response')] * 100, lw=0.6, label='DOG response × 100')
    ax[2].set_xlim(0, 80)
    ax[2].set_xlabel('time after the cut [ms]')
    ax[2].legend(fontsize=8)
    files.append(save_figure(fig, os.path.join(out_dir, 'case_b_fig4_10.png')))
    # Fig. 4.11 / 4.12
    fig, ax = plt.subplots(1, 2, figsize=(12, 4))
    sg = [r['sigma'] for r in st['sigma_dog']]
    for s in range(C.SEGMENTS):
        ax[0].plot(sg, [r['var'][s] for r in st['sigma_dog']], 'o-', label=f'segment {s + 1}')
        ax[1].plot(sg, [r['nrmse'][s] for r in st['sigma_dog']], 'o-', label=f'segment {s + 1}')
    ax[0].set_yscale('log')
    ax[0].set_xlabel('σ_DOG [samples]')
    ax[0].set_ylabel('var(e_θ,th) [rad²]')
    ax[0].set_title('Fig. 4.11')
    ax[1].set_xlabel('σ_DOG [samples]')
    ax[1].set_ylabel('θ NRMSE (HYB)')
    ax[1].set_title('Fig. 4.12')
    for a in ax:
        a.legend(fontsize=8)
    files.append(save_figure(fig, os.path.join(out_dir, 'case_b_fig4_11_12.png')))
    return files


def detection_stats(det):
    """Per segment and overall: n, mean/var of e_t,th and e_theta,th (vs truth), KS p-values,
    and Canny's var(e_theta,th) (Eq. 65) averaged over the detections' amplitudes."""
    from scipy import stats
    rows = []
    for s in list(range(C.SEGMENTS)) + [None]:
        d = det if s is None else det[det[:, 6] == s]
        et, eth = d[:, 3], d[:, 4]
        et = et[np.isfinite(et)]
        if len(eth) < 3:
            rows.append((s, len(eth)) + (math.nan,) * 7)
            continue
        ks_t = stats.kstest((et - et.mean()) / et.std(), 'norm').pvalue
        ks = stats.kstest((eth - eth.mean()) / eth.std(), 'norm').pvalue
        rows.append((s, len(eth), float(et.mean()), float(et.var()), float(eth.mean()), float(eth.var()), float(ks_t), float(ks),
                     float(np.nanmean(d[:, 8]))))
    return rows


#: the significance level of the report's KS tests
KS_ALPHA = 0.05


def ks_sentence(ds, alpha=KS_ALPHA):
    """The KS tests of `detection_stats` rows in words, at level `alpha`: whether the pooled row
    rejects normality (which mixing segments of different variance should make it do) and in
    which segments e_theta,th is rejected (the Fig. 4.9 test); NaN p-values are segments with
    too few detections to test."""
    pooled = next(r for r in ds if r[0] is None)
    segs = [r for r in ds if r[0] is not None]
    p_t, p_th = pooled[6], pooled[7]
    rej = [name for name, p in (('e_t,th', p_t), ('e_θ,th', p_th)) if p < alpha]
    keep = [name for name, p in (('e_t,th', p_t), ('e_θ,th', p_th)) if p >= alpha]
    ps = f'p = {p_t:.3f} for e_t,th, {p_th:.3f} for e_θ,th, at the {100 * alpha:g} % level'
    if rej and not keep:
        out = f'The pooled row mixes segments of different variance: its KS tests reject normality ({ps}), as the mixture must.'
    elif rej:
        out = (f'The pooled row mixes segments of different variance: its KS test rejects normality of {claims.join(rej)} '
               f'but not of {claims.join(keep)} ({ps}).')
    else:
        out = (f'The pooled row mixes segments of different variance, yet its KS tests do not reject normality ({ps}): '
               'too few detections to see the mixture.')
    tested = [r for r in segs if math.isfinite(r[7])]
    bad = [str(r[0] + 1) for r in tested if r[7] < alpha]
    if not tested:
        return out + ' No segment has enough detections for the Fig. 4.9 test.'
    if bad:
        return out + (f' The per-segment rows are the Fig. 4.9 test: it rejects normality of e_θ,th in segment '
                      f'{claims.join(bad)} of {len(tested)} (p < {alpha:g}).')
    return out + f' The per-segment rows are the Fig. 4.9 test: it rejects normality of e_θ,th in none of the {len(tested)} segments.'


#: the population's metrics (name, what, dissertation's value)
METRICS = [('ekf_rmse', 'Table 4.3 EKF θ RMSE overall [rad]', TABLE_4_3['EKF'][4]),
           ('hyb_rmse', 'Table 4.3 HYB θ RMSE overall [rad]', TABLE_4_3['HYB'][4]),
           ('reduction_pct', 'Table 4.3 HYB vs EKF reduction overall [%]', TABLE_4_3['red'][4])]


def pipeline(quick):
    """The population sweep's point: identification on the training trials, then the EKF and the
    hybrid EKF on the test trials, on the device the FMUs carry (`memscosim.devices`)."""
    return metrics(run_experiment(n_test=3 if quick else 10, names=['EKF', 'HYB'], log=lambda m: None))


def metrics(ex):
    """METRICS of a `run_experiment` result (the report's headline and a population point alike)."""
    e, h = (float(ex['table'][k]['rmse'][4]) for k in ('EKF', 'HYB'))
    return dict(ekf_rmse=e, hyb_rmse=h, reduction_pct=100.0 * (e - h) / e)


def section(out_dir, quick, scheduler=None, workers=None):
    """(markdown lines, params dict); writes PNG and CSV into out_dir."""
    os.makedirs(out_dir, exist_ok=True)
    n_test = 3 if quick else 10
    names = ['EKF', 'HYB', 'HYB σ15 (Table 4.2)', 'EKF exact', 'HYB exact', f'EKF {FULL_J}', f'HYB {FULL_J}'] if quick else None
    ex = run_experiment(n_test=n_test, names=names, log=lambda m: print('[case B]', m, flush=True))
    ident = ex['ident']
    with open(PARAMS_FILE, 'w') as fh:
        json.dump(ident, fh, indent=2)
    st = run_studies(quick, scheduler=scheduler, workers=workers)
    files = plots(out_dir, ex, st)
    tab, th = ex['table'], ex['th']
    write_rows(os.path.join(out_dir, 'case_b_table_4_3.csv'), ['estimator', 'seg1', 'seg2', 'seg3', 'seg4', 'overall', 'th_seg1', 'th_seg2', 'th_seg3', 'th_seg4', 'th_overall'],
              [[k] + list(v['rmse']) + list(th[k]) for k, v in tab.items()])
    write_rows(os.path.join(out_dir, 'case_b_fig4_6a.csv'), ['noise_factor', 'fs_Hz', 'var_theta_rad2', 'canny_rad2', 'detections'],
              [[r['kind'][4:], r['fs'], r['var_theta'], r['canny'], r['n']] for r in st['fs']])
    write_rows(os.path.join(out_dir, 'case_b_fig4_6b.csv'), ['N_theta_multiplier', 'N_theta_per_rad'] + [f'{a}_{k}' for k in ('x0.1', 'x1', 'x10') for a in ('var', 'canny')],
              [[r['multiplier'], r['N_theta']] + [r[f'{a}_{k}'] for k in ('x0.1', 'x1', 'x10') for a in ('var', 'canny')] for r in st['n_theta']])
    write_rows(os.path.join(out_dir, 'case_b_fig4_11_12.csv'), ['sigma_dog'] + [f'var_seg{s + 1}' for s in range(4)] + [f'nrmse_seg{s + 1}' for s in range(4)],
              [[r['sigma']] + list(r['var']) + list(r['nrmse']) for r in st['sigma_dog']])
    ds = detection_stats(ex['det'])
    write_rows(os.path.join(out_dir, 'case_b_detection_stats.csv'), ['segment', 'n', 'mean_e_t_s', 'var_e_t_s2', 'mean_e_theta_rad', 'var_e_theta_rad2', 'ks_p_e_t', 'ks_p_e_theta', 'canny_var_e_theta_rad2'],
              [[('all' if r[0] is None else r[0] + 1)] + list(r[1:]) for r in ds])
    snr = ex['snr']
    md = ['## Case B — threshold sensing on the micro-scanner (Table 4.3, Figs. 4.5–4.12)', '',
          f'Chain through fmpy: `MicroScannerPlant` (scanner_ch4, MuJoCo, its drive amplifier {C.PLANT["amp_bandwidth"] / 1e6:g} MHz '
          f'with {1e6 * C.PLANT["amp_noise"]:g} µV/√Hz of noise) → `CombSensor` → `ThresholdEstimator`. The truth is richer than the '
          f'estimator: the comb is the logistic gain of Eq. 74 (`profile = {C.SENSOR["profile"]}`, N_g {C.SENSOR["N_g"]:.4g} V·s/rad, '
          f'N_θ {C.SENSOR["N_theta"]:g} /rad: linear capacitance flanks and a rounded maximum, not the estimator\'s Gaussian) '
          f'with a drive feedthrough k_ft = {C.SENSOR["k_ft"]:g} s (1 fF between drive and sense lines), which turns the '
          f'amplifier\'s decay at the cut into a spike on y_cap; the identification fits its Gaussian to it as it would to a lab record. '
          f'Power cut-off after 0–60 V swept {C.F_START:.0f} → {C.F_HOLD:.0f} Hz and held {C.HOLD} s; {n_test} test trials '
          f'(cut at different phases, sensor seeds 1001…), 80 ms at 500 kHz, 4 segments of 20 ms; power SNR '
          f'(mean y_clean²/σ_n²) of the segments {" / ".join(f"{x:.1f}" for x in snr)} (dissertation 85 / 22 / 5 / 1). '
          'Errors against the MuJoCo truth; θ_RMSE,th over the 50 samples after each step in which a crossing became known '
          '(causal outputs: a crossing is fused 200 samples after it happened).', '',
          '### Identified parameters beside the truth', '',
          '| quantity | identified | truth | error |', '|---|---|---|---|']
    tr = I.TRUTH_FOR_REPORT
    slope = I.gain_slope(dict(profile=1, C0=ident['C0'], theta0=ident['theta0'], R_s=I.DESIGN['R_s'], V_bias=I.DESIGN['V_bias']))
    for name, a, b, unit, sc in (('f_n (free decay)', ident['f_n'], tr['f_n_free'], 'Hz', 1), ('ζ', ident['zeta'], tr['zeta'], '', 1),
                                 ('C0', ident['C0'], tr['C0'], 'pF', 1e12), ('θ0', ident['theta0'], tr['theta0'], 'rad', 1),
                                 ('gain slope d(y_cap/ω)/dθ at θ_th', slope, tr['gain_slope'], 'V·s/rad²', 1),
                                 ('θ_th (mean angle of peak C_s)', ident['theta_th'], tr['theta_th'], 'mrad', 1e3),
                                 ('θ_th (Gaussian centre)', ident['theta_center'], tr['theta_th'], 'mrad', 1e3),
                                 ('σ_n = √R_cap', math.sqrt(ident['R_cap']), tr['sigma_n'], 'V', 1),
                                 ('PSD delay', ident['psd_delay'], tr['psd_delay'], 'ms', 1e3), ('PSD bias', ident['psd_offset'], tr['psd_bias'], 'mrad', 1e3)):
        if b is None:
            md.append(f'| {name} | {a * sc:.5g} {unit} | — (the truth is not a Gaussian) | — |')
        else:
            md.append(f'| {name} | {a * sc:.5g} {unit} | {b * sc:.5g} {unit} | {100 * (a / b - 1):+.2f} % |')
    md += ['', f"The identified Gaussian's y_cap gain h(θ) = y_cap/ω misses the truth's by {100 * I.gain_fit_error(ident):.1f} % RMS over "
           '±0.16 rad (the motion after the cut): the error of the estimator\'s model family, which no identification removes.']
    md += ['', f"Estimator-only values: ζ of the Euler model (Eq. 70) matched to the decay ζ + ωn·Ts/2 = {ident['zeta_model']:.5f}; "
           f"Q_ω = {ident['Q_omega']:g} (rad/s)² (grid, plain EKF vs the reference); σ_DOG = {ident['dog_sigma']:g} samples (of "
           + ', '.join(f"{c['sigma']:g}: train RMSE {c['train_rmse']:.5f}, R_θ,th {c['R_theta_th']:.2e}" for c in ident['sigma_candidates'])
           + f"); R_θ,th = {ident['R_theta_th']:.3e} rad² "
           f"(peak-slope crossing model, sub-sample fusion), {ident['R_theta_th_t41']:.3e} rad² (Table 4.1 literal); "
           f"DOG floor {ident['dog_min_response']:.3e} V/sample (5 σ of the response to the zero-input record). Design values, given "
           'to the estimator as such (`case_b.ident.DESIGN`; no experiment identifies them): R_s, V_bias (the circuit\'s known '
           'components), Cb (Eq. 73 fixes C_s only up to a constant; only dC_s/dθ enters y_cap), and J, Cdr0, θ0_dr '
           '(SPEC §5.1\'s feasible point; they enter only the drive torque, zero after the cut).', '',
           '### Table 4.3 — θ RMSE [rad]', '',
           '| estimator | SNR 85 | SNR 22 | SNR 5 | SNR 1 | overall | θ_RMSE,th overall |', '|---|---|---|---|---|---|---|',
           '| dissertation EKF | ' + ' | '.join(f'{x:.4f}' for x in TABLE_4_3['EKF']) + f" | {TABLE_4_3['EKF_th'][4]:.4f} |",
           '| dissertation HYB | ' + ' | '.join(f'{x:.4f}' for x in TABLE_4_3['HYB']) + f" | {TABLE_4_3['HYB_th'][4]:.4f} |",
           '| dissertation reduction (as printed) | ' + ' | '.join(f'{x:.1f} %' for x in TABLE_4_3['red']) + f" | {TABLE_4_3['red_th'][4]:.1f} % |"]
    for name, v in tab.items():
        md.append(f'| {name} | ' + ' | '.join(f'{x:.5f}' for x in v['rmse']) + f' | {th[name][4]:.5f} |')
    for a, b in (('EKF', 'HYB'), ('EKF', 'HYB σ15 (Table 4.2)'), ('EKF exact', 'HYB exact'), ('EKF Eq.70 literal', 'HYB Eq.70 literal'),
                 ('EKF', 'HYB Table 4.1'), (f'EKF {FULL_J}', f'HYB {FULL_J}'), ('EKF', f'EKF {FULL_J}'), ('HYB', f'HYB {FULL_J}')):
        if a in tab and b in tab:
            md.append(f'| reduction {b} vs {a} | ' + ' | '.join(f'{x:+.1f} %' for x in reduction(tab[a]['rmse'], tab[b]['rmse']))
                      + f' | {reduction([th[a][4]], [th[b][4]])[0]:+.1f} % |')
    md += ['', f'Rows without “{FULL_J}” use `jacobian = 1`, Table 4.1’s pseudo-linear y_cap row H = [0, h_cap(θ̂⁻)]; the '
           f'“{FULL_J}” rows (`jacobian = 2`) the Jacobian of h_cap(θ)·ω, H = [h_cap′(θ̂⁻)·ω̂⁻, h_cap(θ̂⁻)], with the same '
           'identified parameters (Q_ω and R_θ,th were identified with the pseudo-linear filter) and the same initial state.']
    md += ['', 'NRMSE (Eq. 77) per segment: ' + '; '.join(f"{k} " + ' / '.join(f'{x:.4f}' for x in v['nrmse']) for k, v in tab.items() if k in ('EKF', 'HYB')), '',
           '### Detection errors (HYB, test trials, against the truth; Fig. 4.9)', '',
           '| segment | n | mean e_t,th [µs] | var e_t,th [µs²] | mean e_θ,th [mrad] | var e_θ,th [rad²] | KS p (e_t) | KS p (e_θ) | Canny var e_θ,th (Eq. 65) [rad²] |',
           '|---|---|---|---|---|---|---|---|---|']
    for r in ds:
        md.append(f"| {'all' if r[0] is None else r[0] + 1} | {r[1]} | {r[2] * 1e6:+.3f} | {r[3] * 1e12:.3f} | {r[4] * 1e3:+.4f} | {r[5]:.3e} | {r[6]:.3f} | {r[7]:.3f} | {r[8]:.3e} |")
    md += ['', 'e_t,th: detected instant − the truth’s crossing of the identified θ_th; e_θ,th: truth angle at the detected instant − '
           'the angle fused (peak-slope model). ' + ks_sentence(ds) + ' e_t,th alternates its sign with the direction of motion '
           '(the peak-slope offset is an angle), which widens and flattens its distribution.']
    base = [r for r in st['fs'] if r['kind'] == 'fs_x1' and r['fs'] == 500e3]
    if base:
        md += ['', f"Canny (Eq. 65) at the Table 4.2 baseline (sinusoid 0.15 rad, 500 kHz, w 400, σ 15): predicted var(e_θ,th) "
               f"{base[0]['canny']:.3e} rad², simulated {base[0]['var_theta']:.3e} rad²."]
    best = {}
    for kind in ('fs_x0.1', 'fs_x1', 'fs_x10'):
        rows = [r for r in st['fs'] if r['kind'] == kind and np.isfinite(r['var_theta'])]
        if rows:
            b = min(rows, key=lambda r: r['var_theta'])
            best[kind] = b['fs']
    md += ['', 'Optimal sampling rate (smallest var(e_θ,th), window scaled with the rate): ' +
           ', '.join(f'σ_n × {k[4:]}: {v / 1e3:.0f} kHz' for k, v in best.items()) + ' (dissertation: ~1.25 MHz).', '']
    mm = None
    if not quick:
        mm = own_family_experiment(n_test=n_test, log=lambda m: print('[case B own family]', m, flush=True))
        t2, i2 = mm['table'], mm['ident']
        g = C.SENSOR_GAUSSIAN
        md += ['### The truth in the estimator\'s own family: Gaussian comb, no feedthrough', '',
               f"Table 4.3's truth is not the estimator's model; for comparison, the same identification and test on a CombSensor "
               f"with the estimator's own profile (`profile = 1`, C0 {g['C0'] * 1e12:g} pF, θ0 {g['theta0']:g} rad, `k_ft = 0`): "
               f"segment SNR {' / '.join(f'{x:.1f}' for x in mm['snr'])}. Identified C0 "
               f"{i2['C0'] * 1e12:.3f} pF, θ0 {i2['theta0']:.4f} rad, θ_th {i2['theta_th'] * 1e3:.4f} mrad (truth 3.7), "
               f"Q_ω {i2['Q_omega']:g}, σ_DOG {i2['dog_sigma']:g}, R_θ,th {i2['R_theta_th']:.3e} rad².", '',
               '| estimator | SNR 85 | SNR 22 | SNR 5 | SNR 1 | overall | θ_RMSE,th overall |', '|---|---|---|---|---|---|---|']
        for name, v in t2.items():
            md.append(f'| {name} | ' + ' | '.join(f'{x:.5f}' for x in v['rmse']) + f" | {mm['th'][name][4]:.5f} |")
        md.append('| reduction | ' + ' | '.join(f'{x:+.1f} %' for x in reduction(t2['EKF']['rmse'], t2['HYB']['rmse']))
                  + f" | {reduction([mm['th']['EKF'][4]], [mm['th']['HYB'][4]])[0]:+.1f} % |")
        md.append('')
    md += [f'![{f}]({f})' for f in files]
    params = dict(ident={k: v for k, v in ident.items()}, sensor=C.SENSOR, plant=C.PLANT,
                  schedule=dict(f_start=C.F_START, f_hold=C.F_HOLD, rate=C.RATE, hold=C.HOLD, h_sweep=C.H_SWEEP),
                  psd=dict(delay=C.PSD_DELAY, bias=C.PSD_BIAS, noise=C.PSD_NOISE), train_trials=list(I.TRAIN_TRIALS),
                  test_trials=list(TEST_TRIALS[:n_test]), seeds='plant 1; sensor 1000 + trial; PSD 5000 + trial; zero-input 77',
                  variants={k: v for k, v in ex['variants'].items()}, studies=st, quick=quick,
                  own_family=None if mm is None else dict(sensor=C.SENSOR_GAUSSIAN, ident=mm['ident'],
                                                        rmse={k: v['rmse'].tolist() for k, v in mm['table'].items()}),
                  headline=dict(metrics=metrics(ex), records=f'{n_test} test trials of {1e3 * C.RECORD:.0f} ms after the '
                                                             f'power cut; identification on 3 training trials'))
    return md, params
