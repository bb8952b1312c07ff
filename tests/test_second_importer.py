"""The two importers agree: fmpy replays the runs the Rust `fmi` crate recorded.

`cargo test --release -p fmi-import` (tests/fmi-import/tests/import.rs) imports every FMU of
$FMU_DIR with the rust-fmi crate, steps it N = 2000 times with h = 1e-6 s and writes
build/import/<Id>.csv (or $FMU_IMPORT_OUT/<Id>.csv):

    time,<Real inputs in model-description order>,<Real outputs in model-description order>

Row n holds the communication point t_n = n*h, the inputs set before fmi2DoStep(t_n, h) and the
outputs read after that step. Values are Rust `{:?}` floats, which round-trip exactly.

Here fmpy's FMU2Slave runs the same sequence (instantiate, setupExperiment(t0 = 0),
enter/exitInitializationMode, then per row setReal / doStep / getReal) and every output must
equal the CSV exactly. scripts/test.sh runs cargo before pytest; this module skips only if the
CSV folder does not exist.

FMI 3.0: the Rust test also imports every FMU of $FMU_DIR/fmi3 and writes fmi3/<Id>.csv (the
same layout; it asserts that the run equals the FMI 2.0 twin's). Here fmpy's FMU3Slave replays
it (enterInitializationMode(startTime = 0), then per row setFloat64 / doStep / getFloat64), and
the file must be the FMI 2.0 CSV byte for byte: two importers, two FMI versions, one set of bits.
"""

import math
import os
from ctypes import c_void_p
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave, fmi3OK
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2OK,
    free,
)

ROOT = Path(__file__).resolve().parent.parent
CSV_DIR = Path(os.environ.get("FMU_IMPORT_OUT", ROOT / "build" / "import"))
FMU_DIR = Path(os.environ.get("FMU_DIR", ROOT / "build" / "fmus"))
CSV3_DIR = CSV_DIR / "fmi3"
FMU3_DIR = FMU_DIR / "fmi3"

# the same constants as tests/fmi-import/tests/import.rs
N = 2000
H = 1e-6
A = 1e-3


def step_size(md):
    """H, or for a sampled FMU (a parameter Ts) the multiple of Ts nearest to it (as the Rust test)."""
    ts = next((float(v.start) for v in md.modelVariables if v.name == 'Ts' and v.causality == 'parameter'), None)
    return H if ts is None else ts * max(1.0, round(H / ts))


def input_signal(i, t):
    """Input number i (model-description order) at time t, as the Rust test computes it."""
    f = 1000.0 * (i + 1)
    return A * math.sin(2.0 * math.pi * f * t)


def _params(folder=CSV_DIR):
    if not folder.is_dir():
        return [pytest.param(None, id="no-csv-folder")]
    csvs = sorted(folder.glob("*.csv"))
    return [pytest.param(p, id=p.stem) for p in csvs] or [pytest.param("empty", id="empty-csv-folder")]


def bits(values):
    """Exact comparison key: float.hex distinguishes every bit pattern, -0.0 from 0.0 included."""
    return [float(v).hex() for v in values]


def read_csv(path):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [[float(x) for x in line.split(",")] for line in lines[1:] if line]
    for k, row in enumerate(rows):
        assert len(row) == len(header), f"{path.name}: row {k + 1} has {len(row)} fields, header {len(header)}"
    return header, rows


class Messages:
    """fmi2CallbackFunctions whose logger keeps (status, category, message)."""

    def __init__(self):
        self.items = []

        def logger(env, instance_name, status, category, message):
            self.items.append((status, (category or b"").decode(), (message or b"").decode()))

        self._logger = fmi2CallbackLoggerTYPE(logger)  # keep a reference for the FMU's lifetime
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks.componentEnvironment = c_void_p(None)

    def problems(self):
        return [m for m in self.items if m[0] != fmi2OK]


