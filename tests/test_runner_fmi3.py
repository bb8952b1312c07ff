"""The Rust runner (cosim-runner) on SSP packages of FMI 3.0 FMUs (`ssp.write(..., fmi=3)`, the
FMUs of build/fmus/fmi3): every case gives the bits of the same package of FMI 2.0 FMUs, column
for column, under each master algorithm; a package that mixes the versions (the runner reads
each FMU's fmiVersion) too; and a broken FMI 3.0 FMU is refused with a message naming the
component and the cause.

The FMI 3.0 FMUs are the 2.0 ones behind the 3.0 C API of the same layer (tests/test_fmi3.py:
bit-identical under fmpy), so any difference here is the runner's 3.0 path. Short stop times: the
comparison is of two import paths, not of the physics (tests/test_runner.py, tests/test_ssp.py)."""
import io
import json
import re
import shutil
import zipfile

import pytest

from memscosim import runner, ssp
from memscosim.case_a import cosim as cc

# (case, stop time): 60-300 communication steps each; 'b+e', 'c+e': cases B and C with their
# estimator FMUs (on the FMUs' start values: the coupling is under test, not the identification)
RUNS = {'a': 1e-4, 'b': 4e-4, 'c': 6e-6, 'b+e': 4e-4, 'c+e': 6e-6}


@pytest.fixture(scope='module')
def packages(tmp_path_factory):
    """{case: {2: path, 3: path}}: each case's package written from the 2.0 and the 3.0 FMUs."""
    d = tmp_path_factory.mktemp('ssp3')
    pf = d / 'case_a_params_test.json'
    pf.write_text(json.dumps(dict(cc.NOMINAL_ESTIMATOR, Q=0.5, R=1e-8)))
    systems = {'a': lambda: ssp.SYSTEMS['a'](params_file=str(pf)), 'b': ssp.SYSTEMS['b'], 'c': ssp.SYSTEMS['c'],
               'b+e': lambda: ssp.SYSTEMS['b'](estimator={}), 'c+e': lambda: ssp.SYSTEMS['c'](estimator={})}
    return {c: {v: ssp.write(make(), out_dir=str(d / c / f'fmi{v}'), fmi=v) for v in (2, 3)}
            for c, make in systems.items()}


def _same(a, b, what):
    assert set(a) == set(b), f'{what}: columns differ: {sorted(set(a) ^ set(b))}'
    for name in a:
        assert a[name].tobytes() == b[name].tobytes(), (
            f'{what}: {name} differs, first at row {int((a[name] != b[name]).argmax())}')


def _fmu_versions(path):
    with zipfile.ZipFile(path) as z:
        out = {}
        for n in z.namelist():
            if n.endswith('.fmu'):
                with zipfile.ZipFile(io.BytesIO(z.read(n))) as f:
                    md = f.read('modelDescription.xml').decode()
                out[n] = re.search(r'fmiVersion="([^"]+)"', md).group(1)
        return out


def test_packages_hold_the_version_asked_for(packages):
    for case, p in packages.items():
        assert set(_fmu_versions(p[2]).values()) == {'2.0'}, case
        assert set(_fmu_versions(p[3]).values()) == {'3.0'}, case
        assert _fmu_versions(p[2]).keys() == _fmu_versions(p[3]).keys()
        # the same system and parameter set: only the FMUs differ
        assert ssp.parameters(p[2]) == ssp.parameters(p[3])
        with zipfile.ZipFile(p[2]) as z2, zipfile.ZipFile(p[3]) as z3:
            assert z2.read('SystemStructure.ssd') == z3.read('SystemStructure.ssd')


