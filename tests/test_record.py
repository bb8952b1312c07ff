"""`./run record` and `./run identify --data` (issue 16 items 2, 4, 5). Case A on a stage a user brings:
a copy of our PiezoStagePlant whose MJCF main-axis hinge (ry) is 5 % stiffer and 30 % more
damped. Its identification experiments, written as a record folder, give the parameters the same
experiments give in memory (what `identify --plant` computes) bit for bit; the device is found as
it is (its frequency and damping, not the nominal's); a folder with a bad file, column or setting
is refused naming it, and nothing is written. Case B on the foreign scanner of test_tool.py and
case C on our scanner: the folder gives the in-memory parameters bit for bit."""
import json
import math
import os
import subprocess
import sys

import pytest

from foreign import scaled_joint
from memscosim import ROOT, fmu_path, tool
from memscosim.case_a import ident as AI

STIFF, DAMP = 1.05, 1.30
F_DESIGN, ZETA_DESIGN = 1714.5, 0.005


def foreign_stage(tmp_path, stiff=STIFF, damp=DAMP):
    """PiezoStagePlant.fmu with piezo_stage's ry (main tilt) hinge stiffness and damping scaled."""
    return scaled_joint('PiezoStagePlant', 'piezo_stage.xml', tmp_path / 'MyStage.fmu', stiff, damp, joint='ry')


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp('record_a')
    plant = foreign_stage(d)
    folder = str(d / 'rec')
    ex = tool.record('a', plant, folder, log=lambda m: None)
    return d, plant, folder, ex


def test_record_then_identify_equals_identify_on_the_plant(recorded):
    d, plant, folder, ex = recorded
    # what identify --plant computes from these experiments (tool._identify_a: identify_from)
    p_mem, _, _ = tool._identify_a(False, ex)
    doc = tool.identify('a', out=str(d / 'from_data.json'), data=folder, log=lambda m: None)
    assert doc['parameters'] == json.loads(json.dumps(p_mem))
    assert doc['data']['path'] == os.path.abspath(folder) and len(doc['data']['sha256']) == 64
    assert os.path.exists(d / 'from_data.ssv')
    man = json.load(open(os.path.join(folder, 'manifest.json')))
    assert man['meta']['plant']['sha256'] and man['case'] == 'a'


def test_the_foreign_stage_is_found_as_it_is(recorded):
    """The MJCF's joints are k = I w^2 and b = 2 zeta I w (piezo_stage.xml): scaling k by s and b
    by c gives f = 1714.5 sqrt(s) Hz and zeta = 0.005 c / sqrt(s); the README states f_n within
    0.1 % and zeta within 5 %."""
    d, plant, folder, ex = recorded
    p, _, diag = tool._identify_a(False, ex)
    f_true = F_DESIGN * math.sqrt(STIFF)
    z_true = ZETA_DESIGN * DAMP / math.sqrt(STIFF)
    f_id = p['omega_n'] / (2 * math.pi)
    print(f"\nforeign stage: f_n {f_id:.3f} Hz (truth {f_true:.3f}, design {F_DESIGN}), zeta {p['zeta']:.6f} "
          f"(truth {z_true:.6f}), b_c {p['b_c']:.1f}; ring-down {diag['f_ringdown_Hz']:.2f} Hz, drive "
          f"{diag['f_drive_Hz']:.2f} Hz, sweep {diag['sweep_Hz'][0]}-{diag['sweep_Hz'][-1]} Hz")
    assert f_true / F_DESIGN - 1 > 0.02, 'the device differs from the design by several percent'
    assert abs(f_id / f_true - 1) < 1e-3
    assert abs(p['zeta'] / z_true - 1) < 0.05
    assert abs(diag['f_drive_Hz'] - (f_true - AI.DETUNING)) < 1.0
    assert diag['sweep_Hz'][0] < f_true < diag['sweep_Hz'][-1]


def _copy(folder, dst):
    """A copy of a record folder by hard links (the tests rewrite the files they break)."""
    os.makedirs(dst)
    for n in os.listdir(folder):
        os.link(os.path.join(folder, n), os.path.join(dst, n))
    return dst


