"""The estimator is not told the plant's parameters (issue 5): a device whose flexures are 2 %
stiffer (PiezoStagePlant `stiffness_scale` = 1.02, its tilt mode at 1714.5*sqrt(1.02) =
1731.56 Hz) is identified from its own simulated experiments (case_a.ident.identify with a 100 ms
bias on/off pair: the ring-down finds the resonance, the stepped sine goes there, the circle and
output-error fits give omega_n), and the estimator
with those parameters is run on a test record of that device (other noise seeds).

Asserted: the identified omega_n follows the device (within 5e-4 of the stiffer device's mode, as
test_case_a_ident asks of the nominal one) and the estimate is as accurate as on the nominal
device (omega RMSE < 1 % of the amplitude, |alpha - 1| <= 1e-2). As a control, the nominal
parameters (Table 3.3, as if the last device's identification were reused) on the stiffer device
are scored too and must be clearly worse: the accuracy comes from identifying this device.
~45 s (one identification + two test records).
"""
import math

import pytest

from memscosim.case_a.cosim import NOMINAL_ESTIMATOR
from memscosim.case_a.ident import evaluate, identify

SCALE = 1.02
WN_TRUE = 2 * math.pi * 1714.5 * math.sqrt(SCALE)   # for the assertion only


@pytest.fixture(scope='module')
def stiff():
    plant = dict(stiffness_scale=SCALE)
    p, rep = identify(22.9, plant=plant, write=False, verbose=False, ft_record=0.1)
    ev = evaluate(p, plant=plant)
    stale = evaluate(dict(NOMINAL_ESTIMATOR, R=p['R'], Q=p['Q']), plant=plant)
    print(f"\n+2 % stiffness: ring-down {rep['f_ringdown']:.2f} Hz, sweep {rep['sweep_Hz'][0]}-{rep['sweep_Hz'][-1]} Hz; "
          f"identified f_n {p['omega_n'] / 2 / math.pi:.3f} Hz vs the device's {WN_TRUE / 2 / math.pi:.3f} Hz "
          f"({1e6 * (p['omega_n'] / WN_TRUE - 1):+.0f} ppm), zeta {p['zeta']:.5f}, b_c {p['b_c']:.1f}")
    print(f"  identified parameters: omega RMSE {ev['rmse']:.4f} of {ev['amp']:.3f} rad/s, alpha {ev['alpha']:.5f}, "
          f"beta {ev['beta']:+.4f} rad/s")
    print(f"  nominal (stale) parameters: omega RMSE {stale['rmse']:.4f} rad/s, alpha {stale['alpha']:.5f}, "
          f"beta {stale['beta']:+.4f} rad/s")
    return p, ev, stale


def test_identified_omega_n_follows_the_stiffer_device(stiff):
    p, _, _ = stiff
    assert abs(p['omega_n'] / WN_TRUE - 1) < 5e-4


def test_estimate_stays_accurate_with_the_identified_parameters(stiff):
    _, ev, stale = stiff
    assert ev['rmse'] < 0.01 * ev['amp']
    assert abs(ev['alpha'] - 1) <= 1e-2
    assert stale['rmse'] > 2 * ev['rmse']
