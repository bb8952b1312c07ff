"""CombSensor through fmpy (SPEC §3.2, §5.2): for each profile C_s is maximal at theta_th, the
readout's dC/dtheta matches a finite difference of C_s, and the logistic profile's C_s is the
integral of its gain (Eq. 75) to 1e-9 relative; bias/feedthrough/noise behave as specified."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from memscosim import fmu_path
from memscosim.slave import Slave

R_S, V_BIAS = 10e6, 10.0
PROFILES = {
    'gaussian': dict(profile=1, C0=1e-12, theta0=0.05, Cb=5e-12, theta_th=0.0037, noise_sigma=0.0),
    'logistic': dict(profile=2, C0=1e-12, Cb=5e-12, theta_th=0.0037, N_g=3.4e-3, N_theta=200.0, noise_sigma=0.0),
}


def sensor(**p):
    """The comb's analog readout (no converter unless asked: these tests are of the model)."""
    return Slave(fmu_path('CombSensor'), 'comb', **dict(dict(adc_bits=0), **p))


def c_and_slope(s, theta):
    """C_s and dC/dtheta read through the FMU: with omega = 1, y_cap = -R_s*V_bias*dC/dtheta."""
    s.set(theta=theta, omega=1.0)
    c, y = s.get('C_s', 'y_cap')
    return c, -y / (R_S * V_BIAS)


@pytest.mark.parametrize('name', PROFILES)
def test_capacitance_is_maximal_at_theta_th(name):
    with sensor(**PROFILES[name]) as s:
        grid = np.linspace(-0.2, 0.2, 4001) + 0.0037
        cs = np.array([c_and_slope(s, th)[0] for th in grid])
        c_th, slope_th = c_and_slope(s, 0.0037)
        assert c_th >= cs.max()
        assert abs(slope_th) < 1e-30
        assert grid[np.argmax(cs)] == pytest.approx(0.0037, abs=1e-4)
        assert c_th == pytest.approx(1e-12 + 5e-12, rel=1e-14)


@pytest.mark.parametrize('name', PROFILES)
def test_readout_slope_matches_finite_difference(name):
    with sensor(**PROFILES[name]) as s:
        for th in (-0.1, -0.02, 0.0, 0.003, 0.0045, 0.03, 0.12):
            d = 1e-6
            fd = (c_and_slope(s, th + d)[0] - c_and_slope(s, th - d)[0]) / (2 * d)
            _, slope = c_and_slope(s, th)
            # central difference: error ~ C'''·d²/6 plus rounding 1e-16·C/d; both < 1e-6 of
            # the slope scale C0/theta0 here
            scale = 1e-12 / 0.05
            assert slope == pytest.approx(fd, abs=1e-6 * scale), (name, th)


def test_logistic_capacitance_is_the_integral_of_its_gain():
    with sensor(**PROFILES['logistic']) as s:
        c_th = c_and_slope(s, 0.0037)[0]
        for th in (-0.2, -0.05, -0.001, 0.0036, 0.0038, 0.01, 0.08, 0.2):
            integral, err = quad(lambda x: c_and_slope(s, x)[1], 0.0037, th, epsabs=0, epsrel=1e-13, limit=200)
            c = c_and_slope(s, th)[0]
            assert c == pytest.approx(c_th + integral, rel=1e-9), th


def test_feedthrough_and_seeded_noise():
    p = dict(PROFILES['gaussian'], k_ft=1e-7, noise_sigma=0.0435, seed=3)
    with sensor(**p) as a, sensor(**p) as b:
        ya, yb = [], []
        for k in range(3000):
            for s, out in ((a, ya), (b, yb)):
                s.set(theta=0.0, omega=0.0, dv_drive=1e5)
                out.append(s.get('y_cap')[0])
                s.step(2e-6)
        ya, yb = np.array(ya), np.array(yb)
    assert np.array_equal(ya, yb)
    assert np.mean(ya) == pytest.approx(1e-7 * 1e5, abs=4 * 0.0435 / math.sqrt(3000))
    assert np.std(ya) == pytest.approx(0.0435, rel=0.05)
