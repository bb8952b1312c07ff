"""Case A sensitivity study of Fig. 3.16: the standard deviation of the gyro scale-factor error
(ppm) against the sensor noise variance, through three mechanisms (dissertation §3.6, [60]):

  'D_n'         the gap identified from a noisy record (eta exact), the EKF on noise-free data;
  'eta'         the gain identified from a noisy record (D_n exact), the EKF on noise-free data;
  'stochastic'  a perfectly identified model, the EKF on noisy data.

"Exact" and "perfectly identified" mean the plant's and sensor's true values (ωn, ζ, b_c, D_n, η
and the LDV's delay and bias): this is a study of error mechanisms, as in the dissertation, not an
estimate — the product's estimator never gets them (case_a.ident, case_a.calib).

Each point (mechanism, noise sigma, seed) is a pure function of its arguments: the noise-free
chain records (MuJoCo plant -> sensor with noise 0: one identification record, 1.2 V, and one
calibration trial per amplitude) are simulated once and cached on disk; a point adds its own
white sensor noise (the sensor FMU's noise model: additive, Gaussian, independent per channel and
sample) and the LDV's nominal noise with its seed, identifies what its mechanism asks, runs the
StageEstimator FMU on the calibration trials, and returns the scale factor by stage against the
gyro's true-rate scale factor, in ppm. The standard deviation over the seeds at each noise level
is the figure; the sweep runs as a Dask task graph (memscosim.sweeps).
"""
import hashlib
import json
import os

import numpy as np

from .. import RESULTS
from .calib import gyro_samples, pp_averaged, scale_factor
from .cosim import CH, IDEAL_DRIVE, TS
from .ident import (ETA_NOM, F_DRIVE, LDV_BIAS, LDV_DELAY, LDV_NOISE, TRUE_FOR_REPORT, feedthrough_cancel, model_steady_state,
                    feedthrough_experiment, identify_gap_gain, run_estimator_offline, true_dn)
from ..output import pyplot, save_figure

MECHANISMS = ('D_n', 'eta', 'stochastic')
SETTINGS = dict(temperature=22.9, ident_record=0.2, trial_record=0.08, amps=(1.0, 1.15, 1.3), Q=3.3e-5,
                skip=1250)
FULL_SIGMAS = (3e-5, 1e-4, 3e-4, 1e-3)
QUICK_SIGMAS = (1e-4, 1e-3)
#: what the study gives the estimator, said where its figure is shown (case_a.report). The true
#: parameters are the study's design, not a shortcut: identifying every point (case_a.ident.identify,
#: ~35 s each, 96 points in the full variant) would cost more than the rest of the report, and would
#: mix the identification errors of every parameter into each mechanism, which the figure separates
HONESTY = ('The estimator is given the plant\'s true parameters, by design: this isolates the sensor-noise mechanism. '
           'Every point gives the StageEstimator the plant\'s and the sensor\'s true ωn, ζ, b_c, D_n and η and the LDV\'s '
           'true delay and bias, except the one quantity the D_n and η mechanisms identify from a noisy record (the '
           'stochastic mechanism identifies nothing: the EKF runs on noisy data); Q is fixed at '
           f'{SETTINGS["Q"]:g} V² (the order case A\'s covariance matching identifies), R = 2σ² from the true noise level; '
           'the stage is driven without its PZT amplifier (the estimator\'s model of the drive holds). '
           'A study of error mechanisms, as in the dissertation, not an estimate of what the identified estimator '
           'achieves: that is Table 3.6 above.')


def _key(settings):
    """The cache key: the settings, the chain's plant defaults and the FMUs' builds."""
    from .. import fmu_path
    from .cosim import PLANT_DEFAULTS
    h = hashlib.sha1(json.dumps(dict(settings, plant=dict(PLANT_DEFAULTS, **IDEAL_DRIVE)), sort_keys=True).encode())
    for ident in ('PiezoStagePlant', 'ParallelPlateSensor'):
        with open(fmu_path(ident), 'rb') as fh:
            h.update(hashlib.sha256(fh.read()).digest())
    return h.hexdigest()[:12]


