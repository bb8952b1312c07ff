"""The Rust runner (cosim-runner) against the fmpy master of case A (case_a.cosim.run): the same
package parameters and seeds give the same bits, step by step, for every coupled signal; and the
runner refuses bad settings with a message naming them.

The estimator parameters of the package here are the dissertation's Table 3.3 values (what
case_a.cosim.NOMINAL_ESTIMATOR holds) plus a Q and R of the identified order, written to a
test-local parameter file: the comparison is of two masters on one system, so it must not
depend on whether the identification has run (build/results)."""
import json
import math

import numpy as np
import pytest

from memscosim.case_a import cosim as cc
from memscosim import runner, ssp

STOP = 0.002  # 1250 steps of Ts = 1.6 us: 3.4 drive periods, the estimator well past its start


@pytest.fixture(scope='module')
def case_a(tmp_path_factory):
    d = tmp_path_factory.mktemp('ssp')
    params = dict(cc.NOMINAL_ESTIMATOR, Q=0.5, R=1e-8)
    pf = d / 'case_a_params_test.json'
    pf.write_text(json.dumps(params))
    return ssp.write(ssp.SYSTEMS['a'](params_file=str(pf)), out_dir=str(d))


def _fmpy_master(pkg, stop):
    p = ssp.parameters(pkg)
    sub = {c: {k.split('.', 1)[1]: v for k, v in p.items() if k.startswith(c + '.')}
           for c in ('drive', 'plant', 'sensor', 'estimator')}
    drv = sub['drive']
    assert drv['waveform'] == 1
    temperature = sub['plant'].pop('temperature')
    assert sub['sensor'].pop('temperature') == temperature
    # the package's plant has the FMU's ideal PZT amplifier (the SSP systems keep the ideal drive):
    # the fmpy master, which starts from the pipelines' PZT_AMPLIFIER, is given the same
    return cc.run(stop, cc.sine_drive(drv['amplitude'], drv['frequency']), temperature=temperature,
                  estimator=sub['estimator'], sensor=sub['sensor'], plant=dict(cc.IDEAL_DRIVE, **sub['plant']))


def test_runner_equals_the_fmpy_master_bit_for_bit(case_a):
    res, summary = runner.run(case_a, stop_time=STOP)
    py = _fmpy_master(case_a, STOP)
    n = int(round(STOP / cc.TS))
    assert summary['steps'] == n and len(res['time']) == n
    # row k: step k from t_k; inputs and the (feedthrough) sensor outputs at t_k, the plant's
    # and the estimator's outputs after the step (t_{k+1}) - case_a.cosim's row convention
    assert np.array_equal(res['time'], np.arange(n) * cc.TS)
    pairs = {
        'sensor.u_drive': py['u'], 'sensor.du_drive': py['du'], 'estimator.u_drive': py['u'],
        'plant.theta_y': py['truth_theta'], 'plant.omega_y': py['truth_omega'],
        'plant.theta_x': py['off_theta'], 'plant.omega_x': py['off_omega'],
        'estimator.theta': py['theta'], 'estimator.omega': py['omega'],
        'estimator.P_theta': py['P_theta'], 'estimator.P_omega': py['P_omega'], 'estimator.nis': py['nis'],
    }
    for i, c in enumerate(cc.CH):
        pairs[f'sensor.y_{c}'] = py['y'][:, i]
        pairs[f'estimator.y_{c}'] = py['y'][:, i]
    for i, a in enumerate('xyz'):
        pairs[f'plant.gyro_{a}'] = py['gyro'][:, i]
    for name, want in pairs.items():
        got = res[name]
        assert got.tobytes() == np.ascontiguousarray(want).tobytes(), (
            f'{name}: runner and fmpy master differ, first at row {int(np.argmax(got != want))}, '
            f'max |diff| {np.max(np.abs(got - want))}')
    # the run is not trivial: the stage moves, the sensor sees it, the estimate follows
    assert np.max(np.abs(res['plant.omega_y'])) > 1.0
    assert np.std(res['sensor.y_1A']) > 2 * 1e-4  # noise_sigma of the package: 1e-4 V
    tail = slice(n // 2, None)
    err = res['estimator.omega'][tail] - res['plant.omega_y'][tail]
    assert np.sqrt(np.mean(err ** 2)) < 0.5 * np.sqrt(np.mean(res['plant.omega_y'][tail] ** 2))


def test_seeds_and_settings_reach_the_fmus(case_a):
    a, _ = runner.run(case_a, stop_time=2e-4)
    b, _ = runner.run(case_a, stop_time=2e-4)
    c, _ = runner.run(case_a, stop_time=2e-4, settings={'sensor.seed': 12})
    assert a['sensor.y_1A'].tobytes() == b['sensor.y_1A'].tobytes()          # reproducible
    assert a['sensor.y_1A'].tobytes() != c['sensor.y_1A'].tobytes()          # the seed matters
    assert a['plant.theta_y'].tobytes() == c['plant.theta_y'].tobytes()      # ... only to the sensor
    d, _ = runner.run(case_a, stop_time=2e-4, settings={'drive.amplitude': 0.6})
    assert math.isclose(np.max(np.abs(d['sensor.u_drive'])), 0.5 * np.max(np.abs(a['sensor.u_drive'])), rel_tol=1e-12)


@pytest.mark.parametrize('setting, needle', [
    ({'estimator.no_such_variable': 1.0}, 'no_such_variable'),
    ({'nobody.seed': 1}, 'nobody'),
    ({'sensor.noise_sigma': -1.0}, 'noise_sigma'),     # refused by the FMU: the log names it
    ({'estimator.jacobian': 'two'}, 'jacobian'),
])
def test_bad_settings_are_refused_with_their_name(case_a, setting, needle):
    with pytest.raises(RuntimeError) as e:
        runner.run(case_a, stop_time=1e-5, settings=setting)
    assert needle in str(e.value)


def test_a_step_that_is_not_a_multiple_of_ts_is_refused(case_a):
    with pytest.raises(RuntimeError) as e:
        runner.run(case_a, stop_time=1e-4, step=1e-6)
    msg = str(e.value)
    assert 'estimator' in msg and 'Ts' in msg, msg
