"""Fabricated devices in the Python pipelines (issue 15 item 3): the device context reaches every
plant and circuit FMU a pipeline makes and never an estimator; the population sweep runs a case's
whole pipeline per device, records a device whose pipeline fails instead of crashing, and
summarises median and p90; the report opens with the headline table and a contents list."""
import math

import numpy as np
import pytest

from memscosim import devices, fmu_path, population as P, report
from memscosim.slave import Slave


def _device_of(ident, **params):
    with Slave(fmu_path(ident), 'probe', **params) as s:
        if 'device_seed' not in s.vr:
            return None
        return s.fmu.getInteger([s.vr['device_seed']])[0]


def test_the_device_context_reaches_plants_and_circuits_only():
    assert devices.current() == 0
    assert _device_of('CombSensor') == 0
    with devices.fabricated(7) as seed:
        assert seed == 7 and devices.current() == 7
        for ident, kw in (('CombSensor', {}), ('ParallelPlateSensor', {}), ('AmdmCircuit', {}),
                          ('MicroScannerPlant', dict(model='scanner_ch4'))):
            assert _device_of(ident, **kw) == 7, ident
        # an explicit device_seed wins; estimators never learn the device
        assert _device_of('CombSensor', device_seed=2) == 2
        assert _device_of('ThresholdEstimator') is None
        with devices.fabricated(3):
            assert devices.current() == 3
        assert devices.current() == 7
    assert devices.current() == 0
    with pytest.raises(ValueError, match='-1'):
        with devices.fabricated(-1):
            pass


def test_quantiles_are_the_median_and_the_p90_of_the_magnitude():
    med, p90 = P.quantiles([-5.0] + [1.0] * 9 + [float('nan')])
    assert med == 1.0
    assert p90 == pytest.approx(np.percentile([5.0] + [1.0] * 9, 90))
    assert all(math.isnan(x) for x in P.quantiles([float('nan')]))


def test_a_failing_device_is_a_counted_result_not_a_crash(monkeypatch):
    class Broken:
        METRICS = [('x', 'a metric', 1.0)]

        @staticmethod
        def pipeline(quick):
            if devices.current() == 2:
                raise RuntimeError(f'no resonance found on device {devices.current()}')
            return dict(x=float(devices.current()))
    monkeypatch.setattr(P, 'case_report', lambda case: Broken)
    rows = [P.device_point('z', s, True) for s in (1, 2, 3)]
    assert [r['error'] for r in rows] == ['', 'RuntimeError: no resonance found on device 2', '']
    assert math.isnan(rows[1]['x'])
    (s,) = P.summarise(rows, {'z': dict(x=0.5)})
    assert (s['median'], s['failed'], s['devices'], s['nominal'], s['dissertation']) == (2.0, 1, 3, 0.5, 1.0)


def test_case_c_over_two_devices_as_a_dask_sweep(tmp_path):
    """The real pipeline (case C, quick: identification on the device's training sweep, then the
    test with both filters), devices 1 and 2 on two Dask workers; each device's figures differ
    from the other's and a rerun of one device gives its numbers again."""
    rows = P.sweep(('c',), 2, quick=True, workers=2)
    assert [(r['case'], r['device_seed'], r['error']) for r in rows] == [('c', 1, ''), ('c', 2, '')]
    for r in rows:
        assert 0 < r['ukf_phase'] < 5 and 0 < r['ekf_amplitude'] < 5, r
    assert rows[0]['ukf_phase'] != rows[1]['ukf_phase']
    again = P.device_point('c', 1, True)
    assert again['ukf_phase'] == rows[0]['ukf_phase']
    summary = P.summarise(rows)
    P.write(tmp_path, rows, summary)
    assert (tmp_path / 'population.png').stat().st_size > 0
    md = '\n'.join(P.markdown(rows, summary, 2, True, 60.0))
    assert 'Table 5.3 UKF phase RMSE' in md and '0 of 2' in md
    print('\n' + md)


def test_the_report_opens_with_the_headline_and_a_contents_list():
    run = {'sections': {
        'case_c': {'parameters': {'headline': {'metrics': dict(ekf_phase=0.28, ukf_phase=0.27, ekf_amplitude=0.01,
                                                               ukf_amplitude=0.02), 'records': 'test 3.3 ms'}}},
        'population': {'parameters': {'summary': [dict(case='c', metric='ukf_phase', median=0.3, p90_abs=0.45)]}}}}
    L = report.headline(run, quick=True)
    row = next(x for x in L if 'UKF phase' in x)
    assert '| 0.39 | 0.27 | 0.3 | 0.45 | test 3.3 ms |' in row, row
    assert any('Table 3.5' in x and 'section not run' in x for x in L)
    body = ['## Case C: shared drive/sense electrodes, AMDM, EKF vs UKF', 'text', '### sub', '## SSP packages']
    toc = report.contents(body)
    assert toc[2] == '- [Case C: shared drive/sense electrodes, AMDM, EKF vs UKF](#case-c-shared-drivesense-electrodes-amdm-ekf-vs-ukf)'
    assert len([x for x in toc if x.startswith('- ')]) == 2
    page = report.to_html('\n'.join(toc + body))
    assert 'id="case-c-shared-drivesense-electrodes-amdm-ekf-vs-ukf"' in page
    assert '<a href="#case-c-shared-drivesense-electrodes-amdm-ekf-vs-ukf">' in page


def test_a_devices_ring_down_is_measured_once(monkeypatch):
    """`devices.frequency_scale` is called for every drive sample of case B: the ring-down behind it
    runs once per device and settings (a plant instance each), then comes from the cache."""
    import memscosim.slave as S
    made = []

    class Counting(S.Slave):
        def __init__(self, *a, **k):
            made.append(a[0])
            super().__init__(*a, **k)
    monkeypatch.setattr(S, 'Slave', Counting)
    p = dict(model='scanner_ch4', theta_start=1e-3, T_noise=0.0)
    with devices.fabricated(5):
        s1 = devices.frequency_scale(p, 2e-6, 3000)
        s2 = devices.frequency_scale(p, 2e-6, 3000)
    assert s1 == s2 and s1 != 1.0
    assert len(made) == 2, made            # device 5 and the design, once each
    with devices.fabricated(0):
        assert devices.frequency_scale(p, 2e-6, 3000) == 1.0
    assert len(made) == 2