def records(settings=SETTINGS, cache_dir=None):
    """The noise-free chain records for `settings` (cached as npz; computed if missing)."""
    cache_dir = cache_dir or os.path.join(RESULTS, 'cache')
    os.makedirs(cache_dir, exist_ok=True)
    path = os.path.join(cache_dir, f"case_a_sensitivity_{_key(settings)}.npz")
    if not os.path.exists(path):
        T = settings['temperature']
        arrays = {}
        # the ideal drive: a study of the estimator's parameter errors, on the model it has
        exps = [('ident', feedthrough_experiment(temperature=T, record=settings['ident_record'], noise=0.0,
                                                 plant=IDEAL_DRIVE))]
        for i, a in enumerate(settings['amps']):
            exps.append((f'trial{i}', feedthrough_experiment(temperature=T, amp=a, record=settings['trial_record'],
                                                             noise=0.0, plant=IDEAL_DRIVE)))
        for name, e in exps:
            for k in ('t_y', 'u', 'y_on', 'y_off', 't_ldv', 'ldv', 'truth_omega', 'gyro'):
                arrays[f'{name}.{k}'] = e[k]
            arrays[f'{name}.amp'] = np.array(e['amp'])
        tmp = path + f'.{os.getpid()}.tmp.npz'
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
    if path in _LOADED:             # read once per process (every point of a sweep uses them)
        return _LOADED[path]
    with np.load(path) as z:
        out = {}
        for k in z.files:
            name, field = k.split('.', 1)
            out.setdefault(name, {})[field] = z[k]
    for e in out.values():
        e['amp'] = float(e['amp'])
        e['freq'] = F_DRIVE
    _LOADED[path] = out
    return out


_LOADED = {}


def perfect_params(temperature):
    p = dict(omega_n=TRUE_FOR_REPORT['omega_n'], zeta=TRUE_FOR_REPORT['zeta'], b_c=TRUE_FOR_REPORT['b_c'])
    for c in CH:
        p[f'D_n_{c}'] = true_dn(temperature)
        p[f'eta_{c}'] = ETA_NOM
    return p


def _noisy(e, sigma, rng):
    e = dict(e)
    e['y_on'] = e['y_on'] + rng.normal(0.0, sigma, e['y_on'].shape)
    e['y_off'] = e['y_off'] + rng.normal(0.0, sigma, e['y_off'].shape)
    e['ldv'] = e['ldv'] + rng.normal(0.0, LDV_NOISE, e['ldv'].shape)
    return e


def point(mechanism, sigma, seed, settings=SETTINGS):
    """One Monte-Carlo sample: the scale-factor error [ppm] of mechanism at sensor noise sigma [V]."""
    if mechanism not in MECHANISMS:
        raise ValueError(f'mechanism {mechanism!r}: one of {MECHANISMS}')
    rec = records(settings)
    rng = np.random.default_rng([seed, int(round(sigma * 1e9)), MECHANISMS.index(mechanism)])
    T, skip = settings['temperature'], settings['skip']
    est = perfect_params(T)
    ident = {}
    if mechanism in ('D_n', 'eta'):
        gg = identify_gap_gain(_noisy(rec['ident'], sigma, rng), LDV_DELAY, LDV_BIAS,
                               dn_fixed=None if mechanism == 'D_n' else true_dn(T))
        for c in CH:
            if mechanism == 'D_n':
                est[f'D_n_{c}'] = gg[c]['D_n']
            else:
                est[f'eta_{c}'] = gg[c]['eta']
            ident[c] = gg[c]['D_n' if mechanism == 'D_n' else 'eta']
    pp_s, pp_t, pp_g = [], [], []
    for i in range(len(settings['amps'])):
        e = rec[f'trial{i}']
        if mechanism == 'stochastic':
            e = _noisy(e, sigma, rng)
        dsig = feedthrough_cancel(e['y_on'], e['y_off'])
        th0, om0 = model_steady_state(est, e['amp'], F_DRIVE, e['t_y'][0])
        out = run_estimator_offline(e['u'], dsig, dict(est, Q=settings['Q'], R=2 * sigma ** 2, theta_init=th0,
                                                       omega_init=om0, P_theta_init=(0.02 * th0) ** 2 + 1e-12,
                                                       P_omega_init=(0.02 * om0) ** 2 + 1e-6))
        pp_s.append(pp_averaged(e['t_y'][skip:] + TS, out[skip:, 1]))
        pp_t.append(pp_averaged(e['t_ldv'][skip:], e['truth_omega'][skip:]))
        tg, g = gyro_samples(e['t_ldv'][skip:], e['gyro'][skip:, 1])
        pp_g.append(pp_averaged(tg, g))
    sf_s, _ = scale_factor(pp_s, pp_g)
    sf_t, _ = scale_factor(pp_t, pp_g)
    return dict(mechanism=mechanism, sigma=sigma, noise_var=sigma ** 2, seed=seed,
                ppm=1e6 * (sf_s / sf_t - 1), **{f'ident_{c}': ident.get(c) for c in CH})