@pytest.mark.parametrize('master', ['spec', 'jacobi', 'parallel'])
@pytest.mark.parametrize('case', sorted(RUNS))
def test_fmi3_package_gives_the_fmi2_bits(packages, case, master):
    stop = RUNS[case]
    r2, s2 = runner.run(packages[case][2], stop_time=stop, master=master)
    r3, s3 = runner.run(packages[case][3], stop_time=stop, master=master)
    assert s2['steps'] == s3['steps'] > 50
    _same(r2, r3, f'case {case}, {master}')
    assert not s3['stderr'], f'the FMI 3.0 FMUs logged: {s3["stderr"]}'
    moving = 'plant.theta_y' if case == 'a' else 'plant.theta'
    assert abs(r3[moving]).max() > 0.0
    if 'estimator.P_theta' in r3:
        assert (r3['estimator.P_theta'] != r3['estimator.P_theta'][0]).any()


def _rewrite(src, dst, member, edit):
    """Copies package `src` to `dst` with resources/<member> replaced by edit(bytes of it)."""
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(dst, 'w') as out:
        for i in z.infolist():
            data = z.read(i.filename)
            out.writestr(i, edit(data) if i.filename == f'resources/{member}' else data)
    return dst


def _edit_fmu(files):
    """An FMU-archive edit: files {name: fn(bytes) -> bytes or None (removed)}."""
    def edit(data):
        buf = io.BytesIO()
        with zipfile.ZipFile(io.BytesIO(data)) as f, zipfile.ZipFile(buf, 'w', zipfile.ZIP_DEFLATED) as g:
            for j in f.infolist():
                d = f.read(j.filename)
                for name, fn in files.items():
                    if re.fullmatch(name, j.filename):
                        d = fn(d)
                if d is not None:
                    g.writestr(j, d)
        return buf.getvalue()
    return edit


def test_a_package_mixing_the_versions_gives_the_same_bits(packages, tmp_path):
    """Case A with the FMI 2.0 drive and sensor in the FMI 3.0 package: each FMU's own version
    decides how the runner calls it."""
    p2, p3 = packages['a'][2], packages['a'][3]
    with zipfile.ZipFile(p2) as z:
        fmu2 = {n: z.read(f'resources/{n}') for n in ('DriveSource.fmu', 'ParallelPlateSensor.fmu')}
    mixed = p3
    for n, data in fmu2.items():
        out = tmp_path / f'mixed_{n}.ssp'
        mixed = _rewrite(mixed, out, n, lambda _, data=data: data)
    shutil.move(mixed, tmp_path / 'case_a.ssp')  # the parameter set is named after the package
    mixed = tmp_path / 'case_a.ssp'
    assert sorted(set(_fmu_versions(mixed).values())) == ['2.0', '3.0']
    r2, _ = runner.run(p2, stop_time=RUNS['a'])
    rm, _ = runner.run(mixed, stop_time=RUNS['a'])
    _same(r2, rm, 'case A, FMI 2.0 and 3.0 components mixed')


def _token(d):
    return re.sub(rb'instantiationToken="[^"]*"', b'instantiationToken="{00000000-0000-0000-0000-000000000000}"', d)


@pytest.mark.parametrize('what, files, needles', [
    ('wrong instantiation token', {'modelDescription.xml': _token},
     ['estimator', 'fmi3InstantiateCoSimulation', 'unknown instantiationToken {00000000-0000-0000-0000-000000000000}']),
    ('no binary for x86_64-linux', {r'binaries/x86_64-linux/.*': lambda d: None},
     ['estimator', 'StageEstimator.fmu', 'x86_64-linux']),
    ('an fmiVersion the runner does not import',
     {'modelDescription.xml': lambda d: d.replace(b'fmiVersion="3.0"', b'fmiVersion="4.0"')},
     ['estimator', 'StageEstimator.fmu', 'fmiVersion "4.0"']),
])
def test_a_broken_fmi3_fmu_is_refused_naming_it(packages, tmp_path, what, files, needles):
    bad = _rewrite(packages['a'][3], tmp_path / 'case_a.ssp', 'StageEstimator.fmu', _edit_fmu(files))
    with pytest.raises(RuntimeError) as e:
        runner.run(bad, stop_time=1e-5)
    msg = str(e.value)
    for n in needles:
        assert n in msg, f'{what}: {n!r} not in the message: {msg}'
