"""Tests of the shared FMI layer (fmu-export), run on every FMU in FMU_DIR in both versions: the
FMI 2.0 FMUs (FMU_DIR/*.fmu, through tests/fmi2_ctypes.py) and the FMI 3.0 ones (FMU_DIR/fmi3/*.fmu,
through tests/fmi3_ctypes.py, the same wrapper interface over the 3.0 functions; ids `fmi3-<Id>`).
Here: packaging, exports, the call sequence, value references, values, stepping, instantiation,
logging and the call fuzzer; threads, FMU states, reset and loading are in tests/test_fmu_states.py;
the helpers both share in tests/conformance.py.
The assertions are written once in 2.0 terms; fmi3_ctypes.Logger.find reads their needles in 3.0
terms (fmi2DoStep → fmi3DoStep, fmi2SetReal → fmi3SetFloat64, GUID → instantiationToken, ...).
The few tests of a 2.0-only function (fmi2SetupExperiment, the status functions, the printf-style
logger, the SPEC's catalogue checker) skip on 3.0 with the reason; those of a 3.0-only rule are
branched.

Everything is derived from each FMU's modelDescription.xml: value references, causalities, start
values and bounds. Valid values are generic: Real inputs between 0 and 1e-4, a per-instance
`seed` (Integer parameter) and, where a `noise_sigma` parameter exists, a small noise so that the
seed matters (see fmi2_ctypes.FMU.parameter_settings / input_block).

Most tests call the shared object directly through ctypes (tests/fmi2_ctypes.py) with a Python
logger that records every message, so they can check both the returned status and what the
layer told the importer.
"""
import json
import ctypes
import os
import subprocess
import sys
from ctypes import byref, c_char_p, c_double, c_int, c_uint
from pathlib import Path

import numpy as np
import pytest

import fmi2_ctypes as F
import fmi3_ctypes as F3
from conformance import (ACCESS, INF, INT_MAX, INT_MIN, NAN, expect, only_fmi2, out_vrs, raw_args, ready,
                         still_works, value_for)
from fmi2_ctypes import DISCARD, ERROR, OK

FMI_VERSIONS = (2, 3)  # conftest: `fmu` runs over the FMI 2.0 and the FMI 3.0 FMUs


# ---- packaging, fmpy -----------------------------------------------------------------------------
def test_validate_fmu(fmu):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(fmu.path)) == []


def _venv_python():
    root = Path(os.environ.get("PROJECT_ROOT", Path(__file__).resolve().parents[1]))
    p = root / ".venv" / "bin" / "python"
    return str(p) if p.exists() else sys.executable


def _check_catalogue():
    """The SPEC's interface checker: ../shared/tools beside the repository (CI lays shared/
    beside the clone), or $SHARED_DIR/tools."""
    root = Path(__file__).resolve().parents[1]
    for base in (os.environ.get("SHARED_DIR"), root.parent / "shared", Path("/work/shared")):
        if base and (Path(base) / "tools" / "check_catalogue.py").exists():
            return str(Path(base) / "tools" / "check_catalogue.py")
    pytest.fail("check_catalogue.py not found: expected ../shared/tools/ beside the repository or $SHARED_DIR")


def _catalogue_ids():
    """The FMUs of SPEC §3's catalogue: the keys of the checker's CAT table (read with ast; the
    tool runs when imported)."""
    import ast
    tree = ast.parse(Path(_check_catalogue()).read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "CAT" for t in node.targets):
            return {k.value for k in node.value.keys}
    pytest.fail("check_catalogue.py has no CAT table")


def test_every_catalogue_fmu_is_built(fmu_paths, fmu_dir):
    built = {Path(p).stem for p in fmu_paths}
    missing = sorted(_catalogue_ids() - built)
    assert not missing, f"SPEC catalogue FMUs missing from {fmu_dir}: {missing}"