def _rewrite(path, fn):
    text = open(path).read()
    os.remove(path)            # a hard link: do not change the original
    with open(path, 'w') as fh:
        fh.write(fn(text))


def _manifest(folder, fn):
    m = json.load(open(os.path.join(folder, 'manifest.json')))
    fn(m)
    os.remove(os.path.join(folder, 'manifest.json'))
    json.dump(m, open(os.path.join(folder, 'manifest.json'), 'w'))


def _exp(m, name):
    return next(e for e in m['experiments'] if e['name'] == name)


BAD = {
    'unit': (lambda f: _rewrite(os.path.join(f, 'ringdown.csv'), lambda t: t.replace('u_drive [V]', 'u_drive [mV]', 1)) or
             _manifest(f, lambda m: _exp(m, 'ringdown')['columns'].update(u_drive='mV')),
             r"ringdown.csv: column 'u_drive' is in \[mV\], expected \[V\]"),
    'column': (lambda f: _rewrite(os.path.join(f, 'zero_input.csv'), lambda t: t.replace('y_2A [V]', 'y2A [V]', 1)),
               r"zero_input.csv: its columns .*'y2A': 'V'.* differ from the manifest's"),
    'nan': (lambda f: _rewrite(os.path.join(f, 'zero_input_ldv.csv'),
                               lambda t: '\n'.join(ln if i != 30 else ln.split(',')[0] + ',nan'
                                                   for i, ln in enumerate(t.split('\n')))),
            r"zero_input_ldv.csv: row 30 .* column 'ldv': nan is not a number"),
    'time': (lambda f: _rewrite(os.path.join(f, 'ringdown_ldv.csv'),
                                lambda t: '\n'.join(ln if i != 12 else t.split('\n')[10] for i, ln in enumerate(t.split('\n')))),
             r'ringdown_ldv.csv: time does not increase at row 12'),
    'rate': (lambda f: _manifest(f, lambda m: _exp(m, 'sweep').update(sample_rate=500000.0)),
             r'sweep.csv: its samples are at 625000 Hz, the manifest says sample_rate = 500000 Hz'),
    'setting': (lambda f: _manifest(f, lambda m: _exp(m, 'bias_on')['settings'].pop('freq')),
                r"bias_on.csv: the manifest gives no setting 'freq'"),
    'periods': (lambda f: _manifest(f, lambda m: _exp(m, 'bias_on')['settings'].update(freq=1740.3)),
                r'bias_on.csv: setting freq = 1740.3 Hz gives .* periods'),
    'short': (lambda f: _rewrite(os.path.join(f, 'zero_input.csv'), lambda t: '\n'.join(t.split('\n')[:200]) + '\n'),
              r"zero_input.csv: 0.000316\d* s recorded, the experiment 'zero_input' needs at least 0.001 s"),
    'missing': (lambda f: os.remove(os.path.join(f, 'bias_off.csv')), r'bias_off.csv: missing'),
}


@pytest.mark.parametrize('case', sorted(BAD))
def test_bad_records_are_named(recorded, tmp_path, case):
    d, plant, folder, ex = recorded
    bad = _copy(folder, str(tmp_path / case))
    breaker, match = BAD[case]
    breaker(bad)
    out = tmp_path / 'p.json'
    with pytest.raises(tool.ToolError, match=match):
        tool.identify('a', out=str(out), data=bad, log=lambda m: None)
    assert not out.exists() and not (tmp_path / 'p.ssv').exists()


def test_cli(recorded, tmp_path):
    d, plant, folder, ex = recorded
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, 'python'))
    both = subprocess.run([sys.executable, '-m', 'memscosim', 'identify', 'a', '--plant', plant, '--data', folder,
                           '--out', str(tmp_path / 'x.json')], env=env, capture_output=True, text=True, timeout=600)
    assert both.returncode == 2 and 'either --plant FMU or --data DIR' in both.stderr
    nob = subprocess.run([sys.executable, '-m', 'memscosim', 'record', 'a', '--plant', plant, '--set', 'nothing=1',
                          '--out', str(tmp_path / 'r')], env=env, capture_output=True, text=True, timeout=600)
    assert nob.returncode == 2 and "declares no variable 'nothing'" in nob.stderr and not (tmp_path / 'r').exists()
    none = subprocess.run([sys.executable, '-m', 'memscosim', 'identify', 'a', '--data', str(tmp_path / 'nothing'),
                           '--out', str(tmp_path / 'x.json')], env=env, capture_output=True, text=True, timeout=600)
    assert none.returncode == 2 and 'no such folder' in none.stderr
    assert not (tmp_path / 'x.json').exists()


