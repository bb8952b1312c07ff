"""ThresholdEstimator through fmpy on synthetic inputs (no plant): the interface of SPEC §3.5,
refusals that name the variable, late detections reported at the crossing instant, hybrid =
false as the same detector without fusion, and FMU state save/restore mid-run. The coupled
case B runs are in test_case_b_cosim.py."""
import math

import numpy as np
import pytest

from memscosim import fmu_path
from memscosim.slave import Slave

TS = 2e-6
WN = 2 * math.pi * 625.0
TH = 0.0037
GAUSS = dict(C0=1.7e-12, theta0=0.1, Cb=5e-12, theta_th=TH)


def clean(n, amp=0.12, phase=0.4):
    """Undamped oscillation at 625 Hz and the comb readout of the Gaussian profile (R_s V_bias = 1e8)."""
    t = np.arange(n) * TS
    th = amp * np.sin(WN * t + phase)
    om = amp * WN * np.cos(WN * t + phase)
    u = (th - TH) / GAUSS['theta0']
    y = -1e8 * (-2 * u / GAUSS['theta0'] * GAUSS['C0'] * np.exp(-u * u)) * om
    return t, th, om, y


def run(params, y, start=0.0):
    with Slave(fmu_path('ThresholdEstimator'), 'est', start_time=start, **params) as s:
        f = s.fmu
        vin = [s.vr['v_drive'], s.vr['y_cap']]
        vout = [s.vr[k] for k in ('theta', 'omega', 'threshold_time', 'threshold_angle')]
        out, ev, cnt = [], [], []
        for k, v in enumerate(y):
            f.setReal(vin, [0.0, float(v)])
            f.doStep(currentCommunicationPoint=start + k * TS, communicationStepSize=TS)
            out.append(f.getReal(vout))
            ev.append(f.getBoolean([s.vr['threshold_event']])[0])
            cnt.append(f.getInteger([s.vr['threshold_count']])[0])
    return np.array(out), np.array(ev), np.array(cnt)


def test_detections_are_reported_late_with_the_crossing_instant():
    n = 12000
    t, th, om, y = clean(n)
    rng = np.random.default_rng(3)
    y = y + rng.normal(0, 0.0435 * 0.1, n)
    p = dict(GAUSS, theta_init=th[0], omega_init=om[0], crossing_model=2, crossing_fusion=2,
             dog_sigma=15.0, dog_min_response=1e-3)
    out, ev, cnt = run(p, y, start=0.5)
    # the true crossings of the threshold
    s = th - TH
    z = np.nonzero(np.sign(s[1:]) != np.sign(s[:-1]))[0]
    tc = 0.5 + (z + s[z] / (s[z] - s[z + 1])) * TS
    k = np.nonzero(ev)[0]
    assert len(k) >= 12 and cnt[-1] == len(k)
    for j in k:
        td = out[j, 2]
        i = np.argmin(np.abs(tc - td))
        # known w/2 = 200 samples after the crossing (the step ending at t + h)
        assert abs((0.5 + (j + 1) * TS) - td - 200 * TS) < 1.5 * TS
        # within 3 samples of the true crossing (the peak-slope bias is ~0.6 mrad / 560 rad/s ~ 1 us)
        assert abs(td - tc[i]) < 3 * TS, (td, tc[i])
    # the fused angle is the peak-slope angle, below theta_th for theta_th > 0 (dog.rs module doc)
    assert np.all(out[k, 3] < TH) and np.all(out[k, 3] > 0.0)


def test_plain_ekf_runs_the_same_detector_without_fusing():
    n = 6000
    t, th, om, y = clean(n)
    y = y + np.random.default_rng(4).normal(0, 0.0435, n)
    p = dict(GAUSS, theta_init=th[0] + 1e-3, omega_init=om[0], dog_min_response=1.4e-3)
    a, ev_a, c_a = run(dict(p, hybrid=True), y)
    b, ev_b, c_b = run(dict(p, hybrid=False), y)
    assert np.array_equal(ev_a, ev_b) and c_a[-1] == c_b[-1] > 0
    k0 = np.nonzero(ev_a)[0][0]
    assert np.array_equal(a[:k0, :2], b[:k0, :2])          # identical until the first fusion
    assert np.max(np.abs(a[k0:, 0] - b[k0:, 0])) > 1e-6      # then the fused estimate differs


