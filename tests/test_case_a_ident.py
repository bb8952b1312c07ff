"""Case A identification from simulated experiments (SPEC §4.6; python/memscosim/case_a/ident.py).

One run of the whole procedure at 22.9 C (the session's case_a_identified fixture, ~70 s): zero-input
record (R, LDV bias), a 1700 Hz / 1.2 V bias on/off pair of 400 ms records (feedthrough
cancellation, LDV delay, D_n and eta by waveform least squares, Q by covariance matching on its
first 100 ms), a ring-down whose frequency places the stepped sine
(1711-1719 Hz here, 0.8 V; circle fit). Noise levels (our documented choices, case_a.ident docstring): sensor 1e-4 V,
feedthrough k_ft 2e-8 s, LDV 0.02 rad/s + 0.15 rad/s bias + 6.9 us delay. Nothing of the plant's
true parameters enters the procedure; they are printed beside the identified values.

Tolerances (why):
- delay within 0.1 us: the Hann-weighted correlation of 100 ms is noise-limited far below that
  (the unweighted one was biased by 0.37 us - the reason for the taper);
- LDV bias within 2e-3 rad/s: 5 standard errors of the mean of 3125 samples of 0.02 rad/s;
- omega_n within 0.01 %, zeta and b_c within 0.5 %: the circle fit reads each step's steady state
  and is biased by the residual transient of the previous step (75 ms of settling = 4 time
  constants; measured +0.47 % zeta, +0.85 % b_c); the output-error fit on the whole record that
  starts from it uses the transients and lands at the noise level (measured -4 ppm, -7 ppm);
- D_n within 2 %, eta within 4 % per channel: the gap shows only in the cycle's shape (its
  harmonics; the crest-to-trough spacing moves 2.6 us per um), read from a Fourier-averaged cycle
  whose harmonics are cut at the 3-sigma noise level; the inner channels 1B/2B carry 2.4x less
  signal; eta/D_n^2 (the gain at the operating point) is far better determined than either, the
  errors of the two are correlated (eta error ~ 2x the D_n error);
- R within 10 % of sigma_y^2 (chi-square sd of the mean of 4 x 3125 samples is 1.3 %);
- Q: the covariance matching finds a crossing inside its search range (not a bound) and the
  filter's a-priori sd equals the realised one within 5 %;
- the test set (other seeds): estimator with the identified parameters, omega RMSE below 1 % of
  the amplitude and |alpha - 1| <= 1e-3 (the issue's threshold).
"""
import json
import math

import numpy as np
import pytest

from memscosim.case_a.cosim import IDEAL_DRIVE
from memscosim.case_a.ident import (CH, TRUE_FOR_REPORT, circle_fit, evaluate, identify,
                                    load_params, true_dn)


def test_circle_fit_exact_on_analytic_mobility():
    wn, zeta, bc = 2 * math.pi * 1714.5, 0.005, 3782.5
    Om = 2 * math.pi * np.arange(1711.0, 1720.0)
    Y = 1j * Om * bc / (wn ** 2 - Om ** 2 + 2j * zeta * wn * Om)
    w, z, b, _, _ = circle_fit(Om, Y * np.exp(0.1j))   # a phase rotation does not matter
    assert abs(w / wn - 1) < 1e-9 and abs(z / zeta - 1) < 1e-6 and abs(b / bc - 1) < 1e-6


@pytest.fixture(scope='module')
def ident(case_a_identified):
    return case_a_identified(22.9)


def test_ldv_delay_and_bias(ident):
    _, rep = ident
    assert abs(rep['ldv_delay'] - TRUE_FOR_REPORT['ldv_delay']) < 0.1e-6
    assert abs(rep['ldv_bias'] - TRUE_FOR_REPORT['ldv_bias']) < 2e-3


def test_stage_circle_fit(ident):
    p, rep = ident
    assert abs(p['omega_n'] / TRUE_FOR_REPORT['omega_n'] - 1) < 1e-4
    assert abs(p['zeta'] / TRUE_FOR_REPORT['zeta'] - 1) < 5e-3
    assert abs(p['b_c'] / TRUE_FOR_REPORT['b_c'] - 1) < 5e-3
    # the output-error residual is the LDV's own noise: the model explains the whole record
    assert rep['output_error_rms'] < 1.05 * 0.02


def test_gap_and_gain(ident):
    p, rep = ident
    for c in CH:
        assert abs(p[f'D_n_{c}'] / true_dn(22.9) - 1) < 0.02, c
        assert abs(p[f'eta_{c}'] / TRUE_FOR_REPORT['eta'] - 1) < 0.04, c


def test_R_Q_and_parameter_file(ident):
    p, rep = ident
    assert abs(p['R'] / 1e-8 - 1) < 0.1
    assert 0 < p['Q'] < 1e2
    # covariance matching: the filter's a-priori sd equals the realised one
    assert rep['Q_at_bound'] is None
    assert abs(rep['Q_filter_rms'] / rep['Q_prior_error_rms'] - 1) < 0.05
    with open(rep['path']) as fh:
        assert json.load(fh)['temperature'] == 22.9
    loaded = load_params(rep['path'])
    assert set(loaded) >= {'omega_n', 'zeta', 'b_c', 'Q', 'R', 'D_n_1A', 'eta_2B'}


def test_identified_estimator_on_test_set(ident):
    p, rep = ident
    ev = evaluate(load_params(rep['path']), plant=IDEAL_DRIVE)
    print(f"\ntest set (22.9 C, 40 ms, 1.2 V): omega RMSE {ev['rmse']:.4f} rad/s of {ev['amp']:.2f}, "
          f"alpha {ev['alpha']:.5f}, beta {ev['beta']:.4f} rad/s "
          f"(dissertation 0.1140 rad/s, 1.0008, -0.0207 rad/s)")
    assert ev['rmse'] < 0.01 * ev['amp']
    assert abs(ev['alpha'] - 1) <= 1e-3