@pytest.fixture(scope='module')
def recorded_b(tmp_path_factory):
    from test_tool import foreign_scanner
    d = tmp_path_factory.mktemp('record_b')
    plant = foreign_scanner(d)
    folder = str(d / 'rec')
    ex = tool.record('b', plant, folder, log=lambda m: None)
    return d, plant, folder, ex


def test_case_b_record_then_identify_equals_identify_on_the_plant(recorded_b):
    """Case B's training trials and zero-input record as a folder (v_drive, y_cap, psd; the cut
    in the manifest) give the parameters the same records give in memory, bit for bit, and no
    truth is in the files."""
    d, plant, folder, ex = recorded_b
    p_mem, _, diag_mem = tool._identify_b(False, ex)
    doc = tool.identify('b', out=str(d / 'b.json'), data=folder, log=lambda m: None)
    assert doc['parameters'] == json.loads(json.dumps(p_mem))
    assert doc['identification']['schedule_scale'] == diag_mem['schedule_scale'] > 1.04
    man = json.load(open(os.path.join(folder, 'manifest.json')))
    cols = {c for e in man['experiments'] for c in e['columns']}
    assert cols == {'v_drive', 'y_cap', 'psd'}


def test_case_b_bad_cut_is_named(recorded_b, tmp_path):
    d, plant, folder, ex = recorded_b
    bad = _copy(folder, str(tmp_path / 'cut'))
    name = f"trial_{ex['train'][0]['trial']}"
    _manifest(bad, lambda m: _exp(m, name)['settings'].update(t_cut=0.5))
    with pytest.raises(tool.ToolError, match=rf'{name}.csv: setting t_cut = 0.5 s is not the time of sample n_pre'):
        tool.identify('b', out=str(tmp_path / 'p.json'), data=bad, log=lambda m: None)
    assert not (tmp_path / 'p.json').exists()


def test_case_c_record_then_identify_equals_identify_on_the_plant(tmp_path):
    """Case C's ring-down (v_o1, theta_psd, the meter's C at rest), noise record and training
    sweep (quick variant) as a folder give the in-memory parameters bit for bit; a folder whose
    ring-down lacks the meter's reading is refused naming it."""
    folder = str(tmp_path / 'rec')
    ex = tool.record('c', fmu_path('MicroScannerPlant'), folder, quick=True, log=lambda m: None)
    p_mem, _, _ = tool._identify_c(True, ex)
    doc = tool.identify('c', out=str(tmp_path / 'c.json'), data=folder, quick=True, log=lambda m: None)
    assert doc['parameters'] == json.loads(json.dumps(p_mem))
    bad = _copy(folder, str(tmp_path / 'bad'))
    _manifest(bad, lambda m: _exp(m, 'ringdown')['settings'].pop('c_meter'))
    with pytest.raises(tool.ToolError, match=r'ringdown.csv: setting c_meter = None F'):
        tool.identify('c', out=str(tmp_path / 'p.json'), data=bad, log=lambda m: None)
    assert not (tmp_path / 'p.json').exists()


def test_no_resonance_is_named(tmp_path):
    """A stage four times stiffer (its tilt mode at 3429 Hz, above the 1000-3000 Hz the
    ring-down looks in): the identification stops at the ring-down and says so; nothing is written."""
    plant = foreign_stage(tmp_path, stiff=4.0, damp=1.0)
    out = tmp_path / 'stiff.json'
    with pytest.raises(tool.ToolError, match=r'\(ring-down\) no resonance found between 1000 and 3000 Hz'):
        tool.identify('a', plant, str(out), log=lambda m: None)
    assert not out.exists()
