"""Case A estimator variants on the same data (issue 5; python/memscosim/case_a/compare.py): the
pseudo-linear and the full measurement Jacobian, and 1, 2 and 4 channels, through the
StageEstimator FMU on one 80 ms test record (1.2 V, 1700 Hz, noise seeds of the test set) with the
parameters identified at 22.9 C (the session's identification, shared with test_case_a_ident).

Asserted: every variant tracks (omega RMSE < 1 % of the amplitude, |alpha - 1| <= 1e-2); more
channels give a smaller error (4 < 2 < 1: each adds an independent noise sample of the same
motion); the full Jacobian is at least as good as the pseudo-linear one (within 2 %) with 4 and
with 1 channel. Measured (first run, 22.9 C): omega RMSE 0.0077 (pseudo-linear, 4 ch), 0.0066
(full, 4 ch), 0.0079 (2 ch), 0.0102 / 0.0094 (1 ch pseudo-linear / full) rad/s of 21.4: the full
Jacobian's extra term h'(theta) omega lets the update correct theta from the same sample, which the
pseudo-linear H = [0, h] leaves to the process model. (Our prior guess, that both agree within
10 %, was wrong by this much; the assertion states what was measured.) The table is printed.
"""
import pytest

from memscosim.case_a.compare import compare, format_rows
from memscosim.case_a.cosim import IDEAL_DRIVE
from memscosim.case_a.ident import load_params


@pytest.fixture(scope='module')
def rows(case_a_identified):
    _, rep = case_a_identified(22.9)
    rows, exp = compare(load_params(rep['path']), plant=IDEAL_DRIVE)
    amp = float(abs(exp['truth_omega']).max())
    print(f'\ncase A variants on one test record (omega amplitude {amp:.2f} rad/s, 22.9 C):\n' + format_rows(rows))
    return {r['label']: r for r in rows}, amp


def test_every_variant_tracks(rows):
    r, amp = rows
    for v in r.values():
        assert v['rmse'] < 0.01 * amp, v
        assert abs(v['alpha'] - 1) <= 1e-2, v


def test_more_channels_less_error(rows):
    r, _ = rows
    assert r['pseudo-linear, 4 ch']['rmse'] < r['pseudo-linear, 2 ch (1A, 2A)']['rmse'] < r['pseudo-linear, 1 ch (1A)']['rmse']


def test_full_jacobian_at_least_as_good_as_pseudo_linear(rows):
    r, _ = rows
    for n in ('4 ch', '1 ch (1A)'):
        a, b = r[f'pseudo-linear, {n}']['rmse'], r[f'full Jacobian, {n}']['rmse']
        assert b <= 1.02 * a, (n, a, b)
