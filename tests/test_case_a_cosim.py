"""Coupled case-A co-simulation through fmpy (SPEC §2): PiezoStagePlant -> ParallelPlateSensor ->
StageEstimator at the estimator's Ts = 1.6 us, 20 ms at 1700 Hz / 1.2 V from rest (the plant's
transient, time constant 1/(zeta wn) = 18.6 ms, is part of the record).

The estimator gets the dissertation's nominal parameters (Table 3.3, D_n = 19.2 um, eta = -2.40752e7),
R = sigma_y^2 of the sensor's documented noise (1e-4 V, seed 3) and Q = 1e-2 V^2 (the value of
tests/test_stage_estimator.py; the plant itself has no process noise, Q only covers the mismatch:
MuJoCo's semi-implicit integration, the 0.06 % off-axis tilt the dual-axis sensor sees and the
estimator does not model).

Tolerance: sigma_ss, the steady-state sd of the a-priori omega error from the discrete Riccati
equation (H = [0, h(0)] of the four channels read from the sensor FMU, the ZOH model at Ts). With
process noise of variance Q the error would be ~sigma_ss; here the plant is noise-free, so the error
must be no larger: omega RMSE after 2 ms of convergence <= 1.5 sigma_ss (the 1.5 leaves room for
the narrow-band error's few independent looks in one record, cf. test_stage_estimator.py), and in any
case below 0.5 % of the omega amplitude; the regression omega_est = alpha*omega + beta has
|alpha - 1| <= 1e-3 (the issue's threshold) and |beta| <= sigma_ss.
"""
import math

import numpy as np
import scipy.linalg as sl

from memscosim import fmu_path
from memscosim.case_a.cosim import CH, IDEAL_DRIVE, NOMINAL_ESTIMATOR, TS, run, sine_drive
from memscosim.slave import Slave

Q, SIGMA_Y = 1e-2, 1e-4
WN, ZETA, BC = 2 * math.pi * 1714.5, 0.005, 3782.5
SKIP = 1250


def sigma_ss():
    m = np.zeros((3, 3))
    m[:2, :2] = np.array([[0.0, 1.0], [-WN * WN, -2 * ZETA * WN]]) * TS
    m[:2, 2] = np.array([0.0, BC]) * TS
    e = sl.expm(m)
    phi, gam = e[:2, :2], e[:2, 2].reshape(2, 1)
    with Slave(fmu_path('ParallelPlateSensor'), 'gain', axes=1) as g:
        g.set(theta_y=0.0, omega_y=1.0)
        h0 = np.array(g.get(*['y_' + c for c in CH]))
    H = np.array([[0.0, h] for h in h0])
    P = sl.solve_discrete_are(phi.T, H.T, gam @ gam.T * Q, SIGMA_Y ** 2 * np.eye(4))
    return math.sqrt(P[1, 1])


def test_coupled_estimate_tracks_plant():
    # the ideal drive: the estimator has the plant's exact parameters and model (the Riccati bound)
    r = run(0.02, sine_drive(1.2, 1700.0), sensor=dict(noise_sigma=SIGMA_Y, seed=3),
            estimator=dict(NOMINAL_ESTIMATOR, Q=Q, R=SIGMA_Y ** 2, jacobian=1), plant=IDEAL_DRIVE)
    truth, est = r['truth_omega'], r['omega']
    assert np.all(np.isfinite(est))
    amp = float(np.max(np.abs(truth[-625:])))  # last two periods
    e = truth[SKIP:] - est[SKIP:]
    rmse = float(np.sqrt(np.mean(e ** 2)))
    A = np.column_stack([truth[SKIP:], np.ones(len(e))])
    alpha, beta = np.linalg.lstsq(A, est[SKIP:], rcond=None)[0]
    s = sigma_ss()
    off = float(np.max(np.abs(r['off_theta'])) / np.max(np.abs(r['truth_theta'])))
    print(f'\ncoupled 20 ms, 1700 Hz 1.2 V: omega amplitude {amp:.2f} rad/s, RMSE {rmse:.4f} rad/s '
          f'(Riccati sd {s:.4f}), alpha {alpha:.6f}, beta {beta:.2e} rad/s, mean NIS '
          f'{np.mean(r["nis"][SKIP:]):.2f} (m = 4), off-axis tilt {100 * off:.3f} %, '
          f'gyro_y range {r["gyro"][:, 1].min():.2f}..{r["gyro"][:, 1].max():.2f} rad/s')
    assert rmse <= 1.5 * s
    assert rmse <= 5e-3 * amp
    assert abs(alpha - 1) <= 1e-3
    assert abs(beta) <= s
    # the gyro follows the main-axis rate (scale factor 1, bias -3.4 deg/s) through its ~8 kHz
    # sample-and-hold: best correlation against the truth delayed by 0 .. one gyro period (78 steps)
    g = r['gyro'][SKIP:, 1]
    cs = [np.corrcoef(g[d:], truth[SKIP:len(truth) - d])[0, 1] for d in range(0, 79)]
    print(f'gyro vs truth: best correlation {max(cs):.4f} at a lag of {int(np.argmax(cs))} steps')
    # a sine held at fs correlates at best sin(x)/x, x = pi f/fs (0.928 for 1700 Hz at 7994 Hz), at a
    # lag of half a gyro period (39 steps)
    x = math.pi * 1700.0 / 7994.0
    assert max(cs) > 0.98 * math.sin(x) / x
    assert 30 <= int(np.argmax(cs)) <= 48
