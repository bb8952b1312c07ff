"""Fixtures for the FMU tests.

- `fmu_dir`: the FMU folder (env FMU_DIR, default /work/main/build/fmus);
- `fmu_paths`: every *.fmu in it (the session fails if there is none);
- `fmu_path`: parametrizes a test over every FMU (ids = model identifiers);
  `sampled_fmu_path`: over the sampled FMUs (a parameter named `Ts`), skipped with a reason
  when there is none;
- `fmu` / `sampled_fmu` / `all_fmus`: `fmi2_ctypes.FMU` objects (`fmi3_ctypes.FMU` for the FMI 3.0
  FMUs in FMU_DIR/fmi3, ids `fmi3-<Id>`, in modules that declare `FMI_VERSIONS = (2, 3)`), each
  extracted once per session into a temporary folder and its shared object loaded with ctypes;
- `extract_fmu(path)`: a fresh extraction (its own copy of the shared object);
- `instances`: a factory `instances(fmu, name=..., **kw)` of `fmi2_ctypes.Instance`s (each with
  its own recording logger) that frees what the test left alive;
- `fuzz_scale`: 1 for the CI-size fuzz runs, 30 with `pytest --long` (the long run).
"""
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(__file__))
import fmi2_ctypes as F  # noqa: E402
import fmi3_ctypes as F3  # noqa: E402

FMU_DIR = F.default_fmu_dir()
FMU_PATHS = F.discover(FMU_DIR)
FMU3_PATHS = F3.discover(FMU_DIR)
_SAMPLED = [p for p in FMU_PATHS if F.sample_time(F.model_description(p)) is not None]
_SAMPLED3 = [p for p in FMU3_PATHS if F.sample_time(F.model_description(p)) is not None]


def is_fmi3(p) -> bool:
    return p is not None and Path(p).parent.name == "fmi3"


def _id(p):
    if p is None:
        return "none"
    return f"fmi3-{Path(p).stem}" if is_fmi3(p) else Path(p).stem


def pytest_addoption(parser):
    parser.addoption("--long", action="store_true", default=False,
                     help="the long fuzz runs: 30x the CI-size forged states and call sequences")


@pytest.fixture(scope="session")
def fuzz_scale(request) -> int:
    return 30 if request.config.getoption("--long") else 1


def pytest_generate_tests(metafunc):
    """`fmu_path` / `sampled_fmu_path` over the FMI 2.0 FMUs, and over the FMI 3.0 ones (FMU_DIR/fmi3)
    too in a module that declares `FMI_VERSIONS = (2, 3)` (the conformance suite)."""
    v3 = 3 in getattr(metafunc.module, "FMI_VERSIONS", (2,))
    if "fmu_path" in metafunc.fixturenames:
        params = (FMU_PATHS + (FMU3_PATHS if v3 else [])) or [pytest.param(None, id="no-fmus")]
        metafunc.parametrize("fmu_path", params, ids=_id, scope="session")
    if "sampled_fmu_path" in metafunc.fixturenames:
        params = (_SAMPLED + (_SAMPLED3 if v3 else [])) or [pytest.param(None, id="no-sampled-fmu", marks=pytest.mark.skip(
            reason=f"no sampled FMU (one with a parameter named Ts) in {FMU_DIR} yet"))]
        metafunc.parametrize("sampled_fmu_path", params, ids=_id, scope="session")


@pytest.fixture(scope="session")
def fmu_dir() -> Path:
    return FMU_DIR


@pytest.fixture(scope="session")
def fmu_paths(fmu_dir) -> list:
    if not FMU_PATHS:
        pytest.fail(f"no FMUs (*.fmu) in {fmu_dir}: run scripts/setup.sh first or set FMU_DIR")
    return FMU_PATHS


@pytest.fixture(scope="session")
def _fmu_cache(tmp_path_factory):
    cache = {}

    def get(path):
        if path not in cache:
            cls = F3.FMU if is_fmi3(path) else F.FMU
            cache[path] = cls(path, tmp_path_factory.mktemp(_id(path)))
        return cache[path]
    return get


@pytest.fixture(scope="session")
def fmu(fmu_path, fmu_paths, _fmu_cache) -> F.FMU:
    if fmu_path is None:
        pytest.fail(f"no FMUs in {FMU_DIR}")
    return _fmu_cache(fmu_path)


@pytest.fixture(scope="session")
def sampled_fmu(sampled_fmu_path, _fmu_cache) -> F.FMU:
    return _fmu_cache(sampled_fmu_path)


@pytest.fixture(scope="session")
def all_fmus(fmu_paths, _fmu_cache) -> list:
    """Every FMI 2.0 FMU, then every FMI 3.0 one."""
    return [_fmu_cache(p) for p in fmu_paths + FMU3_PATHS]


@pytest.fixture
def extract_fmu(tmp_path):
    """extract_fmu(path) -> folder with a fresh extraction of the FMU."""
    n = [0]

    def do(path):
        n[0] += 1
        return F.extract(path, tmp_path / f"x{n[0]}")
    return do


@pytest.fixture
def instances():
    """instances(fmu, name="...", **kw) -> a new Instance; the ones left alive are freed."""
    made = []

    def new(fmu, name="test", **kw):
        inst = fmu.instantiate(name, **kw)
        made.append(inst)
        return inst
    yield new
    for inst in made:
        inst.free()


@pytest.fixture(scope="session")
def case_a_identified():
    """`case_a_identified(T)` -> (parameters, report) of case A's identification at temperature T
    (memscosim.case_a.ident.identify, ~35 s), run once per session and temperature and shared by
    the case A test modules (it also writes build/results/case_a_params_<T>.json). On the stage
    with the ideal drive (case_a.cosim.IDEAL_DRIVE: the world the estimator's model describes);
    tests/test_case_a_amplifier.py runs the pipeline's default, the PZT drive amplifier."""
    from memscosim.case_a.cosim import IDEAL_DRIVE
    from memscosim.case_a.ident import identify
    cache = {}

    def get(T):
        if T not in cache:
            cache[T] = identify(T, plant=IDEAL_DRIVE)
        return cache[T]
    return get


def pytest_collection_modifyitems(config, items):
    """Groups for `pytest -n 2 --dist loadgroup` (scripts/test.sh): the case A modules share the
    session's identification (`case_a_identified`), so they run in one worker; the conformance
    suite (test_fmu_common, test_fmu_states) and the state fuzz are split by FMU (each worker extracts the FMUs it tests); every other module stays whole
    in one worker, so its module-scoped experiment fixtures run once."""
    for item in items:
        mod = Path(str(item.fspath)).stem
        if mod.startswith("test_case_a_"):
            group = "case_a"
        elif mod in ("test_fmu_common", "test_fmu_states", "test_fuzz_states") and hasattr(item, "callspec"):
            ids = [str(v) for v in item.callspec.params.values()]
            group = f"{mod}:{_id(ids[0]) if ids else ''}"
        else:
            group = mod
        item.add_marker(pytest.mark.xdist_group(group))
