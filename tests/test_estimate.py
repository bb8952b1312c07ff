"""`./run estimate` (issue 16 item 3): a case's estimator FMU over a recorded input file.

The estimates from the file equal the ones the estimator gave inside the co-simulation that
produced the file (same FMU, same inputs: bit for bit); the events file of case B lists the
crossings the FMU counted; bad parameters and bad data are refused with the file and the column
or parameter named, and nothing is written."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from memscosim import ROOT
from memscosim.estimate import EstimateError, estimate
from memscosim.case_a import cosim as AC

TS = AC.TS


def _params_file(path, estimator, params):
    with open(path, 'w') as fh:
        json.dump(dict(case='x', estimator=estimator, parameters=params), fh)
    return str(path)


def _csv(path, cols, rows):
    with open(path, 'w') as fh:
        fh.write(','.join(cols) + '\n')
        for r in rows:
            fh.write(','.join(repr(float(x)) if isinstance(x, (float, int, np.floating)) else str(x) for x in r) + '\n')
    return str(path)


@pytest.fixture(scope='module')
def case_a_record(tmp_path_factory):
    """A 4 ms case A chain with the estimator in the loop, and the same inputs as a CSV."""
    d = tmp_path_factory.mktemp('estimate_a')
    est = dict(AC.NOMINAL_ESTIMATOR, Q=1e-4, R=2e-8)
    r = AC.run(0.004, AC.sine_drive(1.2, 1700.0), estimator=est, sensor=dict(noise_sigma=1e-4, seed=3, adc_bits=0))
    n = len(r['u'])
    t = np.arange(n) * TS
    data = _csv(d / 'in.csv', ['t [s]', 'u_drive [V]'] + [f'y_{c} [V]' for c in AC.CH],
                np.column_stack([t, r['u_drive'], r['y']]))  # u_drive: the drive the estimator took
    params = _params_file(d / 'p.json', 'StageEstimator', AC.estimator_fmu_parameters(est, TS))
    return d, r, data, params


def _read(path):
    with open(path) as fh:
        head = fh.readline().strip().split(',')
    return head, np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)


def test_case_a_file_equals_the_loop(case_a_record):
    d, r, data, params = case_a_record
    out = str(d / 'out.csv')
    written = estimate('a', params, data, out, log=lambda m: None)
    head, got = _read(out)
    assert written == {out: len(r['u'])}
    assert head[0] == 't [s]' and 'theta [rad]' in head and 'omega [rad/s]' in head
    names = [h.split(' [')[0] for h in head]
    np.testing.assert_allclose(got[:, 0], (np.arange(len(r['u'])) + 1) * TS, rtol=0, atol=1e-15)
    for k in ('theta', 'omega', 'P_theta', 'P_omega', 'nis'):
        np.testing.assert_array_equal(got[:, names.index(k)], r[k], err_msg=k)


def _refused(d, params, data, match, case='a'):
    out = str(d / 'refused.csv')
    with pytest.raises(EstimateError, match=match):
        estimate(case, params, data, out, log=lambda m: None)
    assert not os.path.exists(out) and not os.path.exists(out + '.tmp')


def test_bad_data_is_named(case_a_record):
    d, r, data, params = case_a_record
    head, rows = _read(data)
    cols = open(data).readline().strip().split(',')
    # a missing column
    _refused(d, params, _csv(d / 'missing.csv', cols[:-1], rows[:, :-1]), r"no column 'y_2B' \[V\]")
    # a misnamed one
    _refused(d, params, _csv(d / 'misnamed.csv', cols[:-1] + ['y2B [V]'], rows), r"no column 'y_2B'")
    # the wrong unit
    _refused(d, params, _csv(d / 'unit.csv', cols[:-1] + ['y_2B [mV]'], rows), r"'y_2B' is in \[mV\].*takes \[V\]")
    # time that goes back
    bad = rows.copy()
    bad[10, 0] = bad[8, 0]
    _refused(d, params, _csv(d / 'time.csv', cols, bad), r'time does not increase at row 11')
    # a NaN cell
    bad = rows.copy()
    bad[20, 3] = math.nan
    _refused(d, params, _csv(d / 'nan.csv', cols, bad), r"row 21 .* column 'y_1B': nan is not a number")
    # another sample rate than the estimator's
    bad = rows.copy()
    bad[:, 0] *= 2
    _refused(d, params, _csv(d / 'rate.csv', cols, bad), r'312500 Hz, the estimator samples at 1/Ts = 625000 Hz')
    # time not first
    _refused(d, params, _csv(d / 'order.csv', [cols[1], cols[0]] + cols[2:], rows[:, [1, 0, 2, 3, 4, 5]]),
             r'first column is u_drive \[V\]; it must be t \[s\]')


def test_bad_params_are_named(case_a_record, tmp_path):
    d, r, data, params = case_a_record
    p = json.load(open(params))['parameters']
    _refused(d, _params_file(tmp_path / 'other.json', 'ScannerEstimator', p), data, 'parameters of ScannerEstimator')
    _refused(d, _params_file(tmp_path / 'unknown.json', 'StageEstimator', dict(p, D_gap=1.0)), data,
             "StageEstimator has no parameter 'D_gap'")
    _refused(d, _params_file(tmp_path / 'type.json', 'StageEstimator', dict(p, zeta='x')), data,
             "zeta = 'x' is not a valid Real")
    # a value the FMU refuses: its message names it, nothing written
    _refused(d, _params_file(tmp_path / 'value.json', 'StageEstimator', dict(p, zeta=-1.0)), data, 'refused the parameters')
    _refused(d, str(tmp_path / 'none.json'), data, 'no such file')


def test_case_b_events(tmp_path):
    """ThresholdEstimator (its start values) over a synthetic comb record: the events file lists
    each counted crossing once, with its time and angle, and matches the per-sample counter."""
    ts = 2e-6
    n = 6000
    t = np.arange(n) * ts
    # a comb whose capacitance peaks at +-0.05 rad, scanned at 625 Hz over +-0.1 rad after the drive is cut
    theta = 0.1 * np.sin(2 * math.pi * 625.0 * t)
    y = 0.5 * np.exp(-((np.abs(theta) - 0.05) / 0.01) ** 2) * np.sign(np.cos(2 * math.pi * 625.0 * t))
    data = _csv(tmp_path / 'b.csv', ['t [s]', 'v_drive [V]', 'y_cap [V]'], np.column_stack([t, np.zeros(n), y]))
    params = _params_file(tmp_path / 'b.json', 'ThresholdEstimator', dict(Ts=ts))
    out = str(tmp_path / 'b_out.csv')
    written = estimate('b', params, data, out, log=lambda m: None)
    ev = str(tmp_path / 'b_out.threshold_count.csv')
    assert set(written) == {out, ev}
    head, rows = _read(out)
    names = [h.split(' [')[0] for h in head]
    ehead, erows = _read(ev)
    assert [h.split(' [')[0] for h in ehead] == ['t', 'threshold_count', 'threshold_time', 'threshold_angle']
    count = rows[:, names.index('threshold_count')]
    assert len(erows) == int(count[-1]) > 0
    np.testing.assert_array_equal(erows[:, 1], np.arange(1, len(erows) + 1))


def test_cli_exit_code(case_a_record, tmp_path):
    d, r, data, params = case_a_record
    out = str(tmp_path / 'cli.csv')
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, 'python'))
    ok = subprocess.run([sys.executable, '-m', 'memscosim', 'estimate', 'a', '--params', params, '--data', data,
                         '--out', out], env=env, capture_output=True, text=True, timeout=600)
    assert ok.returncode == 0, ok.stderr
    assert os.path.exists(out)
    bad = subprocess.run([sys.executable, '-m', 'memscosim', 'estimate', 'a', '--params', params, '--data',
                          str(tmp_path / 'nothing.csv'), '--out', str(tmp_path / 'x.csv')],
                         env=env, capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and 'nothing.csv: no such file' in bad.stderr
    assert not os.path.exists(tmp_path / 'x.csv')
