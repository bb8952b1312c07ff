"""StageEstimator (case A EKF, SPEC §3.4, §4.1-4.3) through fmpy on synthetic measurements.

The record: the stage simulated exactly (zero-order hold, Phi and Gamma from scipy's expm of the
augmented matrix, independent of the Rust code) under u = 1.2 V sin(2 pi 1700 Hz t) plus process
noise of variance Q on the input (the estimator's own noise model, Eq. 49), starting on its
steady-state orbit; the four channels' sensing voltages from the ParallelPlateSensor FMU
(single-axis model, axes=1) with its seeded white noise sigma_y. The estimator starts at rest
(theta_init = omega_init = 0) and is told Q and R = sigma_y^2, never the truth.

Tolerances, derived from the noise levels: sigma_ss is the steady-state standard deviation of the
omega error from the discrete Riccati equation linearised at theta = 0 (gains h = eta*C'(0) read
from the sensor FMU). The estimation error is narrow-band at the drive frequency with a coherence
time of thousands of samples, so one 13 ms record is only a few independent looks: its omega RMSE
must lie within [0.25, 4] sigma_ss (the Rust Monte Carlo tests check the mean NEES to 7 %), the
filter's mean P_omega within [0.5, 2] sigma_ss^2, and the mean NIS (white, 6750 samples) within
m +- 8 standard errors, sqrt(2m/6750).
"""
import math

import numpy as np
import pytest
import scipy.linalg as sl

from memscosim import fmu_path
from memscosim.slave import Slave

TS = 1.0 / 625e3
WN, ZETA, BC = 2 * math.pi * 1714.5, 0.005, 3782.5
U_AMP, F_DRIVE = 1.2, 1700.0
Q = 1e-2            # V^2, process noise on the drive input per sample
SIGMA_Y = 1e-4      # V, sensor noise per channel (ParallelPlateSensor noise_sigma)
N = 8000            # 12.8 ms, 22 drive periods
SKIP = 1250         # 2 ms of convergence before the error statistics
CH = ['1A', '1B', '2A', '2B']
OUTS = ['theta', 'omega', 'P_theta', 'P_omega', 'nis']


def zoh(wn=WN, zeta=ZETA, bc=BC, ts=TS):
    """Phi, Gamma of x' = A x + B u with u held over ts: expm([[A, B], [0, 0]] ts)."""
    m = np.zeros((3, 3))
    m[:2, :2] = np.array([[0.0, 1.0], [-wn * wn, -2 * zeta * wn]]) * ts
    m[:2, 2] = np.array([0.0, bc]) * ts
    e = sl.expm(m)
    return e[:2, :2], e[:2, 2]


def steady_state_x0():
    """theta, omega at t = 0 of the continuous steady state under U_AMP sin(w t)."""
    w = 2 * math.pi * F_DRIVE
    g = BC / complex(WN * WN - w * w, 2 * ZETA * WN * w)
    return np.array([U_AMP * g.imag, U_AMP * w * g.real]), U_AMP * w * abs(g)


@pytest.fixture(scope='module')
def record():
    phi, gam = zoh()
    x0, omega_amp = steady_state_x0()
    rng = np.random.default_rng(20240611)
    k = np.arange(N)
    u = U_AMP * np.sin(2 * math.pi * F_DRIVE * k * TS)
    w = rng.normal(0.0, math.sqrt(Q), N)
    xs = np.empty((N + 1, 2))
    ys = np.empty((N, 4))
    x = x0.copy()
    with Slave(fmu_path('ParallelPlateSensor'), 'sensor', axes=1, noise_sigma=SIGMA_Y, seed=17) as s:
        vr_in = [s.vr[n] for n in ('theta_y', 'omega_y')]
        vr_out = [s.vr['y_' + c] for c in CH]
        for i in range(N):
            xs[i] = x
            s.fmu.setReal(vr_in, [x[0], x[1]])
            ys[i] = s.fmu.getReal(vr_out)
            s.step(TS)
            x = phi @ x + gam * (u[i] + w[i])
        xs[N] = x
        # the measurement gains at theta = 0 (noise-free sensor) for the Riccati tolerance
    with Slave(fmu_path('ParallelPlateSensor'), 'gain', axes=1) as g:
        g.set(theta_y=0.0, omega_y=1.0)
        h0 = np.array(g.get(*['y_' + c for c in CH]))
    return dict(u=u, y=ys, x=xs, phi=phi, gam=gam, h0=h0, omega_amp=omega_amp)


