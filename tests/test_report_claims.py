"""The report's conclusion sentences are functions of the numbers they rest on (issue 15, item 5):
fed the numbers in one order and then in the other, each says the opposite; inside its stated
tie threshold it says neither. No simulation runs here (case_c.report, case_b.report and
case_c.amdm are imported for their sentence functions only)."""
import math

import pytest

from memscosim import claims
from memscosim.case_b import report as RB
from memscosim.case_c import amdm as AM
from memscosim.case_c import report as RC


def score(amp=0.0157, phase=0.2824, theta=1.365e-3, n=38, bias=-0.272):
    """A Table 5.3 score dict (case_c.cosim.score's keys)."""
    return dict(amplitude_rmse_deg=amp, phase_rmse_deg=phase, theta_rmse_rad=theta, theta_rmse_deg=math.degrees(theta),
                phase_bias_deg=bias, n_phase=n, n_paired=n, n_periods=n)


# ---- the rule ---------------------------------------------------------------------------------
def test_order_flips_and_ties():
    assert claims.order(1.0, 2.0, 0.1) == claims.LOWER
    assert claims.order(2.0, 1.0, 0.1) == claims.HIGHER
    assert claims.order(1.05, 1.0, 0.1) == claims.order(1.0, 1.05, 0.1) == claims.TIE
    assert claims.order(math.nan, 1.0, 0.1) == claims.UNKNOWN
    assert claims.rmse_se(50) == pytest.approx(0.1)


# ---- case C: Table 5.3 ------------------------------------------------------------------------
def test_filter_verdict_flips_with_the_numbers():
    ekf, ukf = score(amp=5.04, phase=1.82), score(amp=0.63, phase=0.39)       # the dissertation's Table 5.3
    text, kind = RC.filter_verdict(ekf, ukf)
    assert kind == 'ukf' and '**The UKF beats the EKF here**' in text and 'in amplitude and phase RMSE' in text
    text, kind = RC.filter_verdict(ukf, ekf)                                     # the other order
    assert kind == 'ekf' and '**The EKF beats the UKF here**' in text
    text, kind = RC.filter_verdict(score(), score(amp=0.0157 * 1.00237, phase=0.2824 * 0.99867))   # our run
    assert kind == 'tie' and '**The UKF does not beat the EKF here**' in text
    assert 'beats' not in text.replace('does not beat', '')
    text, kind = RC.filter_verdict(score(), score(amp=0.0157 * 0.5, phase=0.2824 * 2))
    assert kind == 'mixed' and 'Neither filter beats the other' in text


def test_filter_verdict_tie_threshold_is_the_rmse_standard_error():
    n = 38
    tol = claims.rmse_se(n)                    # 11.5 %
    inside, outside = score(amp=0.01 * (1 - 0.9 * tol), n=n), score(amp=0.01 * (1 - 1.1 * tol), n=n)
    assert RC.filter_verdict(score(amp=0.01, n=n), inside)[1] == 'tie'
    assert RC.filter_verdict(score(amp=0.01, n=n), outside)[1] == 'ukf'
    # fewer periods: a wider tie
    assert RC.filter_verdict(score(amp=0.01, n=5), score(amp=0.01 * (1 - 1.1 * tol), n=5))[1] == 'tie'


LIN_SMALL = dict(sigma_theta=2.31e-4, sigma_over_theta0=7.5e-3, curvature_term_V=6.73e-5, curvature_over_sqrtR=9.5e-4)
LIN_LARGE = dict(sigma_theta=2e-2, sigma_over_theta0=0.6, curvature_term_V=0.05, curvature_over_sqrtR=0.7)


def test_linearity_explanation_follows_its_numbers():
    small = RC.linearity_explanation('tie', LIN_SMALL, 0.071, 70.8e-3, 13.8e-3)
    assert 'locally linear' in small and 'does not leave here' in small and 'does not explain' not in small
    assert 'model mismatch' in small
    large = RC.linearity_explanation('ukf', LIN_LARGE, 0.071, 13.9e-3, 13.8e-3)
    assert 'see the Gaussian\'s curvature' in large and 'locally linear' not in large
    assert 'at least 0.1' in large and 'model mismatch' not in large
    # a verdict its numbers do not explain is said so
    assert 'does not explain the tie' in RC.linearity_explanation('tie', LIN_LARGE, 0.071, 70.8e-3, 13.8e-3)
    assert 'does not explain the difference' in RC.linearity_explanation('ukf', LIN_SMALL, 0.071, 70.8e-3, 13.8e-3)


def test_mismatch_clause_flips():
    assert 'the mismatch the filters live with' in RC.mismatch_clause(70.78e-3, 13.83e-3)
    assert 'no mismatch beyond the noise' in RC.mismatch_clause(13.83e-3, 13.83e-3)
    assert 'no mismatch beyond the noise' in RC.mismatch_clause(13.83e-3, 70.78e-3)


