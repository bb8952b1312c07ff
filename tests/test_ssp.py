"""SSP packages (python/memscosim/ssp.py) of the three systems: valid SSP 1.0 (fmpy validates the
SSD and the parameter set against the standard's schemas), self-contained, and simulated by
fmpy's own SSP support (fmpy.ssp.simulate_ssp) with exactly the runner's results in the runner's
fmpy-compatible mode (`--master jacobi`), column for column, bit for bit.

fmpy 0.3.32's SSP support, read from its source: it parses the SSD (validated), instantiates
the components in document order, applies only the parameter set passed to simulate_ssp (the
SSD's own ParameterBindings are parsed but not applied: we pass the package's .ssv), and runs a
Jacobi loop (every connector starts at 0.0; each component gets its inputs, steps and is read;
then all connections copy outputs to inputs; `time += step` while `time < stop`). Its
`set_value` sets String parameters not at all (it raises) and turns every Boolean literal into
True (`'false' != 0.0`); the package needs a String (the scanner's `model`), so the test
replaces that one function with `ssp.fmpy_set_value`, which handles both - everything else is fmpy's.

Cases B and C are the packages this branch can build (drive, plant, circuit): their estimator
FMUs are added by the case issues (ssp.py, _case_b / _case_c)."""
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp import simulation as fmpy_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv

from memscosim import FMU_DIR
from memscosim.case_a import cosim as cc
from memscosim import runner, ssp

# (case, stop time): about 300-1000 communication steps each
RUNS = {'a': 5e-4, 'b': 2e-3, 'c': 1e-4}


@pytest.fixture(scope='module')
def packages(tmp_path_factory):
    d = tmp_path_factory.mktemp('ssp')
    pf = d / 'case_a_params_test.json'
    pf.write_text(json.dumps(dict(cc.NOMINAL_ESTIMATOR, Q=0.5, R=1e-8)))
    systems = {'a': ssp.SYSTEMS['a'](params_file=str(pf)), 'b': ssp.SYSTEMS['b'](), 'c': ssp.SYSTEMS['c']()}
    return {c: (ssp.write(s, out_dir=str(d)), s) for c, s in systems.items()}


@pytest.mark.parametrize('case', sorted(RUNS))
def test_package_is_valid_ssp_and_self_contained(packages, case):
    path, system = packages[case]
    sd = read_ssd(path)  # validates against SystemStructureDescription.xsd (SSP 1.0)
    ps = read_ssv(path, resource=f'resources/case_{case}.ssv')  # validates the .ssv
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
    for comp in sd.system.elements:
        assert comp.source in names, f'{comp.source} is not inside the package'
    want = {f'{c}.{k}': v for c, _, p in system['components'] for k, v in p.items()}
    got = ssp.parameters(path)
    assert set(got) == set(want)
    for k, v in want.items():
        assert got[k] == v and type(got[k]) is type(v if not isinstance(v, float) else 0.0), k
    assert len(ps.parameters) == len(want)
    # every input of every component is connected
    for comp in sd.system.elements:
        for con in comp.connectors:
            if con.kind == 'input':
                assert any(c.endElement == comp.name and c.endConnector == con.name
                           for c in sd.system.connections), f'{comp.name}.{con.name} unconnected'


@pytest.mark.parametrize('case', sorted(RUNS))
def test_fmpy_ssp_gives_the_runners_results(packages, case, monkeypatch):
    (path, system), stop = packages[case], RUNS[case]
    h = system['step']
    monkeypatch.setattr(fmpy_ssp, 'set_value', ssp.fmpy_set_value)
    ps = read_ssv(path, resource=f'resources/case_{case}.ssv')
    ref = fmpy_ssp.simulate_ssp(path, stop_time=stop, step_size=h, parameter_set=ps)
    res, summary = runner.run(path, stop_time=stop, step=h, master='jacobi')
    assert summary['steps'] == len(ref)
    assert set(res) == set(ref.dtype.names)
    for name in ref.dtype.names:
        want = np.ascontiguousarray(ref[name], dtype=np.float64)
        assert res[name].tobytes() == want.tobytes(), (
            f'case {case}: {name} differs between fmpy.ssp and the runner, first at row '
            f'{int(np.argmax(res[name] != want))}')
    # the runs are not trivial: the plant moves
    moving = 'plant.theta_y' if case == 'a' else 'plant.theta'
    assert np.max(np.abs(res[moving])) > 0.0


