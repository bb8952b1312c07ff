"""Case A with every instrument noise doubled (issue 5): sensor 2e-4 V, LDV 0.04 rad/s (the gyro's
own noise is the plant's and stays). Identification, test record and calibration at 22.9 C exactly as
test_case_a_calib does them, with case_a.ident's `noise = 2`; the figures are printed beside the
nominal-noise ones (the session's identification) so the degradation reads directly.

Asserted (loose, what doubling must not break): the estimate still tracks (omega RMSE < 1 % of the
amplitude, |alpha - 1| <= 1e-3) and the identification's covariance matching still lands inside its
range; the noise shows: R is 4x the nominal-noise R (within 10 %). The scale-factor figure is
printed, not asserted (one temperature, three trials). ~100 s.
"""
import pytest

from memscosim.case_a.calib import calibrate
from memscosim.case_a.cosim import IDEAL_DRIVE
from memscosim.case_a.ident import evaluate, identify, load_params

AMPS = (1.0, 1.15, 1.3)


def figures(est, rep, noise):
    ev = evaluate(est, temperature=22.9, noise=noise, plant=IDEAL_DRIVE)
    cal = calibrate(dict(estimator=est, ldv_delay=rep['ldv_delay'], ldv_bias=rep['ldv_bias']), 22.9, amps=AMPS,
                    noise=noise, plant=IDEAL_DRIVE)
    return ev, cal


@pytest.fixture(scope='module')
def both(case_a_identified):
    _, rep1 = case_a_identified(22.9)
    p2, rep2 = identify(22.9, noise=2.0, write=False, verbose=False, plant=IDEAL_DRIVE)
    one = figures(load_params(rep1['path']), rep1, 1.0)
    two = figures(p2, rep2, 2.0)
    p1 = load_params(rep1['path'])
    print('\ncase A at 22.9 C, nominal noise vs doubled noise:')
    for name, (ev, cal), p, rep in (('nominal', one, p1, rep1), ('doubled', two, p2, rep2)):
        print(f"  {name:8s} R {p['R']:.3e} V^2, Q {p['Q']:.3e} V^2, omega RMSE {ev['rmse']:.4f} rad/s, alpha "
              f"{ev['alpha']:.5f}, beta {ev['beta']:+.4f} rad/s, SF by stage - by LDV {cal['ppm']:+.0f} ppm, "
              f"SF by stage / true-rate SF - 1 {1e6 * (cal['sf_stage'] / cal['sf_truth'] - 1):+.0f} ppm")
    return dict(p1=p1, p2=p2, rep2=rep2, one=one, two=two)


def test_doubled_noise_degrades_but_tracks(both):
    ev, _ = both['two']
    assert ev['rmse'] < 0.01 * ev['amp']
    assert abs(ev['alpha'] - 1) <= 1e-3
    assert both['rep2']['Q_at_bound'] is None
    assert abs(both['p2']['R'] / both['p1']['R'] / 4 - 1) < 0.1
