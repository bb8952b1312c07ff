"""The record format (memscosim.records; issue 16's data files): a written folder reads back bit
for bit, and each kind of bad data is refused with an error naming the file and the column or
setting, by `read` and, for what it would write, by `write` (which then writes nothing)."""
import json
import math
import os

import numpy as np
import pytest

from memscosim import records as R


def _exp(name='ringdown', n=1000, fs=500e3, cols=None):
    cols = cols or {'theta': 'rad', 'y_cap': 'V'}
    t = np.arange(n) / fs + 0.25
    d = np.column_stack([t] + [np.sin(2 * math.pi * 625 * t + i) * 10 ** -(i + 2) for i in range(len(cols))])
    return R.Experiment(name=name, columns=dict(cols), data=d, sample_rate=fs, temperature=24.5,
                        instrument=dict(daq='NI PCIe-6251', adc_bits=16), settings=dict(v_bias=10.0))


NEEDS = {'ringdown': R.Need({'theta': 'rad', 'y_cap': 'V'}, min_duration=1e-3)}


def test_round_trip_is_bit_for_bit(tmp_path):
    a, b = _exp(), _exp('zero_input', n=50, fs=1e6, cols={'y_cap': 'V'})
    R.write(tmp_path / 'rec', 'b', [a, b], meta=dict(plant='MicroScannerPlant.fmu'))
    got = R.read(tmp_path / 'rec', NEEDS)
    assert set(got) == {'ringdown', 'zero_input'}
    for e in (a, b):
        g = got[e.name]
        assert np.array_equal(g.data, e.data) and g.columns == e.columns
        assert (g.sample_rate, g.temperature, g.instrument, g.settings) == (e.sample_rate, e.temperature, e.instrument, e.settings)
    assert np.array_equal(got['ringdown'].column('y_cap'), a.data[:, 2])
    man = json.load(open(tmp_path / 'rec' / 'manifest.json'))
    assert man['case'] == 'b' and man['meta']['plant'] == 'MicroScannerPlant.fmu'
    assert open(tmp_path / 'rec' / 'ringdown.csv').readline().strip() == 't [s],theta [rad],y_cap [V]'


def _written(tmp_path):
    R.write(tmp_path / 'rec', 'b', [_exp()])
    return tmp_path / 'rec'


def _edit_csv(folder, fn):
    p = folder / 'ringdown.csv'
    lines = open(p).read().split('\n')
    open(p, 'w').write('\n'.join(fn(lines)))


def _raises(folder, *needles, needs=NEEDS):
    with pytest.raises(R.RecordError) as e:
        R.read(folder, needs)
    for n in needles:
        assert n in str(e.value), str(e.value)


def test_a_missing_column_is_named(tmp_path):
    f = _written(tmp_path)
    _raises(f, 'ringdown.csv', "no column 'omega'", needs={'ringdown': R.Need({'omega': 'rad/s'})})


def test_a_misnamed_column_is_named(tmp_path):
    f = _written(tmp_path)
    _edit_csv(f, lambda L: [L[0].replace('theta [rad]', 'angle [rad]')] + L[1:])
    _raises(f, 'ringdown.csv', 'angle', 'differ from the manifest')


def test_a_wrong_unit_is_named(tmp_path):
    f = _written(tmp_path)
    m = json.load(open(f / 'manifest.json'))
    m['experiments'][0]['columns']['theta'] = 'deg'
    json.dump(m, open(f / 'manifest.json', 'w'))
    _edit_csv(f, lambda L: [L[0].replace('theta [rad]', 'theta [deg]')] + L[1:])
    _raises(f, 'ringdown.csv', "column 'theta' is in [deg], expected [rad]")


def test_time_that_does_not_increase_is_named(tmp_path):
    f = _written(tmp_path)
    _edit_csv(f, lambda L: L[:10] + [L[11], L[10]] + L[12:])
    _raises(f, 'ringdown.csv', 'time does not increase at row 11')


def test_a_nan_row_is_named(tmp_path):
    f = _written(tmp_path)
    _edit_csv(f, lambda L: L[:20] + [','.join(L[20].split(',')[:2] + ['nan'])] + L[21:])
    _raises(f, 'ringdown.csv', 'row 20', "column 'y_cap'", 'not a number')


def test_an_empty_cell_is_a_nan(tmp_path):
    f = _written(tmp_path)
    _edit_csv(f, lambda L: L[:5] + [','.join([L[5].split(',')[0], '', L[5].split(',')[2]])] + L[6:])
    _raises(f, 'ringdown.csv', 'row 5', "column 'theta'")


def test_a_record_too_short_is_named(tmp_path):
    f = _written(tmp_path)
    _raises(f, 'ringdown.csv', 'needs at least 0.01 s', needs={'ringdown': R.Need({'theta': 'rad'}, min_duration=0.01)})


def test_a_sample_rate_other_than_the_manifests_is_named(tmp_path):
    f = _written(tmp_path)
    m = json.load(open(f / 'manifest.json'))
    m['experiments'][0]['sample_rate'] = 250e3
    json.dump(m, open(f / 'manifest.json', 'w'))
    _raises(f, 'ringdown.csv', 'the manifest says sample_rate = 250000 Hz', '500000')


def test_decimated_rows_are_uneven_sampling(tmp_path):
    f = _written(tmp_path)
    _edit_csv(f, lambda L: L[:30] + L[31:])
    with pytest.raises(R.RecordError) as e:
        R.read(f, NEEDS)
    assert 'ringdown.csv' in str(e.value)


def test_missing_files_and_experiments_and_bad_manifests_are_named(tmp_path):
    f = _written(tmp_path)
    _raises(f, "no experiment 'training'", needs={'training': R.Need({'y_cap': 'V'})})
    os.remove(f / 'ringdown.csv')
    _raises(f, 'ringdown.csv', 'missing')
    open(f / 'manifest.json', 'w').write('{not json')
    _raises(f, 'manifest.json', 'not JSON')
    os.remove(f / 'manifest.json')
    _raises(f, 'no manifest')
    g = _written(tmp_path / 'other')
    m = json.load(open(g / 'manifest.json'))
    m['experiments'][0]['file'] = '../../etc/passwd.csv'
    json.dump(m, open(g / 'manifest.json', 'w'))
    _raises(g, 'must be a .csv in the folder')


def test_write_refuses_what_read_would_and_writes_nothing(tmp_path):
    bad = _exp()
    bad.data[7, 1] = math.nan
    with pytest.raises(R.RecordError, match="row 8 .*column 'theta'"):
        R.write(tmp_path / 'rec', 'b', [bad])
    assert not (tmp_path / 'rec').exists()
    assert [p for p in os.listdir(tmp_path)] == [], 'no temporary folder left behind'
    # a failure keeps an existing folder as it was
    R.write(tmp_path / 'rec', 'b', [_exp()])
    before = open(tmp_path / 'rec' / 'ringdown.csv').read()
    with pytest.raises(R.RecordError):
        R.write(tmp_path / 'rec', 'b', [bad])
    assert open(tmp_path / 'rec' / 'ringdown.csv').read() == before