# ---- case C: phase bias, sign, convergence ----------------------------------------------------
def test_phase_bias_sentence_flips():
    t_m = 2.0 / 31.10e3
    sr = dict(phase_bias_deg=-0.0001, phase_rmse_deg=1.219, n_phase=22)   # standard error 0.260 deg
    st = dict(phase_bias_deg=-0.2506)
    text = RC.phase_bias_sentence(sr, st, -0.272, -0.24e-9, t_m)
    assert 'delay zeroes the EKF' in text and 'leads the truth' in text and 'the phase calibration inherits that error' in text
    text = RC.phase_bias_sentence(dict(sr, phase_bias_deg=-0.5), dict(phase_bias_deg=-0.9), -0.9, +0.24e-9, t_m)
    assert 'leaves the EKF\'s mean phase' in text and 'lags the truth' in text and 'neither explains it' in text


def test_sign_sentence_flips():
    aligned, unaligned = score(theta=1.365e-3, n=39), dict(score(theta=5.8e-2, n=39), n_paired=0)
    sg = dict(EKF=aligned, UKF=aligned, EKF_unaligned=unaligned, UKF_unaligned=unaligned)
    assert 'both filters converge to -theta' in RC.sign_sentence(sg)
    sg = dict(EKF=unaligned, UKF=unaligned, EKF_unaligned=aligned, UKF_unaligned=aligned)
    assert 'neither filter converges to -theta' in RC.sign_sentence(sg)
    sg = dict(EKF=aligned, UKF=unaligned, EKF_unaligned=unaligned, UKF_unaligned=aligned)
    assert 'only the EKF converges' in RC.sign_sentence(sg)


def _prior(ekf_theta, ukf_theta, after=1.365e-3):
    return [dict(value=v, EKF=score(theta=e, n=7), UKF=score(theta=u, n=7), EKF_after=score(theta=after),
                 UKF_after=score(theta=after)) for v, e, u in zip((1.0, 0.5, 0.25, 0.1), ekf_theta, ukf_theta)]


def test_convergence_sentence_flips():
    tab = dict(EKF=score(), UKF=score())
    ekf = (1.38e-3, 3.73e-3, 5.23e-3, 9.62e-3)           # our run: the UKF ahead from 0.1 x only
    ukf = (1.38e-3, 3.83e-3, 5.30e-3, 6.36e-3)
    text = RC.convergence_sentence(_prior(ekf, ukf), tab, converge=0.5e-3)
    assert 'lower than the EKF\'s from the start at 0.1 x' in text and 'This is where the UKF pays' in text
    assert 'every start gives the table\'s figures' in text
    text = RC.convergence_sentence(_prior(ukf, ekf), tab, converge=0.5e-3)          # the other order
    assert 'higher than the EKF\'s from the start at 0.1 x' in text and 'The UKF does not pay here' in text
    text = RC.convergence_sentence(_prior(ekf, ekf), tab, converge=0.5e-3)
    assert 'tie from every start' in text and 'does not pay' in text
    text = RC.convergence_sentence(_prior(ekf, ukf, after=3e-3), tab, converge=0.5e-3)
    assert 'not every start gives the table\'s figures' in text


# ---- case B: the KS tests ---------------------------------------------------------------------
def _ds(seg_p, pooled_t, pooled_th):
    rows = [(s, 72, 0.0, 1.0, 0.0, 1.0, 0.5, p, 1.0) for s, p in enumerate(seg_p)]
    return rows + [(None, 295, 0.0, 1.0, 0.0, 1.0, pooled_t, pooled_th, 1.0)]


def test_ks_sentence_flips():
    text = RB.ks_sentence(_ds((0.868, 0.993, 0.624, 0.460), 0.000, 0.002))        # our run
    assert 'its KS tests reject normality' in text and 'in none of the 4 segments' in text
    text = RB.ks_sentence(_ds((0.001, 0.993, 0.004, 0.460), 0.30, 0.40))
    assert 'do not reject normality' in text and 'in segment 1 and 3 of 4' in text
    text = RB.ks_sentence(_ds((0.5, 0.5, math.nan, math.nan), 0.000, 0.40))
    assert 'rejects normality of e_t,th but not of e_θ,th' in text and 'none of the 2 segments' in text


# ---- AMDM: the lumped model's residual --------------------------------------------------------
def test_ripple_clause_flips():
    assert AM.ripple_clause(3.15e-3, 3.13e-3).startswith('the 2·f_dr line Eq. 104 drops')
    assert AM.ripple_clause(6.0e-3, 3.13e-3).startswith('more than the 2·f_dr line')
    assert AM.ripple_clause(1.0e-3, 3.13e-3).startswith('less than the 2·f_dr line')