def sigma_ss(rec, use):
    """Steady-state sd of the a-priori omega error (DARE, H = [0, h0] of the used channels)."""
    H = np.array([[0.0, h] for h, on in zip(rec['h0'], use) if on])
    G = rec['gam'].reshape(2, 1)
    P = sl.solve_discrete_are(rec['phi'].T, H.T, G @ G.T * Q, SIGMA_Y ** 2 * np.eye(len(H)))
    return math.sqrt(P[1, 1])


def run_estimator(rec, name, **params):
    """Outputs after each step k (they describe t_{k+1}), shape (N, 5)."""
    out = np.empty((N, len(OUTS)))
    with Slave(fmu_path('StageEstimator'), name, Q=Q, R=SIGMA_Y ** 2, **params) as e:
        vr_in = [e.vr[n] for n in ['u_drive'] + ['y_' + c for c in CH]]
        vr_out = [e.vr[n] for n in OUTS]
        first = e.fmu.getReal(vr_out)
        assert first[:4] == [0.0, 0.0, 9e-6, 900.0]  # the initial a-priori estimate at t0
        for i in range(N):
            e.fmu.setReal(vr_in, [rec['u'][i], *rec['y'][i]])
            e.step(TS)
            out[i] = e.fmu.getReal(vr_out)
    return out


CONFIGS = {
    'pseudo-linear, 4 channels': dict(jacobian=1),
    'full Jacobian, 4 channels': dict(jacobian=2),
    'pseudo-linear, channel 1A': dict(jacobian=1, use_1B=False, use_2A=False, use_2B=False),
}


@pytest.fixture(scope='module')
def results(record):
    return {name: run_estimator(record, f'est{i}', **p) for i, (name, p) in enumerate(CONFIGS.items())}


@pytest.mark.parametrize('config', list(CONFIGS))
def test_estimate_converges_and_is_consistent(record, results, config):
    params = CONFIGS[config]
    use = [params.get('use_' + c, True) for c in CH]
    m = sum(use)
    out = results[config]
    truth = record['x'][1:]  # x(t_{k+1}): what the output after step k describes
    th, om, p_th, p_om, nis = out.T
    assert np.all(np.isfinite(out))
    assert np.all(p_th > 0) and np.all(p_om > 0), 'the covariance lost positivity'
    e_th, e_om = truth[:, 0] - th, truth[:, 1] - om
    rmse_om = float(np.sqrt(np.mean(e_om[SKIP:] ** 2)))
    rmse_th = float(np.sqrt(np.mean(e_th[SKIP:] ** 2)))
    sd_filter = float(np.sqrt(np.mean(p_om[SKIP:])))
    s_ss = sigma_ss(record, use)
    nis_mean = float(np.mean(nis[SKIP:]))
    nis_se = math.sqrt(2 * m / (N - SKIP))
    print(f'\n{config}: omega RMSE {rmse_om:.4f} rad/s ({100 * rmse_om / record["omega_amp"]:.3f} % of '
          f'{record["omega_amp"]:.2f}), filter sd {sd_filter:.4f}, Riccati sd {s_ss:.4f}; theta RMSE '
          f'{rmse_th:.3e} rad; mean NIS {nis_mean:.3f} (m = {m}); first theta error {abs(e_th[0]):.2e} rad')
    # converged: from a start at rest (theta error ~1 mrad) to the noise floor
    assert abs(e_th[0]) > 50 * rmse_th
    assert rmse_om < 0.01 * record['omega_amp']
    # the error and the filter's own covariance are what the noise levels predict
    assert 0.25 * s_ss < rmse_om < 4 * s_ss
    assert 0.5 * s_ss ** 2 < np.mean(p_om[SKIP:]) < 2 * s_ss ** 2
    assert abs(nis_mean - m) < 8 * nis_se
    # outputs describe t + h: against x(t_k) the error would be the motion of one sample
    lag_rmse = float(np.sqrt(np.mean((record['x'][:-1, 1] - om)[SKIP:] ** 2)))
    assert lag_rmse > 5 * rmse_om