def test_jacobian_parameter():
    """`jacobian` (SPEC §3.5): 1 is the start value (the same outputs bit for bit as leaving it
    unset), 2 the full Jacobian of the y_cap row, which changes the estimate (finite, and on this
    noise-free record with a 1 mrad start error within a few mrad of the truth)."""
    n = 4000
    _, th, om, y = clean(n)
    p = dict(GAUSS, theta_init=th[0] + 1e-3, omega_init=om[0], dog_min_response=1e-3)
    unset, ev0, _ = run(p, y)
    one, ev1, _ = run(dict(p, jacobian=1), y)
    two, ev2, _ = run(dict(p, jacobian=2), y)
    assert np.array_equal(unset, one) and np.array_equal(ev0, ev1)
    assert np.array_equal(ev1, ev2)                          # the detector does not depend on it
    assert np.all(np.isfinite(two)) and np.max(np.abs(two[:, 0] - one[:, 0])) > 1e-6
    assert np.max(np.abs(two[n // 2:-1, 0] - th[n // 2 + 1:])) < 5e-3


def test_refusals_name_the_variable(tmp_path):
    """Through the ctypes binding with a recording logger: a jacobian other than 1 or 2, a kernel
    that does not fit the window, a step that is not a multiple of Ts and a NaN input are refused
    with fmi2Error and messages naming the variable and value; the instance goes on working."""
    import fmi2_ctypes as F
    fmu = F.FMU(fmu_path('ThresholdEstimator'), tmp_path / 'x')
    inst = fmu.instantiate('bad')
    vr = {v.name: v.vr for v in fmu.vars}
    inst.setup(0.0)
    assert inst.set('Integer', [vr['jacobian']], [3]) == F.ERROR
    assert inst.logger.find('jacobian', 'cannot be set to 3'), inst.logger.dump()
    assert inst.set_real([vr['dog_sigma']], [150.0]) == F.OK
    inst.enter()
    assert inst.exit() == F.ERROR
    assert inst.logger.find('dog_sigma', '150'), inst.logger.dump()
    assert inst.set_real([vr['dog_sigma']], [15.0]) == F.OK
    assert inst.exit() == F.OK
    assert inst.do_step(0.0, 3e-6) == F.ERROR
    assert inst.logger.find('3e-6') or inst.logger.find('0.000003') or inst.logger.find('3.0e-6'), inst.logger.dump()
    assert inst.set_real([vr['y_cap']], [float('nan')]) == F.ERROR
    assert inst.logger.find('y_cap'), inst.logger.dump()
    assert inst.do_step(0.0, 4e-6) == F.OK
    inst.free()


def test_state_save_and_restore_mid_run():
    n = 3000
    _, th, om, y = clean(n)
    p = dict(GAUSS, theta_init=th[0], omega_init=om[0], dog_min_response=1e-3)
    with Slave(fmu_path('ThresholdEstimator'), 'a', **p) as s:
        f = s.fmu
        vin = [s.vr['v_drive'], s.vr['y_cap']]
        vout = [s.vr['theta'], s.vr['omega'], s.vr['P_theta']]
        for k in range(1500):
            f.setReal(vin, [0.0, float(y[k])])
            f.doStep(currentCommunicationPoint=k * TS, communicationStepSize=TS)
        blob = f.serializeFMUstate(f.getFMUstate())
        first = []
        for k in range(1500, n):
            f.setReal(vin, [0.0, float(y[k])])
            f.doStep(currentCommunicationPoint=k * TS, communicationStepSize=TS)
            first.append(f.getReal(vout))
        f.setFMUstate(f.deSerializeFMUstate(blob))
        again = []
        for k in range(1500, n):
            f.setReal(vin, [0.0, float(y[k])])
            f.doStep(currentCommunicationPoint=k * TS, communicationStepSize=TS)
            again.append(f.getReal(vout))
    assert np.array_equal(np.array(first), np.array(again))
