"""Case A in-situ gyroscope calibration (SPEC §4.4, dissertation §3.6, Table 3.6, Fig. 3.15).

At each temperature: the estimator's parameters are identified at that temperature (case_a.ident;
the gap of the sensor changes with temperature), then trials at 1700 Hz with amplitudes between
1.0 and 1.3 V. In each trial (a bias on/off record pair, the estimator run on the feedthrough-
cancelled signal) the peak-to-peak omega is taken from the on-stage gyro (PiezoStagePlant's
gyro_y, the main-axis rate after the IMU error model), from the stage's estimate, and from the
corrected LDV. Least squares Theta = (Omega^T Omega)^-1 Omega^T omega_IMU_pp, Omega = [omega_ref_pp, 1]
gives the scale factor and bias, by stage and by LDV.

Peak-to-peak: the gyro is sampled at ~8 kHz (4.7 samples per drive period), the stage and the LDV
at 625 kHz. To treat all three alike, each signal is fitted on its own sample instants by a Fourier
series at the drive frequency (3 harmonics; the gyro's instants are where its held output changes),
evaluated on one cycle at the 625 kHz grid (368 points), and the crest and trough are each
averaged over +-15 samples (SPEC §4.4). The +-15-sample averaging lowers every pp by the same
factor (about 1.1 %), so it cancels in the scale-factor ratio between stage and LDV.
"""
import math

import numpy as np

from .cosim import TS
from .ident import (F_DRIVE, _eval_fourier, _fourier, correct_ldv, feedthrough_cancel,
                    feedthrough_experiment, run_estimator_offline, steady_state_init)

DISSERTATION = dict(ppm_22_9=-340.0, ppm_35_7=220.0, ppm_rms=286.0, sf_ldv=(1.00000, 0.94571))


def pp_averaged(t, x, freq=F_DRIVE, harmonics=3, half=15):
    coef = _fourier(t, x, freq, harmonics)
    m = int(round(1.0 / (freq * TS)))
    tc = np.arange(m) / (m * freq)
    w = _eval_fourier(coef, tc, freq)
    i, j = int(np.argmax(w)), int(np.argmin(w))
    idx = np.arange(-half, half + 1)
    return float(np.mean(w[(i + idx) % m]) - np.mean(w[(j + idx) % m]))


def gyro_samples(t, g):
    """Sample instants (the row where the held value changes, minus half a step) and values."""
    ch = np.nonzero(np.diff(g) != 0)[0] + 1
    return t[ch] - TS / 2, g[ch]


def trial(params, amp, temperature, record=0.16, seed=0, skip=1250, plant=None, noise=1.0):
    """One calibration trial at drive level `amp` and frequency params['f_drive'] (the
    identification's; the design's F_DRIVE when absent)."""
    exp = feedthrough_experiment(temperature=temperature, amp=amp, record=record, seed=1000 + seed,
                                 ldv_seed=2000 + seed, plant=plant, noise=noise,
                                 freq=params.get('f_drive', F_DRIVE))
    dsig = feedthrough_cancel(exp['y_on'], exp['y_off'])
    est = params['estimator']
    out = run_estimator_offline(exp['u'], dsig, dict(est, R=2 * est['R'], **steady_state_init(est, exp)))
    t_est = exp['t_y'][skip:] + TS
    tl, wl = correct_ldv(exp['t_ldv'], exp['ldv'], params['ldv_delay'], params['ldv_bias'])
    tg, g = gyro_samples(exp['t_ldv'][skip:], exp['gyro'][skip:, 1])
    f = exp['freq']
    return dict(amp=amp, freq=f, pp_stage=pp_averaged(t_est, out[skip:, 1], f),
                pp_ldv=pp_averaged(tl[skip:], wl[skip:], f), pp_gyro=pp_averaged(tg, g, f),
                pp_truth=pp_averaged(exp['t_ldv'][skip:], exp['truth_omega'][skip:], f))


def scale_factor(pp_ref, pp_imu):
    A = np.column_stack([pp_ref, np.ones(len(pp_ref))])
    (sf, b), *_ = np.linalg.lstsq(A, np.asarray(pp_imu), rcond=None)
    return float(sf), float(b)


def calibrate(params, temperature, amps=(1.0, 1.1, 1.2, 1.3), record=0.16, plant=None, noise=1.0):
    trials = [trial(params, a, temperature, record=record, seed=i, plant=plant, noise=noise)
              for i, a in enumerate(amps)]
    g = [t['pp_gyro'] for t in trials]
    sf_s, b_s = scale_factor([t['pp_stage'] for t in trials], g)
    sf_l, b_l = scale_factor([t['pp_ldv'] for t in trials], g)
    sf_t, b_t = scale_factor([t['pp_truth'] for t in trials], g)
    return dict(temperature=temperature, trials=trials, sf_stage=sf_s, bias_stage=b_s, sf_ldv=sf_l,
                bias_ldv=b_l, sf_truth=sf_t, ppm=1e6 * (sf_s - sf_l) / sf_l)


def format_calibration(results):
    lines = ['case A gyro calibration (scale factor by stage vs by LDV)']
    for r in results:
        lines.append(f"  {r['temperature']:5.1f} C: SF by LDV {r['sf_ldv']:.6f}, by stage {r['sf_stage']:.6f} "
                     f"({r['ppm']:+.0f} ppm; true-rate SF {r['sf_truth']:.6f}); pp bias LDV {r['bias_ldv']:.4f}, "
                     f"stage {r['bias_stage']:.4f} rad/s")
    ppm = [r['ppm'] for r in results]
    lines.append(f"  RMS {math.sqrt(np.mean(np.square(ppm))):.0f} ppm  (dissertation -340 / +220 ppm, RMS 286)")
    if len(results) == 2:
        lines.append(f"  SF shift by LDV {100 * (results[1]['sf_ldv'] / results[0]['sf_ldv'] - 1):+.3f} % "
                     f"(dissertation -5.43 %)")
    return '\n'.join(lines)