def test_four_channels_and_jacobians_compared(record, results):
    """Printed side by side on the same record; asserted only what one record can show (the
    Rust Monte Carlo test four_channels_give_lower_error_than_one checks the 1-vs-4 gain)."""
    truth = record['x'][1:]
    rows = []
    for name, out in results.items():
        e = truth[SKIP:, 1] - out[SKIP:, 1]
        rows.append((name, float(np.sqrt(np.mean(e ** 2))), float(np.sqrt(np.mean(out[SKIP:, 3])))))
    print('\nomega after 2 ms on one 12.8 ms record:')
    for name, rmse, sd in rows:
        print(f'  {name:28s} RMSE {rmse:.4f} rad/s   filter sd {sd:.4f} rad/s')
    sd = {name: s for name, _, s in rows}
    # the filter's own uncertainty is lower with four channels than with one
    assert sd['pseudo-linear, 4 channels'] < 0.95 * sd['pseudo-linear, channel 1A']
    # the two linearisations agree closely at these small angle errors
    r = {name: x for name, x, _ in rows}
    assert r['full Jacobian, 4 channels'] == pytest.approx(r['pseudo-linear, 4 channels'], rel=0.2)


def test_step_not_a_multiple_of_Ts_is_refused():
    from fmpy.fmi1 import FMICallException
    with Slave(fmu_path('StageEstimator'), 'steps') as e:
        e.set(u_drive=0.5, y_1A=1e-4, y_2A=-1e-4)
        before = e.get(*OUTS)
        for bad in (1.5 * TS, 0.5 * TS, TS * (1 + 1e-6)):
            with pytest.raises(FMICallException):
                e.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=bad)
            assert e.get(*OUTS) == before, 'a refused step changed the outputs'
        e.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=3 * TS)
        after = e.get(*OUTS)
        assert after != before and all(math.isfinite(v) for v in after)
        assert after[2] > 0 and after[3] > 0


def test_one_step_of_n_samples_equals_n_steps_of_one():
    """Each sample of a step consumes the inputs as set at its start (SPEC §3)."""
    inputs = dict(u_drive=0.9, y_1A=2e-4, y_1B=8e-5, y_2A=-2e-4, y_2B=-8e-5)
    with Slave(fmu_path('StageEstimator'), 'big', jacobian=2) as a, \
            Slave(fmu_path('StageEstimator'), 'small', jacobian=2) as b:
        a.set(**inputs)
        b.set(**inputs)
        a.step(5 * TS)
        for _ in range(5):
            b.step(TS)
        assert a.get(*OUTS) == b.get(*OUTS)
        assert a.time == pytest.approx(b.time, rel=1e-12)


@pytest.mark.parametrize('jacobian', [1, 2])
def test_information_form_update_gives_the_same_estimate(record, results, jacobian):
    """The default update_form = 2 (the joint update of the fused channels in information form,
    the faster one with 4 channels) against update_form = 1, the sequential Joseph updates, on the
    same record: the same estimate to rounding (relative to the motion's amplitude)."""
    name = 'pseudo-linear, 4 channels' if jacobian == 1 else 'full Jacobian, 4 channels'
    inf = results[name]
    ref = run_estimator(record, f'jos{jacobian}', jacobian=jacobian, update_form=1)
    for j in (0, 1):
        scale = np.max(np.abs(ref[:, j]))
        assert np.max(np.abs(inf[:, j] - ref[:, j])) <= 1e-9 * scale
    assert np.allclose(inf[:, 2:4], ref[:, 2:4], rtol=1e-6)