def test_spec_and_jacobi_masters_differ_only_where_a_connection_lags(packages):
    """Case A: the plant sees u(t_k) in both algorithms (the drive's output after step k-1 is
    u(t_k)), so the truth is identical; the estimator gets y(t_{k-1}) under Jacobi, one step late,
    so its estimate differs."""
    path = packages['a'][0]
    spec, _ = runner.run(path, stop_time=RUNS['a'])
    jac, _ = runner.run(path, stop_time=RUNS['a'], master='jacobi')
    assert spec['plant.theta_y'].tobytes() == jac['plant.theta_y'].tobytes()
    assert spec['estimator.theta'].tobytes() != jac['estimator.theta'].tobytes()
    # Jacobi rows are recorded after the connections are applied (as fmpy does)
    assert np.array_equal(jac['estimator.y_1A'], jac['sensor.y_1A'])
    # Spec rows hold what step k consumed: y(t_k), read before the sensor's step
    assert np.array_equal(spec['estimator.y_1A'], spec['sensor.y_1A'])


def test_case_b_package_climbs_onto_the_resonance_and_rings_down(tmp_path):
    """The whole case B package through the runner (3.88 s simulated, about 20 s wall): the
    drive schedule climbs the scanner onto its parametric resonance (SPEC §5.1: about 0.15 rad),
    the cut leaves the drive at 0 V and the free oscillation decays at the plant's damping."""
    path = ssp.write(ssp.SYSTEMS['b'](), out_dir=str(tmp_path))
    res, summary = runner.run(path, decimate=25)
    assert summary['steps'] == 1_940_000
    t, th, u = res['time'], res['plant.theta'], res['drive.u']
    t_cut = (1600.0 - 1258.0) / 95.0 + 0.2
    hold = (t > t_cut - 0.05) & (t < t_cut)
    amp = np.max(np.abs(th[hold]))
    assert 0.12 < amp < 0.2, amp
    after = t >= t_cut
    assert np.all(u[after] == 0.0) and np.all(res['drive.du'][after] == 0.0)
    late = t > t_cut + 0.07
    ratio = np.max(np.abs(th[late])) / amp
    # zeta 0.0066 at 624.6 Hz: e^(-zeta*wn*0.07) = 0.16; the sensing comb's bias stiffness and the
    # amplitude-dependent frequency keep it within a factor 2
    assert 0.08 < ratio < 0.32, ratio
    assert np.std(res['sensor.y_cap'][hold]) > 10 * 0.0435   # the motion is far above the noise


@pytest.mark.parametrize('case, ident', [('b', 'ThresholdEstimator'), ('c', 'ScannerEstimator')])
def test_estimator_completes_the_system(tmp_path, monkeypatch, case, ident):
    """With the case's estimator FMU in build/fmus (the case B and C issues add them), the package
    with the estimator component couples it as SPEC §2 does, and fmpy.ssp again gives the runner's
    results bit for bit. The estimator runs on its FMU's start values here: the plumbing is under
    test, not the identification."""
    if not (Path(FMU_DIR) / f'{ident}.fmu').exists():
        pytest.skip(f'{ident}.fmu is not in {FMU_DIR} (added by the case {case.upper()} issue)')
    system = ssp.SYSTEMS[case](estimator={})
    path = ssp.write(system, out_dir=str(tmp_path))
    stop = RUNS[case]
    res, _ = runner.run(path, stop_time=stop)
    assert np.all(np.isfinite(res['estimator.theta'])) and np.any(res['estimator.P_theta'] != res['estimator.P_theta'][0])
    monkeypatch.setattr(fmpy_ssp, 'set_value', ssp.fmpy_set_value)
    ps = read_ssv(path, resource=f'resources/case_{case}.ssv')
    ref = fmpy_ssp.simulate_ssp(path, stop_time=stop, step_size=system['step'], parameter_set=ps)
    jac, _ = runner.run(path, stop_time=stop, master='jacobi')
    assert set(jac) == set(ref.dtype.names)
    for name in ref.dtype.names:
        assert jac[name].tobytes() == np.ascontiguousarray(ref[name], dtype=np.float64).tobytes(), name