@pytest.mark.parametrize("csv_path", _params())
def test_fmpy_reproduces_rust_fmi_run(csv_path, tmp_path):
    if csv_path is None:
        pytest.skip(
            f"CSV folder {CSV_DIR} does not exist: run `cargo test --release -p fmi-import` first "
            "(scripts/test.sh does, before pytest)"
        )
    assert csv_path != "empty", f"{CSV_DIR} exists but holds no CSV: the Rust importer test wrote nothing"

    model_id = csv_path.stem
    fmu = FMU_DIR / f"{model_id}.fmu"
    assert fmu.is_file(), f"{csv_path.name} has no FMU {fmu}"
    header, rows = read_csv(csv_path)
    assert len(rows) == N, f"{csv_path.name}: {len(rows)} rows, expected {N}"

    md = read_model_description(str(fmu))
    real_in = [v for v in md.modelVariables if v.type == "Real" and v.causality == "input"]
    real_out = [v for v in md.modelVariables if v.type == "Real" and v.causality == "output"]
    # both importers read the model description the same way
    assert header == ["time"] + [v.name for v in real_in] + [v.name for v in real_out], (
        f"{csv_path.name}: header differs from fmpy's reading of the model description"
    )
    n_in = len(real_in)
    h = step_size(md)
    vr_in = [v.valueReference for v in real_in]
    vr_out = [v.valueReference for v in real_out]

    # the recorded inputs are the specified signal at t_n = n*h, bit for bit
    for n, row in enumerate(rows):
        t = n * h
        assert row[0] == t, f"{csv_path.name}: row {n} time {row[0]!r}, expected {t!r}"
        expected = [input_signal(i, t) for i in range(n_in)]
        assert bits(row[1 : 1 + n_in]) == bits(expected), (
            f"{csv_path.name}: inputs of row {n} differ from A*sin(2*pi*f_i*t): {row[1 : 1 + n_in]} vs {expected}"
        )

    msgs = Messages()
    unzipdir = extract(str(fmu), unzipdir=str(tmp_path / "fmu"))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=f"{model_id}-fmpy",
    )
    slave.instantiate(callbacks=msgs.callbacks, loggingOn=False)
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        mismatches = []
        for n, row in enumerate(rows):
            t = row[0]
            if n_in:
                slave.setReal(vr_in, row[1 : 1 + n_in])
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            y = slave.getReal(vr_out)
            for j, (a, b) in enumerate(zip(y, row[1 + n_in :])):
                if a.hex() != b.hex() and len(mismatches) < 10:  # bit for bit (also the sign of 0)
                    mismatches.append(f"step {n} (t = {t!r}) {real_out[j].name}: fmpy {a!r}, rust-fmi {b!r}")
        if mismatches and fmu.stat().st_mtime > csv_path.stat().st_mtime:
            mismatches.append(
                f"NOTE {fmu.name} is newer than {csv_path.name}: the FMU was rebuilt after the Rust run; "
                "rerun `cargo test --release -p fmi-import`"
            )
        assert not mismatches, f"{model_id}: fmpy and rust-fmi disagree:\n" + "\n".join(mismatches)
        slave.terminate()
    finally:
        slave.freeInstance()
    assert not msgs.problems(), f"{model_id}: the FMU logged problems under fmpy: {msgs.problems()}"


@pytest.mark.parametrize("csv_path", _params(CSV3_DIR))
def test_fmpy_reproduces_rust_fmi_run_of_the_fmi3_fmu(csv_path, tmp_path):
    if csv_path is None:
        pytest.skip(f"CSV folder {CSV3_DIR} does not exist: run `cargo test --release -p fmi-import` first")
    assert csv_path != "empty", f"{CSV3_DIR} exists but holds no CSV: the Rust importer test wrote nothing"

    model_id = csv_path.stem
    fmu = FMU3_DIR / f"{model_id}.fmu"
    assert fmu.is_file(), f"{csv_path} has no FMU {fmu}"
    twin = CSV_DIR / csv_path.name
    assert twin.is_file(), f"{csv_path} has no FMI 2.0 CSV {twin}"
    # the FMI 3.0 run of the Rust importer is the FMI 2.0 one, byte for byte (inputs, outputs, header)
    assert csv_path.read_bytes() == twin.read_bytes(), f"{model_id}: the FMI 3.0 and FMI 2.0 runs differ"

    header, rows = read_csv(csv_path)
    assert len(rows) == N, f"{csv_path.name}: {len(rows)} rows, expected {N}"
    md = read_model_description(str(fmu))
    assert md.fmiVersion == "3.0"
    f_in = [v for v in md.modelVariables if v.type == "Float64" and v.causality == "input"]
    # the scalar outputs: the array outputs 3.0 adds have no column (tests/test_fmi3.py checks them)
    f_out = [v for v in md.modelVariables if v.type == "Float64" and v.causality == "output" and not v.dimensions]
    assert header == ["time"] + [v.name for v in f_in] + [v.name for v in f_out]
    n_in = len(f_in)
    h = step_size(md)
    vr_in = [v.valueReference for v in f_in]
    vr_out = [v.valueReference for v in f_out]

    problems = []

    def log(env, status, category, message):
        if status != fmi3OK:
            problems.append((status, (category or b"").decode(), (message or b"").decode()))

    unzipdir = extract(str(fmu), unzipdir=str(tmp_path / "fmu"))
    slave = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"{model_id}-fmpy3")
    slave.instantiate(loggingOn=False, logMessage=log)
    try:
        slave.enterInitializationMode(startTime=0.0)
        slave.exitInitializationMode()
        mismatches = []
        for n, row in enumerate(rows):
            t = row[0]
            if n_in:
                slave.setFloat64(vr_in, row[1 : 1 + n_in])
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            y = slave.getFloat64(vr_out)
            for j, (a, b) in enumerate(zip(y, row[1 + n_in :])):
                if a.hex() != b.hex() and len(mismatches) < 10:
                    mismatches.append(f"step {n} (t = {t!r}) {f_out[j].name}: fmpy {a!r}, rust-fmi {b!r}")
        assert not mismatches, f"{model_id} (FMI 3.0): fmpy and rust-fmi disagree:\n" + "\n".join(mismatches)
        slave.terminate()
    finally:
        slave.freeInstance()
    assert not problems, f"{model_id}: the FMI 3.0 FMU logged problems under fmpy: {problems}"