def test_check_catalogue(fmu, fmu_dir):
    only_fmi2(fmu, "the SPEC's checker reads the 2.0 FMUs; tests/test_fmi3_descriptions.py holds each 3.0 "
              "description to its 2.0 one")
    if fmu.identifier not in _catalogue_ids():
        pytest.skip(f"{fmu.identifier} is not in SPEC §3's catalogue (a component of our own, e.g. the "
                    "drive source of the SSP packages): its interface is its model description")
    r = subprocess.run([_venv_python(), _check_catalogue(), "--root", str(fmu_dir),
                        fmu.identifier], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"check_catalogue exit {r.returncode}\n{r.stdout}\n{r.stderr}"


def test_simulate_fmu_outputs_finite(fmu):
    import fmpy
    h = 1e-5
    if fmu.Ts:  # a sampled FMU refuses steps that are not multiples of Ts: the nearest multiple
        h = fmu.Ts * max(1, round(h / fmu.Ts))
    res = fmpy.simulate_fmu(str(fmu.path), stop_time=1e-3, step_size=h, output_interval=h)
    assert len(res) >= round(1e-3 / h)
    assert res["time"][-1] == pytest.approx(1e-3, abs=h)
    names = [n for n in res.dtype.names if n != "time"]
    wanted = {v.name for t in ("Real", "Integer", "Boolean") for v in fmu.outputs[t]}
    assert wanted <= set(names)
    for n in names:
        col = np.asarray(res[n], dtype=np.float64)
        assert np.all(np.isfinite(col)), f"output {n} is not finite: {col}"


# ---- exports -------------------------------------------------------------------------------------
def test_all_symbols_exported(fmu):
    """All 34 functions of FMI 2.0 (and, in the 3.0 FMU, all 75 of 3.0: one shared object has both)."""
    raw = ctypes.CDLL(str(fmu.so_path))
    missing = []
    for name in F.ALL_FUNCTIONS + (F3.ALL_FUNCTIONS if fmu.version == 3 else ()):
        try:
            getattr(raw, name)
        except AttributeError:
            missing.append(name)
    assert not missing, f"{fmu.so_path.name} does not export {missing}"
    if fmu.version == 3:
        assert fmu.lib.fmi3GetVersion() == b"3.0"
        return
    assert fmu.lib.fmi2GetVersion() == b"2.0"
    assert fmu.lib.fmi2GetTypesPlatform() == b"default"


# ---- call sequence -------------------------------------------------------------------------------
CALL_ORDER_CASES = ["doStep_before_init", "setupExperiment_after_init", "exitInitializationMode_twice",
                    "enterInitializationMode_twice", "doStep_after_terminate", "getReal_before_init"]


@pytest.mark.parametrize("case", CALL_ORDER_CASES)
def test_wrong_call_order(fmu, instances, case):
    if case == "doStep_before_init":
        inst = instances(fmu)
        assert inst.setup(0.0) == OK
        expect(inst, inst.do_step(0.0, fmu.h), "fmi2DoStep", "Instantiated")
        F.initialize(inst, fmu)
    elif case == "getReal_before_init":
        inst = instances(fmu)
        s, _ = inst.get_real(out_vrs(fmu)[:1] or [0])
        expect(inst, s, "fmi2GetReal", "Instantiated")
        F.initialize(inst, fmu)
    elif case == "setupExperiment_after_init":
        only_fmi2(fmu, "3.0 has no fmi3SetupExperiment (fmi3EnterInitializationMode takes the experiment)")
        inst = ready(instances, fmu)
        expect(inst, inst.setup(0.0), "fmi2SetupExperiment", "StepComplete")
    elif case == "exitInitializationMode_twice":
        inst = ready(instances, fmu)
        expect(inst, inst.exit(), "fmi2ExitInitializationMode", "StepComplete")
    elif case == "enterInitializationMode_twice":
        inst = instances(fmu)
        assert inst.setup(0.0) == OK and inst.enter() == OK
        expect(inst, inst.enter(), "fmi2EnterInitializationMode", "InitializationMode")
        assert inst.exit() == OK, inst.logger.dump()
    elif case == "doStep_after_terminate":
        inst = ready(instances, fmu)
        assert inst.terminate() == OK
        expect(inst, inst.do_step(0.0, fmu.h), "fmi2DoStep", "Terminated")
        assert inst.reset() == OK
        F.initialize(inst, fmu)
    still_works(inst, fmu)


# ---- value references and pointers ---------------------------------------------------------------


@pytest.mark.parametrize("which", ["first_unknown", "max_u32"])
@pytest.mark.parametrize("access", ACCESS)
@pytest.mark.parametrize("direction", ["Get", "Set"])
def test_unknown_value_reference(fmu, instances, direction, access, which):
    inst = ready(instances, fmu)
    vr = fmu.unknown_vr(access) if which == "first_unknown" else 2**32 - 1
    func = f"fmi2{direction}{access}"
    if direction == "Get":
        s, _ = inst.get(access, [vr])
    else:
        s = inst.set(access, [vr], [{"Real": 1e-4, "Integer": 1, "Boolean": 1, "String": "x"}[access]])
    msg = expect(inst, s, func, "value reference")
    assert F.mentions_value(msg, vr), msg
    still_works(inst, fmu)


def test_rejected_set_changes_nothing(fmu, instances):
    """A set refused for one element applies none of them (the layer validates first)."""
    if len(fmu.real_inputs) < 2:
        pytest.skip("needs two Real inputs")
    inst = ready(instances, fmu)
    a, b = fmu.real_inputs[:2]
    s, before = inst.get_real([a.vr, b.vr])
    assert s == OK
    expect(inst, inst.set_real([a.vr, fmu.unknown_vr("Real")], [before[0] + 1e-5, 0.0]), "fmi2SetReal")
    expect(inst, inst.set_real([a.vr, b.vr], [before[0] + 1e-5, NAN]), "fmi2SetReal", b.name)
    assert inst.get_real([a.vr, b.vr]) == (OK, before)
    still_works(inst, fmu)


GET_SET = [f"fmi2{d}{t}" for d in ("Get", "Set") for t in ACCESS]
_CTYPE = {2: {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p},
          3: {"Real": c_double, "Integer": ctypes.c_int32, "Boolean": ctypes.c_bool, "String": c_char_p}}


def raw_get_set(fmu, inst, func, vr, n, val):
    """fmi2{Get,Set}{type}(c, vr, n, val), or its 3.0 function with nValues = n."""
    if fmu.version == 2:
        return getattr(fmu.lib, func)(inst.c, vr, n, val)
    return getattr(fmu.lib, F3.translate(func))(inst.c, vr, n, val, n)


@pytest.mark.parametrize("null", ["vr", "value"])
@pytest.mark.parametrize("func", GET_SET)
def test_null_arrays_with_nvr_positive(fmu, instances, func, null):
    inst = ready(instances, fmu)
    t = func[7:]
    vrs = fmu.select(t)
    vr = None if null == "vr" else (c_uint * 1)(vrs[0].vr if vrs else 0)
    val = None if null == "value" else (_CTYPE[fmu.version][t] * 1)()
    msg = expect(inst, raw_get_set(fmu, inst, func, vr, 1, val), func, "NULL")
    assert ("vr" in msg) if null == "vr" else ("value" in msg), msg
    still_works(inst, fmu)


@pytest.mark.parametrize("func", GET_SET)
def test_zero_length_arrays_may_be_null(fmu, instances, func):
    inst = ready(instances, fmu)
    assert raw_get_set(fmu, inst, func, None, 0, None) == OK, inst.logger.dump()
    still_works(inst, fmu)


# ---- values --------------------------------------------------------------------------------------
@pytest.mark.parametrize("x", [NAN, INF, -INF], ids=["NaN", "+Inf", "-Inf"])
def test_nonfinite_real_inputs_refused(fmu, instances, x):
    if not fmu.real_inputs:
        pytest.skip(f"{fmu.identifier} has no Real inputs")
    inst = ready(instances, fmu)
    for v in fmu.real_inputs:
        s, before = inst.get_real([v.vr])
        assert s == OK
        expect(inst, inst.set_real([v.vr], [x]), "fmi2SetReal", v.name, value=x)
        assert inst.get_real([v.vr]) == (OK, before), f"{v.name} changed by a refused set"
    still_works(inst, fmu)


@pytest.mark.parametrize("x", [NAN, INF, -INF], ids=["NaN", "+Inf", "-Inf"])
def test_nonfinite_real_parameters_refused(fmu, instances, x):
    params = fmu.select("Real", causality="parameter")
    if not params:
        pytest.skip(f"{fmu.identifier} has no Real parameters")
    inst = instances(fmu)
    assert inst.setup(0.0) == OK and inst.enter() == OK
    for v in params:
        expect(inst, inst.set_real([v.vr], [x]), "fmi2SetReal", v.name, value=x)
    assert inst.exit() == OK, inst.logger.dump()
    for v in params:
        assert inst.get_real([v.vr]) == (OK, [v.start]), v.name
    still_works(inst, fmu)


@pytest.mark.parametrize("kind", ["below_min", "above_max"])
def test_out_of_range_integer_refused(fmu, instances, kind):
    cand = [v for v in fmu.select("Integer") if v.type == "Integer" and v.causality in ("parameter", "input")]
    if kind == "below_min":
        cand = [(v, v.min - 1) for v in cand if v.min is not None and v.min > INT_MIN]
    else:
        cand = [(v, v.max + 1) for v in cand if v.max is not None and v.max < INT_MAX]
    if not cand:
        pytest.skip(f"{fmu.identifier} has no settable Integer with a {kind[6:]} bound")
    inst = instances(fmu)
    assert inst.setup(0.0) == OK and inst.enter() == OK
    for v, bad in cand:
        expect(inst, inst.set("Integer", [v.vr], [bad]), "fmi2SetInteger", v.name, value=bad)
    assert inst.exit() == OK, inst.logger.dump()
    for v, _ in cand:
        assert inst.get("Integer", [v.vr]) == (OK, [v.start]), v.name
    still_works(inst, fmu)


@pytest.mark.parametrize("kind", ["below_min", "above_max"])
def test_out_of_range_real_refused(fmu, instances, kind):
    cand = [v for v in fmu.select("Real") if v.causality in ("parameter", "input")]
    if kind == "below_min":
        cand = [(v, v.min - 1.0 - abs(v.min)) for v in cand if v.min is not None]
    else:
        cand = [(v, v.max + 1.0 + abs(v.max)) for v in cand if v.max is not None]
    if not cand:
        pytest.skip(f"{fmu.identifier} has no settable Real with a {kind[6:]} bound")
    inst = instances(fmu)
    assert inst.setup(0.0) == OK and inst.enter() == OK
    for v, bad in cand:
        expect(inst, inst.set_real([v.vr], [bad]), "fmi2SetReal", v.name, value=bad)
    assert inst.exit() == OK, inst.logger.dump()
    still_works(inst, fmu)


def test_fixed_parameter_after_init_refused(fmu, instances):
    fixed = fmu.select(causality="parameter", variability="fixed")
    if not fixed:
        pytest.skip(f"{fmu.identifier} has no fixed parameters")
    inst = instances(fmu)
    assert inst.setup(0.0) == OK and inst.enter() == OK
    for v in fixed:  # allowed before exitInitializationMode
        assert inst.set(v.access, [v.vr], [value_for(v)]) == OK, (v.name, inst.logger.dump())
    assert inst.exit() == OK, inst.logger.dump()
    for v in fixed:
        s, before = inst.get(v.access, [v.vr])
        assert s == OK
        expect(inst, inst.set(v.access, [v.vr], [value_for(v)]), f"fmi2Set{v.access}", v.name, "fixed")
        assert inst.get(v.access, [v.vr]) == (OK, before)
    still_works(inst, fmu)


def test_tunable_parameter_settable_after_init(fmu, instances):
    tunable = fmu.select(causality="parameter", variability="tunable")
    if not tunable:
        pytest.skip(f"{fmu.identifier} has no tunable parameters")
    inst = ready(instances, fmu)
    for v in tunable:
        assert inst.set(v.access, [v.vr], [value_for(v)]) == OK, (v.name, inst.logger.dump())
    still_works(inst, fmu)


def test_set_output_refused(fmu, instances):
    outs = fmu.select(causality="output")
    assert outs, f"{fmu.identifier} has no outputs"
    inst = instances(fmu)
    for v in outs:  # before initialisation ...
        expect(inst, inst.set(v.access, [v.vr], [value_for(v)]), f"fmi2Set{v.access}", v.name, "output")
    F.initialize(inst, fmu)
    for v in outs:  # ... and after
        inst.logger.clear()
        expect(inst, inst.set(v.access, [v.vr], [value_for(v)]), f"fmi2Set{v.access}", v.name, "output")
    still_works(inst, fmu)


# ---- stepping ------------------------------------------------------------------------------------
@pytest.mark.parametrize("h", ["zero", "negative", "NaN", "+Inf"])
def test_invalid_step_size_refused(fmu, instances, h):
    inst = ready(instances, fmu)
    assert inst.do_step(0.0, fmu.h) == OK
    s, t = inst.time()
    hv = {"zero": 0.0, "negative": -fmu.h, "NaN": NAN, "+Inf": INF}[h]
    expect(inst, inst.do_step(t, hv), "fmi2DoStep", "communicationStepSize", value=hv)
    assert inst.time() == (OK, t), "a refused step moved the time"
    still_works(inst, fmu)


@pytest.mark.parametrize("case", ["ahead", "behind", "start", "NaN", "relative_1e-6"])
def test_communication_point_mismatch_refused(fmu, instances, case):
    inst = ready(instances, fmu)
    for k in range(3):
        assert inst.do_step(k * fmu.h, fmu.h) == OK
    s, t = inst.time()
    assert s == OK and t == 3 * fmu.h
    bad = {"ahead": t + fmu.h, "behind": t - fmu.h / 2, "start": 0.0, "NaN": NAN, "relative_1e-6": t * (1 + 1e-6)}[case]
    expect(inst, inst.do_step(bad, fmu.h), "fmi2DoStep", "currentCommunicationPoint", value=bad)
    assert inst.time() == (OK, t)
    still_works(inst, fmu)


@pytest.mark.parametrize("start", [1e4, 1e6])
def test_communication_point_one_step_off_refused_at_large_time(fmu, instances, start):
    inst = instances(fmu)
    F.initialize(inst, fmu, start=start)
    assert inst.time() == (OK, start)
    expect(inst, inst.do_step(start + fmu.h, fmu.h), "fmi2DoStep", "currentCommunicationPoint")
    assert inst.time() == (OK, start), "a refused step moved the time"
    still_works(inst, fmu)


def test_accumulated_communication_points_accepted(fmu, instances):
    """Importers that add h up (t += h) drift by rounding; the layer must accept that."""
    inst = ready(instances, fmu)
    t = 0.0
    for _ in range(3000):
        assert inst.do_step(t, fmu.h) == OK, inst.logger.dump()
        t += fmu.h
    assert inst.time()[1] == pytest.approx(3000 * fmu.h, rel=1e-12)


def test_step_not_multiple_of_Ts_refused(sampled_fmu, instances):
    fmu = sampled_fmu
    Ts = fmu.Ts
    inst = ready(instances, fmu)
    for bad in (1.5 * Ts, 0.5 * Ts, Ts * (1 + 1e-6), 2.5 * Ts):
        s, t = inst.time()
        expect(inst, inst.do_step(t, bad), "fmi2DoStep", value=bad)
        assert inst.time() == (OK, t)
    for good in (Ts, 3 * Ts, Ts):
        s, t = inst.time()
        assert inst.do_step(t, good) == OK, inst.logger.dump()
    still_works(inst, fmu)


# ---- instantiation, handles, logging -------------------------------------------------------------
@pytest.mark.parametrize("guid", ["{00000000-0000-0000-0000-000000000000}", "", None, "truncated"],
                         ids=["zeros", "empty", "NULL", "truncated"])
def test_instantiate_wrong_guid(fmu, instances, guid):
    if guid == "truncated":
        guid = fmu.guid[:-2] + "}"
    inst = instances(fmu, guid=guid)
    assert inst.c is None, "fmi2Instantiate accepted a wrong GUID"
    recs = inst.logger.find("fmi2Instantiate", "GUID", status=ERROR)
    assert recs, inst.logger.dump()
    if guid:
        assert guid in recs[-1].message


def test_instantiate_model_exchange_refused(fmu, instances):
    inst = instances(fmu, fmu_type=F.MODEL_EXCHANGE)
    assert inst.c is None, "the FMU accepted a model-exchange instance"
    if fmu.version == 3:
        assert inst.logger.find("fmi3InstantiateModelExchange", "co-simulation only", status=ERROR), inst.logger.dump()
        return
    recs = inst.logger.find("fmi2Instantiate", "fmuType", status=ERROR)
    assert recs and F.mentions_value(recs[-1].message, 0), inst.logger.dump()


@pytest.mark.parametrize("name", [None, ""], ids=["NULL", "empty"])
def test_instantiate_without_name_refused(fmu, instances, name):
    inst = instances(fmu, name=name)
    assert inst.c is None
    assert inst.logger.find("fmi2Instantiate", "instanceName", status=ERROR), inst.logger.dump()


def test_instantiate_without_callbacks_returns_null(fmu):
    """2.0: no fmi2CallbackFunctions, no instance. 3.0 allows a NULL logMessage: an instance that
    works and logs nothing."""
    inst = fmu.instantiate("nocb", callbacks=False)
    if fmu.version == 2:
        assert inst.c is None
        return
    try:
        assert inst.c is not None
        F.initialize(inst, fmu)
        assert inst.do_step(1.0, fmu.h) == ERROR  # an error with nobody to tell
        still_works(inst, fmu)
    finally:
        inst.free()


def test_null_component_every_function(fmu, instances):
    for name in (F.COMPONENT_FUNCTIONS if fmu.version == 2 else F3.INSTANCE_FUNCTIONS):
        r = getattr(fmu.lib, name)(None, *raw_args(fmu, name))
        if name in ("fmi2FreeInstance", "fmi3FreeInstance"):
            assert r is None
        else:
            assert r == ERROR, f"{name}(NULL, ...) returned {r}"
    still_works(ready(instances, fmu), fmu)


def test_unknown_log_category_refused(fmu, instances):
    inst = ready(instances, fmu)
    expect(inst, inst.set_debug_logging(1, ["noSuchCategory"]), "fmi2SetDebugLogging", "noSuchCategory")
    expect(inst, inst.set_debug_logging(1, ["logAll", "alsoUnknown"]), "fmi2SetDebugLogging", "alsoUnknown")
    expect(inst, inst.set_debug_logging(1, None, n=2), "fmi2SetDebugLogging", "NULL")
    declared = [c.name for c in fmu.md.logCategories]
    assert set(F.LOG_CATEGORIES) <= set(declared)
    for cat in declared:
        assert inst.set_debug_logging(1, [cat]) == OK, (cat, inst.logger.dump())
    assert inst.set_debug_logging(0, None) == OK
    still_works(inst, fmu)


def test_errors_logged_without_debug_logging(fmu, instances):
    """loggingOn=false silences the trace, not the errors."""
    inst = ready(instances, fmu, logging_on=False)
    expect(inst, inst.do_step(1.0, fmu.h), "fmi2DoStep")
    assert not [r for r in inst.logger.records if r.status == OK]


UNSUPPORTED = {2: ("fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
                    "fmi2CancelStep"),
               3: ("fmi3GetDirectionalDerivative", "fmi3GetAdjointDerivative", "fmi3GetOutputDerivatives",
                   "fmi3EnterEventMode", "fmi3EnterConfigurationMode", "fmi3GetClock", "fmi3SetClock",
                   "fmi3UpdateDiscreteStates", "fmi3GetNumberOfContinuousStates", "fmi3SetIntervalDecimal",
                   "fmi3EnterStepMode")}  # the getters of types these FMUs lack: tests/test_fmi3.py


def test_unsupported_functions_refused_with_message(fmu, instances):
    inst = ready(instances, fmu)
    for name in UNSUPPORTED[fmu.version]:
        expect(inst, getattr(fmu.lib, name)(inst.c, *raw_args(fmu, name)), name)
    still_works(inst, fmu)


def test_status_functions(fmu, instances):
    only_fmi2(fmu, "3.0 has no status functions (fmi3DoStep returns lastSuccessfulTime; time is a variable)")
    inst = ready(instances, fmu, logging_on=True)
    assert inst.do_step(0.0, fmu.h) == OK
    st, r, i, b, sp = c_int(7), c_double(-1), c_int(7), c_int(7), c_char_p()
    lib = fmu.lib
    assert lib.fmi2GetStatus(inst.c, F.DO_STEP_STATUS, byref(st)) == OK and st.value == OK
    assert lib.fmi2GetRealStatus(inst.c, F.LAST_SUCCESSFUL_TIME, byref(r)) == OK and r.value == fmu.h
    assert lib.fmi2GetBooleanStatus(inst.c, F.TERMINATED, byref(b)) == OK and b.value == 0
    # kinds that are not provided: fmi2Discard (standard, 4.2.3), with a message
    expect(inst, lib.fmi2GetStatus(inst.c, F.PENDING_STATUS, byref(st)), "fmi2GetStatus", code=DISCARD)
    expect(inst, lib.fmi2GetRealStatus(inst.c, F.DO_STEP_STATUS, byref(r)), "fmi2GetRealStatus", code=DISCARD)
    expect(inst, lib.fmi2GetIntegerStatus(inst.c, F.DO_STEP_STATUS, byref(i)), "fmi2GetIntegerStatus", code=DISCARD)
    expect(inst, lib.fmi2GetStringStatus(inst.c, F.PENDING_STATUS, byref(sp)), "fmi2GetStringStatus", code=DISCARD)
    expect(inst, lib.fmi2GetStatus(inst.c, F.DO_STEP_STATUS, None), "fmi2GetStatus", "NULL")
    still_works(inst, fmu)


PERCENT_NAME = "pct%s%n%d%x%%"


def test_percent_in_logged_text(fmu, instances):
    inst = instances(fmu, name=PERCENT_NAME, logging_on=True)
    assert inst, f"instantiate with name {PERCENT_NAME!r} failed\n{inst.logger.dump()}"
    cat = "%s%n%d%%"
    if fmu.version == 3:  # fmi3LogMessageCallback's message is text, not a format: verbatim
        msg = expect(inst, inst.set_debug_logging(1, [cat]), "fmi3SetDebugLogging", cat)
        assert "%%" not in msg.replace(cat, ""), msg
        F.initialize(inst, fmu)
        still_works(inst, fmu)
        return
    expect(inst, inst.set_debug_logging(1, [cat]), "fmi2SetDebugLogging", cat.replace("%", "%%"))
    expect(inst, inst.do_step(0.0, fmu.h), "fmi2DoStep")  # an error with this instance name
    assert inst.logger.records
    for r in inst.logger.records:
        # every '%' in the format argument is doubled: a printf-style logger prints it verbatim
        for text in (r.message, r.category):
            assert "%" not in text.replace("%%", ""), f"printf-unsafe text {text!r}"
        # instanceName is not a format argument: verbatim, or doubled as the layer does today
        assert r.instance in (PERCENT_NAME, PERCENT_NAME.replace("%", "%%")), r.instance
    F.initialize(inst, fmu)
    still_works(inst, fmu)


_FMPY_KEEP = []


def test_percent_through_printf_style_logger(fmu):
    """fmpy's native logger proxy formats the message with vsnprintf (like a C importer): with
    '%s%n%d' not escaped this would read missing arguments or write through %n. The layer's
    doubling makes the formatted text equal the original."""
    only_fmi2(fmu, "fmi3LogMessageCallback passes text, not a format (test_percent_in_logged_text)")
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE, printLogMessage)
    from fmpy.logging import addLoggerProxy
    got = []

    def log(env, name, status, category, message):
        got.append((status, message.decode(errors="replace")))
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(log)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    _FMPY_KEEP.append((cb, log))
    addLoggerProxy(byref(cb))  # the proxy has ONE global target: restore fmpy's below
    try:
        lib = fmu.lib
        c = lib.fmi2Instantiate(PERCENT_NAME.encode(), F.CO_SIMULATION, fmu.guid.encode(),
                                fmu.resource_uri.encode(), ctypes.cast(ctypes.pointer(cb), ctypes.POINTER(F.CallbackFunctions)), 0, 1)
        assert c
        cats = (c_char_p * 1)(b"%s%n%d%%")
        assert lib.fmi2SetDebugLogging(c, 1, 1, cats) == ERROR
        lib.fmi2FreeInstance(c)
    finally:
        restore = fmi2CallbackFunctions()
        restore.logger = fmi2CallbackLoggerTYPE(printLogMessage)
        _FMPY_KEEP.append(restore)
        addLoggerProxy(byref(restore))
    assert any('"%s%n%d%%"' in m for s, m in got if s == ERROR), got


