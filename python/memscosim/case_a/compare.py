"""Case A estimator variants on the same data (issue 5): the dissertation's pseudo-linear
measurement Jacobian H = [0, h(theta^-)] against the full one H = [h'(theta^-) omega^-, h(theta^-)],
and 1, 2 and 4 sensor channels (1A; the outer pair 1A + 2A; all four), each run through the
StageEstimator FMU on one recorded test experiment of the coupled plant -> sensor chain (bias
on/off pair, feedthrough cancelled), with the parameters identified at that temperature.

Scores against the plant's true rate after `skip` samples: omega RMSE, the regression
omega_est = alpha omega + beta, and the peak-to-peak error in ppm (the quantity the gyro
calibration reads, case_a.calib.pp_averaged)."""
import numpy as np

from .calib import pp_averaged
from .cosim import CH, TS
from .ident import F_DRIVE, feedthrough_cancel, feedthrough_experiment, model_steady_state, run_estimator_offline

VARIANTS = [
    ('pseudo-linear, 4 ch', 1, CH),
    ('full Jacobian, 4 ch', 2, CH),
    ('pseudo-linear, 2 ch (1A, 2A)', 1, ('1A', '2A')),
    ('pseudo-linear, 1 ch (1A)', 1, ('1A',)),
    ('full Jacobian, 1 ch (1A)', 2, ('1A',)),
]


def score(truth, est, t):
    A = np.column_stack([truth, np.ones(len(truth))])
    (alpha, beta), *_ = np.linalg.lstsq(A, est, rcond=None)
    pp_t, pp_e = pp_averaged(t, truth), pp_averaged(t, est)
    return dict(rmse=float(np.sqrt(np.mean((truth - est) ** 2))), alpha=float(alpha), beta=float(beta),
                pp_ppm=1e6 * (pp_e / pp_t - 1))


def compare(params, temperature=22.9, amp=1.2, record=0.08, seed=301, skip=1250, variants=VARIANTS, noise=1.0,
            plant=None):
    """Returns (rows, experiment): one row per variant with its label, jacobian, channels and scores."""
    exp = feedthrough_experiment(temperature=temperature, amp=amp, record=record, seed=seed, ldv_seed=seed + 1, plant=plant,
                                 noise=noise)
    dsig = feedthrough_cancel(exp['y_on'], exp['y_off'])
    th0, om0 = model_steady_state(params, amp, F_DRIVE, exp['t_y'][0])
    truth = exp['truth_omega'][skip:]
    t = exp['t_y'][skip:] + TS
    rows = []
    for label, jac, chans in variants:
        p = dict(params, R=2 * params['R'], jacobian=jac, theta_init=th0, omega_init=om0,
                 P_theta_init=(0.02 * th0) ** 2 + 1e-12, P_omega_init=(0.02 * om0) ** 2 + 1e-6,
                 **{f'use_{c}': c in chans for c in CH})
        out = run_estimator_offline(exp['u'], dsig, p)
        rows.append(dict(label=label, jacobian=jac, channels=list(chans), **score(truth, out[skip:, 1], t)))
    return rows, exp


def format_rows(rows):
    out = [f"{'variant':32s} {'omega RMSE':>11s} {'alpha':>9s} {'beta':>9s} {'pp error':>9s}"]
    for r in rows:
        out.append(f"{r['label']:32s} {r['rmse']:9.4f}   {r['alpha']:9.5f} {r['beta']:+9.4f} {r['pp_ppm']:+7.0f} ppm")
    return '\n'.join(out)
