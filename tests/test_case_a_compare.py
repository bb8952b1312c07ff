"""Case A estimator variants on the same data (issue 5; python/memscosim/case_a/compare.py): the
pseudo-linear and the full measurement Jacobian, and 1, 2 and 4 channels, through the
StageEstimator FMU on three 80 ms test records (1.2 V, 1700 Hz, noise seeds 301-303 of the test
set) with the parameters identified at 22.9 C (the session's identification, shared with
test_case_a_ident); each variant's score is the RMS of its three records' omega RMSE.

Asserted: every variant tracks on every record (omega RMSE < 1 % of the amplitude, |alpha - 1| <=
1e-2); the outer pair (1A, 2A) and all four channels each beat one channel (1A); adding the inner
pair (1B, 2B) to the outer one costs nothing (4 ch within 5 % of 2 ch); the full Jacobian is at
least as good as the pseudo-linear one (within 2 %) with 4 and with 1 channel.

Why not "4 < 2 < 1" strictly (asserted on one record until issue 17): measured per channel on
two records (seeds 301, 302), 1A 0.0105 / 0.0147, 2A 0.0103 / 0.0062, 1B 0.0186 / 0.0186, 2B
0.0192 / 0.0144 rad/s of 21.4: the inner electrodes are about 1.7x noisier (their smaller overlap),
so the B pair's expected gain over the A pair is ~14 %, while one record's RMSE scatters by ±25 %
between seeds (the circuits' 1/f noise does not average within 80 ms; without noise the model
error is 0.0015 rad/s). On seed 301 alone the plant's move to RK4 put 4 ch at 0.0086 against 2 ch
0.0086 (before: 0.0077 vs 0.0079, a 2.5 % margin of one realisation). Measured on the three
records (RMS): 4 ch 0.0070, 2 ch 0.0075, 1 ch 0.0113 (pseudo-linear); full Jacobian 4 ch 0.0062,
1 ch 0.0098. The tables are printed.
"""
import numpy as np
import pytest

from memscosim.case_a.compare import compare, format_rows
from memscosim.case_a.cosim import IDEAL_DRIVE
from memscosim.case_a.ident import load_params


SEEDS = (301, 302, 303)


@pytest.fixture(scope='module')
def rows(case_a_identified):
    _, rep = case_a_identified(22.9)
    params = load_params(rep['path'])
    records, amp = [], 0.0
    for seed in SEEDS:
        rows, exp = compare(params, plant=IDEAL_DRIVE, seed=seed)
        amp = max(amp, float(abs(exp['truth_omega']).max()))
        print(f'\ncase A variants on the test record of seed {seed} (22.9 C):\n' + format_rows(rows))
        records.append({r['label']: r for r in rows})
    rms = {k: float(np.sqrt(np.mean([r[k]['rmse'] ** 2 for r in records]))) for k in records[0]}
    print(f'omega RMSE, RMS of the {len(SEEDS)} records (amplitude {amp:.2f} rad/s): '
          + ', '.join(f'{k} {v:.4f}' for k, v in rms.items()))
    return records, rms, amp


def test_every_variant_tracks(rows):
    records, _, amp = rows
    for r in records:
        for v in r.values():
            assert v['rmse'] < 0.01 * amp, v
            assert abs(v['alpha'] - 1) <= 1e-2, v


def test_more_channels_less_error(rows):
    _, rms, _ = rows
    four, two, one = rms['pseudo-linear, 4 ch'], rms['pseudo-linear, 2 ch (1A, 2A)'], rms['pseudo-linear, 1 ch (1A)']
    assert two < one and four < one, (four, two, one)
    assert four <= 1.05 * two, (four, two)


def test_full_jacobian_at_least_as_good_as_pseudo_linear(rows):
    _, rms, _ = rows
    for n in ('4 ch', '1 ch (1A)'):
        a, b = rms[f'pseudo-linear, {n}'], rms[f'full Jacobian, {n}']
        assert b <= 1.02 * a, (n, a, b)