# ---- randomized call sequences -------------------------------------------------------------------
FUZZ_CALLS = 100_000


def test_fuzz_random_call_sequences(fmu, instances, fuzz_scale, tmp_path):
    """tests/fuzz_calls.py in a child process (a crash or a hang fails this test, not the run):
    random calls with random arguments, serialized states valid, corrupt and forged among them."""
    calls = FUZZ_CALLS * fuzz_scale
    out = tmp_path / "calls.json"
    cmd = [sys.executable, str(Path(__file__).with_name("fuzz_calls.py")), "--fmu", str(fmu.path),
           "--seed", "20240611", "--calls", str(calls), "--out", str(out)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=600 * fuzz_scale)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{fmu.identifier}: the call fuzzer did not finish {calls} calls in {600 * fuzz_scale} s (a hang?)")
    assert p.returncode == 0, f"{fmu.identifier}: call fuzzer exited with {p.returncode}\n{p.stderr[-4000:]}"
    fz = json.loads(out.read_text())
    # the fuzz got deep into the state machine, not just bounced off the first check
    ok = fz["ok"]
    def n(name):  # the OK count of a 2.0 function or its 3.0 counterpart
        return ok.get(name if fmu.version == 2 else F3.translate(name), 0)
    assert n("fmi2DoStep") > 5000 * fuzz_scale, ok
    assert n("fmi2SetFMUstate") > 500 and n("fmi2DeSerializeFMUstate") > 500, ok
    assert n("fmi2ExitInitializationMode") > 500 and n("fmi2Reset") > 500, ok
    assert fz["forged"].get("tried", 0) > 300 * fuzz_scale, fz["forged"]
    print(f"\n{fmu.identifier}: {fz['calls']} calls in {fz['wall_s']:.1f} s, forged states {fz['forged']}, "
          f"longest fmi2DoStep {fz['longest_step_s'] * 1e3:.2f} ms")
    # the process and the FMU are fine afterwards
    still_works(ready(instances, fmu), fmu)