def points(sigmas, seeds, mechanisms=MECHANISMS):
    return [dict(mechanism=m, sigma=s, seed=k) for m in mechanisms for s in sigmas for k in range(seeds)]


def summarize(rows):
    """Per (mechanism, sigma): sd and mean of the ppm over the seeds."""
    out = []
    for m in MECHANISMS:
        for s in sorted({r['sigma'] for r in rows if r['mechanism'] == m}):
            v = np.array([r['ppm'] for r in rows if r['mechanism'] == m and r['sigma'] == s])
            out.append(dict(mechanism=m, sigma=s, noise_var=s * s, n=len(v), sd_ppm=float(np.std(v, ddof=1)) if len(v) > 1 else float('nan'),
                            mean_ppm=float(np.mean(v))))
    return out


def plot(summary, path):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for m, mk in zip(MECHANISMS, 'os^'):
        s = [r for r in summary if r['mechanism'] == m]
        ax.loglog([r['noise_var'] for r in s], [r['sd_ppm'] for r in s], mk + '-', label={
            'D_n': 'identification of D_n', 'eta': 'identification of eta (gain)', 'stochastic': 'EKF stochastic error'}[m])
    ax.axvline((1e-4) ** 2, color='0.6', ls=':', label='our documented noise (1e-4 V)')
    ax.set_xlabel('sensor noise variance [V²]')
    ax.set_ylabel('sd of scale-factor error [ppm]')
    ax.set_title('Fig. 3.16 — scale-factor error vs sensor noise\n(estimator given the true parameters, by design)',
                 fontsize=10)
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path, dpi=120)
    return path


def sweep(sigmas, seeds, scheduler=None, workers=None, progress=True):
    from ..sweeps import run_sweep
    records(SETTINGS)            # once, before the workers read the cache
    rows = run_sweep(point, points(sigmas, seeds), scheduler=scheduler, workers=workers,
                     label='fig3.16', progress=progress)
    return rows, summarize(rows)


if __name__ == '__main__':
    import argparse
    from ..output import write_csv
    ap = argparse.ArgumentParser(description='Fig. 3.16 sensitivity sweep (Dask)')
    ap.add_argument('--scheduler', default=None, help="tcp://host:8786, or 'serial'; default: a local cluster")
    ap.add_argument('--workers', type=int, default=None)
    ap.add_argument('--seeds', type=int, default=6)
    ap.add_argument('--quick', action='store_true')
    ap.add_argument('--out', default=os.path.join(RESULTS, 'fig_3_16'))
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    rows, summ = sweep(QUICK_SIGMAS if a.quick else FULL_SIGMAS, a.seeds, a.scheduler, a.workers)
    write_csv(os.path.join(a.out, 'fig_3_16_points.csv'), rows)
    write_csv(os.path.join(a.out, 'fig_3_16.csv'), summ)
    plot(summ, os.path.join(a.out, 'fig_3_16.png'))
    for r in summ:
        print(f"{r['mechanism']:10s} sigma {r['sigma']:.1e} V: sd {r['sd_ppm']:8.1f} ppm (mean {r['mean_ppm']:+8.1f}, n {r['n']})")
