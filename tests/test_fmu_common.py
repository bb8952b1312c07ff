"""Tests of the shared FMI 2.0 layer (fmu-estimator/src/fmi2), run on every FMU in FMU_DIR.

Everything is derived from each FMU's modelDescription.xml: value references, causalities, start
values and bounds. Valid values are generic: Real inputs between 0 and 1e-4, a per-instance
`seed` (Integer parameter) and, where a `noise_sigma` parameter exists, a small noise so that the
seed matters (see fmi2_ctypes.FMU.parameter_settings / input_block).

Most tests call the shared object directly through ctypes (tests/fmi2_ctypes.py) with a Python
logger that records every message, so they can check both the returned status and what the
layer told the importer.
"""
import collections
import ctypes
import math
import os
import random
import struct
import subprocess
import sys
import threading
from ctypes import byref, c_char, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

import numpy as np
import pytest

import fmi2_ctypes as F
from fmi2_ctypes import DISCARD, ERROR, FATAL, OK, bits

NAN, INF = float("nan"), float("inf")
INT_MIN, INT_MAX = -2**31, 2**31 - 1
CATEGORY_OF = {ERROR: "logStatusError", DISCARD: "logStatusWarning", FATAL: "logStatusFatal"}


# ---- helpers ------------------------------------------------------------------------------------
def ready(instances, fmu, variant=0, name="test", **kw):
    """A new instance, initialised (setup, parameters of `variant`, inputs, exit init)."""
    inst = instances(fmu, name=name, **kw)
    F.initialize(inst, fmu, variant)
    return inst


def expect(inst, status, func, *needles, code=ERROR, value=None):
    """`status` is `code` and a message of that status names `func` (and every needle, and
    `value` in some number notation); returns the message."""
    assert status == code, (f"{func} returned {status}, expected {code} ({F.STATUS_NAMES[code]})\n"
                            f"{inst.logger.dump()}")
    recs = inst.logger.find(func, *needles, status=code)
    if value is not None:
        recs = [r for r in recs if F.mentions_value(r.message, value)]
    assert recs, (f"no {F.STATUS_NAMES[code]} message naming {func}, {needles}"
                  f"{'' if value is None else f' and the value {value!r}'}; log:\n{inst.logger.dump()}")
    assert recs[-1].category == CATEGORY_OF[code], recs[-1]
    return recs[-1].message


def out_vrs(fmu):
    return [v.vr for v in fmu.outputs["Real"]]


def still_works(inst, fmu):
    """The instance accepts a valid step at its current time and gives finite outputs."""
    s, t = inst.time()
    assert s == OK, inst.logger.dump()
    assert inst.do_step(t, fmu.h) == OK, f"a valid step was refused\n{inst.logger.dump()}"
    s, y = inst.get_real(out_vrs(fmu))
    assert s == OK and all(math.isfinite(x) for x in y), (s, y, inst.logger.dump())
    s, t2 = inst.time()
    assert s == OK and t2 == pytest.approx(t + fmu.h, rel=1e-12, abs=1e-300)


def value_for(var):
    """A valid value of a variable's type (its start value, else a neutral one)."""
    if var.start is not None:
        return var.start
    return {"Real": 0.0, "Integer": 0, "Boolean": 0, "String": ""}[var.access]


def safe_args(lib_name):
    """Memory-safe arguments (after the component) for every function taking a component."""
    vr = (c_uint * 1)(0)
    return {
        "fmi2SetDebugLogging": lambda: (1, 1, (c_char_p * 1)(b"logAll")),
        "fmi2FreeInstance": lambda: (),
        "fmi2SetupExperiment": lambda: (0, 0.0, 0.0, 0, 0.0),
        "fmi2EnterInitializationMode": lambda: (),
        "fmi2ExitInitializationMode": lambda: (),
        "fmi2Terminate": lambda: (),
        "fmi2Reset": lambda: (),
        "fmi2GetReal": lambda: (vr, 1, (c_double * 1)()),
        "fmi2GetInteger": lambda: (vr, 1, (c_int * 1)()),
        "fmi2GetBoolean": lambda: (vr, 1, (c_int * 1)()),
        "fmi2GetString": lambda: (vr, 1, (c_char_p * 1)()),
        "fmi2SetReal": lambda: (vr, 1, (c_double * 1)(0.0)),
        "fmi2SetInteger": lambda: (vr, 1, (c_int * 1)(0)),
        "fmi2SetBoolean": lambda: (vr, 1, (c_int * 1)(0)),
        "fmi2SetString": lambda: (vr, 1, (c_char_p * 1)(b"")),
        "fmi2GetFMUstate": lambda: (byref(c_void_p()),),
        "fmi2SetFMUstate": lambda: (None,),
        "fmi2FreeFMUstate": lambda: (byref(c_void_p()),),
        "fmi2SerializedFMUstateSize": lambda: (None, byref(c_size_t())),
        "fmi2SerializeFMUstate": lambda: (None, ctypes.create_string_buffer(16), 16),
        "fmi2DeSerializeFMUstate": lambda: (ctypes.create_string_buffer(16), 16, byref(c_void_p())),
        "fmi2GetDirectionalDerivative": lambda: (vr, 1, vr, 1, (c_double * 1)(1.0), (c_double * 1)()),
        "fmi2SetRealInputDerivatives": lambda: (vr, 1, (c_int * 1)(1), (c_double * 1)(0.0)),
        "fmi2GetRealOutputDerivatives": lambda: (vr, 1, (c_int * 1)(1), (c_double * 1)()),
        "fmi2DoStep": lambda: (0.0, 1e-5, 1),
        "fmi2CancelStep": lambda: (),
        "fmi2GetStatus": lambda: (0, byref(c_int())),
        "fmi2GetRealStatus": lambda: (2, byref(c_double())),
        "fmi2GetIntegerStatus": lambda: (0, byref(c_int())),
        "fmi2GetBooleanStatus": lambda: (3, byref(c_int())),
        "fmi2GetStringStatus": lambda: (0, byref(c_char_p())),
    }[lib_name]()


def fnv64(b: bytes) -> int:
    h = 0xcbf29ce484222325
    for x in b:
        h = ((h ^ x) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


HEADER = 36  # serialized state: magic 8, version 4, interface 8, payload length 8, checksum 8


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
def test_all_34_symbols_exported(fmu):
    raw = ctypes.CDLL(str(fmu.so_path))
    missing = []
    for name in F.ALL_FUNCTIONS:
        try:
            getattr(raw, name)
        except AttributeError:
            missing.append(name)
    assert not missing, f"{fmu.so_path.name} does not export {missing}"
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
ACCESS = ["Real", "Integer", "Boolean", "String"]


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
_CTYPE = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p}


@pytest.mark.parametrize("null", ["vr", "value"])
@pytest.mark.parametrize("func", GET_SET)
def test_null_arrays_with_nvr_positive(fmu, instances, func, null):
    inst = ready(instances, fmu)
    t = func[7:]
    vrs = fmu.select(t)
    vr = None if null == "vr" else (c_uint * 1)(vrs[0].vr if vrs else 0)
    val = None if null == "value" else (_CTYPE[t] * 1)()
    msg = expect(inst, getattr(fmu.lib, func)(inst.c, vr, 1, val), func, "NULL")
    assert ("vr" in msg) if null == "vr" else ("value" in msg), msg
    still_works(inst, fmu)


@pytest.mark.parametrize("func", GET_SET)
def test_zero_length_arrays_may_be_null(fmu, instances, func):
    inst = ready(instances, fmu)
    assert getattr(fmu.lib, func)(inst.c, None, 0, None) == OK, inst.logger.dump()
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
    assert inst.c is None, "fmi2Instantiate accepted fmuType fmi2ModelExchange"
    recs = inst.logger.find("fmi2Instantiate", "fmuType", status=ERROR)
    assert recs and F.mentions_value(recs[-1].message, 0), inst.logger.dump()


@pytest.mark.parametrize("name", [None, ""], ids=["NULL", "empty"])
def test_instantiate_without_name_refused(fmu, instances, name):
    inst = instances(fmu, name=name)
    assert inst.c is None
    assert inst.logger.find("fmi2Instantiate", "instanceName", status=ERROR), inst.logger.dump()


def test_instantiate_without_callbacks_returns_null(fmu):
    inst = fmu.instantiate("nocb", callbacks=False)
    assert inst.c is None


def test_null_component_every_function(fmu, instances):
    for name in F.COMPONENT_FUNCTIONS:
        r = getattr(fmu.lib, name)(None, *safe_args(name))
        if name == "fmi2FreeInstance":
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


def test_unsupported_functions_refused_with_message(fmu, instances):
    inst = ready(instances, fmu)
    for name in ("fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
                 "fmi2GetRealOutputDerivatives", "fmi2CancelStep"):
        expect(inst, getattr(fmu.lib, name)(inst.c, *safe_args(name)[0:]), name)
    still_works(inst, fmu)


def test_status_functions(fmu, instances):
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
class _CountingLogger(F.Logger):
    def __init__(self):
        super().__init__(keep=50)
        self.statuses = collections.Counter()
        self.categories = collections.Counter()

    def _log(self, env, instance, status, category, message):
        try:
            self.statuses[int(status)] += 1
            self.categories[category] += 1
            self.count += 1
            if len(self.records) < 50 or int(status) == FATAL:
                self.records.append(F.LogRecord(int(status), F._dec(category), F._dec(message), F._dec(instance)))
        except BaseException:
            pass


class _Slot:
    __slots__ = ("c", "fatal", "states", "t", "phase")

    def __init__(self, c):
        self.c, self.fatal, self.states, self.t, self.phase = c, False, [], 0.0, "inst"


class Fuzzer:
    """Random FMI calls with memory-safe arguments on a few instances of one FMU.

    Memory safety: only live handles or NULL are passed as components; FMU states are NULL or
    live states of the same instance; arrays are never shorter than the lengths passed; strings
    are valid or NULL. Everything else (value references, values, times, step sizes, call order,
    serialized bytes) is random. After fmi2Fatal only fmi2FreeInstance is called on an instance."""

    WEIGHTS = {"fmi2DoStep": 8, "fmi2SetReal": 5, "fmi2GetReal": 4, "fmi2Instantiate": 1, "fmi2FreeInstance": 1,
               "fmi2EnterInitializationMode": 3, "fmi2ExitInitializationMode": 3, "fmi2GetFMUstate": 3,
               "fmi2SetFMUstate": 3, "fmi2FreeFMUstate": 2, "fmi2SerializeFMUstate": 2,
               "fmi2DeSerializeFMUstate": 4, "fmi2SetupExperiment": 2}

    def __init__(self, fmu, seed, n_slots=4):
        self.fmu, self.lib, self.rng = fmu, fmu.lib, random.Random(seed)
        self.logger = _CountingLogger()
        self.cb = F.make_callbacks(self.logger)
        self.slots = [None] * n_slots
        self.pool = []  # (valid serialized bytes, time)
        self.state_t = {}
        self.calls = 0
        self.status = collections.Counter()
        self.ok = collections.Counter()
        self.names = list(F.ALL_FUNCTIONS)
        self.weights = [self.WEIGHTS.get(n, 1) for n in self.names]
        self.vr = (c_uint * 8)()
        self.bufs = {"Real": (c_double * 8)(), "Integer": (c_int * 8)(), "Boolean": (c_int * 8)(), "String": (c_char_p * 8)()}
        self.vars = {t: {v.vr: v for v in fmu.select(t)} for t in ACCESS}
        self.h = fmu.h

    # -- plumbing
    def call(self, slot, name, *args):
        self.calls += 1
        r = getattr(self.lib, name)(*args)
        if name in ("fmi2Instantiate", "fmi2FreeInstance", "fmi2GetTypesPlatform", "fmi2GetVersion"):
            return r
        assert r in F.VALID_STATUSES, f"{name} returned {r}, not an fmi2Status"
        self.status[r] += 1
        if r == OK:
            self.ok[name] += 1
        if r == FATAL and slot is not None:
            slot.fatal = True
        return r

    def live(self):
        return [s for s in self.slots if s is not None]

    def some_state(self, slot):
        return self.rng.choice(slot.states) if slot.states else None

    def rvr(self, t):
        known = self.vars[t]
        if known and self.rng.random() < 0.85:
            return self.rng.choice(list(known))
        base = self.fmu.unknown_vr(t)
        return self.rng.choice([base, base + 3, 2**32 - 1, 2**31, self.rng.randrange(0, 200)])

    def real_value(self, var):
        r = self.rng.random()
        if var is None or var.causality in ("output", "local"):
            return self.rng.choice([0.0, 1e-4, -1.0, NAN, INF, -INF, 1e300, -1e-300])
        bad = [NAN, INF, -INF]
        if var.min is not None:
            bad.append(var.min - 1.0 - abs(var.min))
        if var.max is not None:
            bad.append(var.max + 1.0 + abs(var.max))
        if var.causality == "parameter":
            start = var.start if var.start is not None else 0.0
            if r < 0.45:
                return start
            if r < 0.7:
                return start * (1 + 1e-3 * self.rng.uniform(-1, 1)) if start else 1e-4 * self.rng.random()
            return self.rng.choice(bad)
        if r < 0.6:
            return 1e-4 * self.rng.uniform(-1, 1)
        if r < 0.75:
            return self.rng.choice(bad)
        if r < 0.85:
            return 1e-2 * self.rng.uniform(-1, 1)
        return var.start if var.start is not None else 0.0

    def int_value(self, var):
        if var is None or var.causality in ("output", "local"):
            return self.rng.choice([0, 1, -1, INT_MAX, INT_MIN])
        start = var.start if var.start is not None else 0
        r = self.rng.random()
        if r < 0.5:
            return start
        if r < 0.75:
            x = start + self.rng.choice([-1, 1])
            lo = var.min if var.min is not None else INT_MIN
            hi = var.max if var.max is not None else INT_MAX
            return min(max(x, lo), hi)
        bad = [x for x in ((var.min - 1) if var.min is not None and var.min > INT_MIN else None,
                           (var.max + 1) if var.max is not None and var.max < INT_MAX else None) if x is not None]
        return self.rng.choice(bad) if bad else start

    def arrays(self, t, setting):
        n = self.rng.randrange(0, 9)
        vrs = [self.rvr(t) for _ in range(n)]
        for i, v in enumerate(vrs):
            self.vr[i] = v
        buf = self.bufs[t]
        if setting:
            for i, v in enumerate(vrs):
                var = self.vars[t].get(v)
                if t == "Real":
                    buf[i] = self.real_value(var)
                elif t == "Integer":
                    buf[i] = self.int_value(var)
                elif t == "Boolean":
                    buf[i] = self.rng.choice([0, 1, 1, -1, 2, INT_MAX, INT_MIN])
                else:
                    buf[i] = self.rng.choice([b"", b"abc", b"%s%n%d", None, b"x" * 100])
        vr = None if self.rng.random() < 0.04 else self.vr
        val = None if self.rng.random() < 0.04 else buf
        return vr, n, val

    # -- instance lifetime
    def instantiate(self):
        rng = self.rng
        if None not in self.slots:
            self.free_slot(rng.choice(self.live()))
        i = self.slots.index(None)
        name = rng.choice([b"fz", b"fz%s%n%d", "\u00e9t\u00e9".encode(), b"x" * 300])
        guid, typ, res, cbs = self.fmu.guid.encode(), F.CO_SIMULATION, self.fmu.resource_uri.encode(), byref(self.cb)
        r = rng.random()
        expect = "ok"
        if r < 0.1:
            res, expect = rng.choice([None, b""]), "maybe"
        elif r < 0.3:
            expect = "null"
            k = rng.randrange(5)
            if k == 0:
                guid = rng.choice([b"{00000000-0000-0000-0000-000000000000}", None, b"", guid[:-1]])
            elif k == 1:
                typ = rng.choice([F.MODEL_EXCHANGE, 2, -1])
            elif k == 2:
                name = rng.choice([None, b"", b"\xff\xfe"])
            elif k == 3:
                res = rng.choice([b"http://example.com/r", b"file:///bad%zz", b"relative/path"])
            else:
                cbs = None
        c = self.call(None, "fmi2Instantiate", name, typ, guid, res, cbs, rng.randrange(2), rng.randrange(2))
        if expect == "ok":
            assert c, f"valid fmi2Instantiate returned NULL\n{self.logger.dump()}"
        elif expect == "null":
            assert c is None, f"invalid fmi2Instantiate ({name}, {typ}, {guid}, {res}, {cbs}) returned a handle"
        if c:
            self.slots[i] = _Slot(c)

    def free_slot(self, slot):
        if not slot.fatal:
            for p in list(slot.states):
                ptr = c_void_p(p)
                if self.call(slot, "fmi2FreeFMUstate", slot.c, byref(ptr)) == OK:
                    assert ptr.value is None
                    slot.states.remove(p)
                if slot.fatal:
                    break
        self.call(slot, "fmi2FreeInstance", slot.c)  # a fatal instance's states are leaked, never touched
        self.slots[self.slots.index(slot)] = None

    # -- one random call
    def step(self):
        rng = self.rng
        name = rng.choices(self.names, self.weights)[0]
        if name == "fmi2Instantiate":
            return self.instantiate()
        if name in ("fmi2GetTypesPlatform", "fmi2GetVersion"):
            r = self.call(None, name)
            assert r in (b"default", b"2.0")
            return
        if rng.random() < 0.03:  # a NULL component: an error (a no-op for fmi2FreeInstance)
            r = self.call(None, name, None, *safe_args(name))
            assert r == (None if name == "fmi2FreeInstance" else ERROR), (name, r)
            return
        live = self.live()
        if not live:
            return self.instantiate()
        slot = rng.choice(live)
        if slot.fatal:
            return self.free_slot(slot)
        if rng.random() < 0.3:  # now and then the call the tracked state machine expects next
            name = {"inst": "fmi2EnterInitializationMode", "init": "fmi2ExitInitializationMode",
                    "step": "fmi2DoStep", "term": "fmi2Reset"}[slot.phase]
        getattr(self, "do_" + name[4:])(slot)

    def do_FreeInstance(self, slot):
        self.free_slot(slot)

    def do_SetDebugLogging(self, slot):
        rng = self.rng
        n = rng.randrange(0, 4)
        cats = [rng.choice([b"logAll", b"logStatusError", b"logStatusWarning", b"logStatusFatal", b"bogus", None, b"%s%n"])
                for _ in range(n)]
        arr = None if (n and rng.random() < 0.15) else (c_char_p * max(1, n))(*cats)
        self.call(slot, "fmi2SetDebugLogging", slot.c, rng.randrange(2), n, arr)

    def do_SetupExperiment(self, slot):
        rng = self.rng
        start = rng.choice([0.0, 0.0, 0.0, 1.0, -1.0, 1e-3, NAN, INF, 1e6])
        stop = rng.choice([start + 1.0, start - 1.0, NAN, INF, start])
        if self.call(slot, "fmi2SetupExperiment", slot.c, rng.randrange(2), rng.choice([1e-6, 0.0, NAN, -1.0]),
                     start, rng.randrange(2), stop) == OK:
            slot.t = start

    def do_EnterInitializationMode(self, slot):
        if self.call(slot, "fmi2EnterInitializationMode", slot.c) == OK:
            slot.phase = "init"

    def do_ExitInitializationMode(self, slot):
        if self.call(slot, "fmi2ExitInitializationMode", slot.c) == OK:
            slot.phase = "step"

    def do_Terminate(self, slot):
        if self.call(slot, "fmi2Terminate", slot.c) == OK:
            slot.phase = "term"

    def do_Reset(self, slot):
        if self.call(slot, "fmi2Reset", slot.c) == OK:
            slot.t, slot.phase = 0.0, "inst"

    def _get(self, slot, t):
        vr, n, val = self.arrays(t, False)
        r = self.call(slot, f"fmi2Get{t}", slot.c, vr, n, val)
        if r == OK and t == "String" and val is not None:
            for i in range(n):  # valid until the next call: read them now
                assert isinstance(val[i], bytes)

    def _set(self, slot, t):
        vr, n, val = self.arrays(t, True)
        self.call(slot, f"fmi2Set{t}", slot.c, vr, n, val)

    def do_GetReal(self, slot): self._get(slot, "Real")
    def do_GetInteger(self, slot): self._get(slot, "Integer")
    def do_GetBoolean(self, slot): self._get(slot, "Boolean")
    def do_GetString(self, slot): self._get(slot, "String")
    def do_SetReal(self, slot): self._set(slot, "Real")
    def do_SetInteger(self, slot): self._set(slot, "Integer")
    def do_SetBoolean(self, slot): self._set(slot, "Boolean")
    def do_SetString(self, slot): self._set(slot, "String")

    def do_GetFMUstate(self, slot):
        rng = self.rng
        if len(slot.states) >= 8:
            return self.do_FreeFMUstate(slot)
        if rng.random() < 0.04:
            assert self.call(slot, "fmi2GetFMUstate", slot.c, None) == ERROR
            return
        old = self.some_state(slot) if rng.random() < 0.3 else None
        p = c_void_p(old)
        if self.call(slot, "fmi2GetFMUstate", slot.c, byref(p)) == OK:
            assert p.value is not None and (old is None or p.value == old)
            if old is None:
                slot.states.append(p.value)
            self.state_t[p.value] = (slot.t, slot.phase)

    def do_SetFMUstate(self, slot):
        if not slot.states:
            return self.do_GetFMUstate(slot)
        p = None if self.rng.random() < 0.05 else self.some_state(slot)
        r = self.call(slot, "fmi2SetFMUstate", slot.c, p)
        if p is None:
            assert r == ERROR
        elif r == OK:
            slot.t, slot.phase = self.state_t.get(p, (slot.t, "step"))

    def do_FreeFMUstate(self, slot):
        r = self.rng.random()
        if r < 0.04:
            assert self.call(slot, "fmi2FreeFMUstate", slot.c, None) == ERROR
        elif r < 0.12 or not slot.states:
            p = c_void_p()
            assert self.call(slot, "fmi2FreeFMUstate", slot.c, byref(p)) == OK
        else:
            old = self.some_state(slot)
            p = c_void_p(old)
            if self.call(slot, "fmi2FreeFMUstate", slot.c, byref(p)) == OK:
                assert p.value is None
                slot.states.remove(old)

    def do_SerializedFMUstateSize(self, slot):
        p = None if (self.rng.random() < 0.05 or not slot.states) else self.some_state(slot)
        n = c_size_t()
        r = self.call(slot, "fmi2SerializedFMUstateSize", slot.c, p, None if self.rng.random() < 0.05 else byref(n))
        if p is None:
            assert r == ERROR

    def do_SerializeFMUstate(self, slot):
        rng = self.rng
        if not slot.states:
            return self.do_GetFMUstate(slot)
        p = None if rng.random() < 0.05 else self.some_state(slot)
        n = c_size_t()
        size = 64
        if p is not None and self.call(slot, "fmi2SerializedFMUstateSize", slot.c, p, byref(n)) == OK:
            size = n.value
        if slot.fatal:
            return
        L = rng.choice([size, size, size, size + 7, max(0, size - 1), 0, 1])
        buf = ctypes.create_string_buffer(max(1, L))
        use_buf = None if rng.random() < 0.04 else buf
        r = self.call(slot, "fmi2SerializeFMUstate", slot.c, p, use_buf, L)
        if p is None or use_buf is None or (L < size and p is not None and n.value == size):
            assert r in (ERROR, FATAL), (r, L, size)
        if r == OK and p is not None:
            data = buf.raw[:size]
            assert data[:8] == b"MEMSFMUS"
            entry = (data, self.state_t.get(p, (0.0, "step")))
            if len(self.pool) < 32:
                self.pool.append(entry)
            else:
                self.pool[rng.randrange(32)] = entry

    def do_DeSerializeFMUstate(self, slot):
        rng = self.rng
        if not self.pool:
            return self.do_SerializeFMUstate(slot)
        data, info = rng.choice(self.pool)  # info: (time, phase) of the state
        k = rng.random()
        valid = False
        if k < 0.4:
            valid = True
        elif k < 0.55:
            data = data[: rng.randrange(0, len(data))]
        elif k < 0.75:
            b = bytearray(data)
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
            data = bytes(b)
        elif k < 0.8:
            data = data + bytes([rng.randrange(256)])
        elif k < 0.88:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 600)))
        elif k < 0.93:
            data = data[:HEADER]
        else:
            data = None
        buf = None if data is None else (c_char * max(1, len(data))).from_buffer_copy(data or b"\0")
        size = 0 if data is None else len(data)
        target = rng.random()
        if target < 0.04:
            r = self.call(slot, "fmi2DeSerializeFMUstate", slot.c, buf, size, None)
            assert r == ERROR
            return
        old = self.some_state(slot) if (target < 0.3 and len(slot.states) < 8) else None
        if old is None and len(slot.states) >= 8:
            return self.do_FreeFMUstate(slot)
        p = c_void_p(old)
        r = self.call(slot, "fmi2DeSerializeFMUstate", slot.c, buf, size, byref(p))
        if valid:
            assert r == OK, f"valid serialized state refused ({r})\n{self.logger.dump(5)}"
        else:
            assert r == ERROR, f"corrupt serialized state accepted ({r}, {len(data or b'')} bytes)"
            assert p.value == old
        if r == OK:
            assert p.value is not None and (old is None or p.value == old)
            if old is None:
                slot.states.append(p.value)
            self.state_t[p.value] = info

    def do_GetDirectionalDerivative(self, slot):
        rng = self.rng
        nu, nk = rng.randrange(0, 4), rng.randrange(0, 4)
        u = (c_uint * 4)(*[self.rvr("Real") for _ in range(4)])
        k = (c_uint * 4)(*[self.rvr("Real") for _ in range(4)])
        dk, du = (c_double * 4)(1, 2, 3, 4), (c_double * 4)()
        pick = lambda a: None if rng.random() < 0.05 else a
        self.call(slot, "fmi2GetDirectionalDerivative", slot.c, pick(u), nu, pick(k), nk, pick(dk), pick(du))

    def _derivatives(self, slot, name):
        rng = self.rng
        n = rng.randrange(0, 4)
        vr = (c_uint * 4)(*[self.rvr("Real") for _ in range(4)])
        order = (c_int * 4)(*[rng.choice([0, 1, 2, -1]) for _ in range(4)])
        val = (c_double * 4)(*[rng.choice([0.0, NAN, 1.0]) for _ in range(4)])
        pick = lambda a: None if rng.random() < 0.05 else a
        self.call(slot, name, slot.c, pick(vr), n, pick(order), pick(val))

    def do_SetRealInputDerivatives(self, slot): self._derivatives(slot, "fmi2SetRealInputDerivatives")
    def do_GetRealOutputDerivatives(self, slot): self._derivatives(slot, "fmi2GetRealOutputDerivatives")

    def do_DoStep(self, slot):
        rng = self.rng
        r = rng.random()
        if r < 0.75:
            t = slot.t
        elif r < 0.8:
            t = slot.t * (1 + 1e-13)
        else:
            t = rng.choice([slot.t + self.h, slot.t - self.h, NAN, INF, -1.0, 0.0, 1e9])
        r = rng.random()
        if r < 0.7:
            h = self.h * rng.randrange(1, 4)
        elif r < 0.8:
            h = self.h * rng.uniform(0.1, 10)
        else:
            h = rng.choice([0.0, -self.h, NAN, INF, -INF, 5e-324, 1e-300])
        if self.call(slot, "fmi2DoStep", slot.c, t, h, rng.randrange(2)) == OK:
            slot.t = t + h

    def do_CancelStep(self, slot):
        self.call(slot, "fmi2CancelStep", slot.c)

    def _status(self, slot, name, ctype):
        v = ctype()
        kind = self.rng.choice([0, 1, 2, 3, -1, 99])
        r = self.call(slot, name, slot.c, kind, None if self.rng.random() < 0.08 else byref(v))
        if r == OK and name == "fmi2GetRealStatus" and kind == F.LAST_SUCCESSFUL_TIME:
            slot.t = v.value

    def do_GetStatus(self, slot): self._status(slot, "fmi2GetStatus", c_int)
    def do_GetRealStatus(self, slot): self._status(slot, "fmi2GetRealStatus", c_double)
    def do_GetIntegerStatus(self, slot): self._status(slot, "fmi2GetIntegerStatus", c_int)
    def do_GetBooleanStatus(self, slot): self._status(slot, "fmi2GetBooleanStatus", c_int)
    def do_GetStringStatus(self, slot): self._status(slot, "fmi2GetStringStatus", c_char_p)

    def run(self, n_calls):
        while self.calls < n_calls:
            self.step()
        for slot in self.live():
            self.free_slot(slot)


FUZZ_CALLS = 100_000


def test_fuzz_random_call_sequences(fmu, instances):
    fz = Fuzzer(fmu, seed=20240611)
    fz.run(FUZZ_CALLS)
    assert fz.calls >= FUZZ_CALLS
    assert set(fz.status) <= F.VALID_STATUSES
    assert set(fz.logger.statuses) <= F.VALID_STATUSES, fz.logger.statuses
    assert set(fz.logger.categories) <= {c.encode() for c in F.LOG_CATEGORIES}, fz.logger.categories
    # the fuzz got deep into the state machine, not just bounced off the first check
    assert fz.ok["fmi2DoStep"] > 5000, fz.ok
    assert fz.ok["fmi2SetFMUstate"] > 500 and fz.ok["fmi2DeSerializeFMUstate"] > 500, fz.ok
    assert fz.ok["fmi2ExitInitializationMode"] > 500 and fz.ok["fmi2Reset"] > 500, fz.ok
    assert fz.status[FATAL] == 0, f"fmi2Fatal returned {fz.status[FATAL]} times\n{fz.logger.dump()}"
    # the process and the FMU are fine afterwards
    still_works(ready(instances, fmu), fmu)


# ---- threads -------------------------------------------------------------------------------------
N_INSTANCES, N_THREADS, N_STEPS = 64, 4, 2000


def _run_group(fmu, variants, runners, results, barrier=None, chunk=20):
    insts = [fmu.instantiate(f"thread{v}") for v in variants]
    try:
        for inst, v in zip(insts, variants):
            F.initialize(inst, fmu, v)
        if barrier is not None:
            barrier.wait(timeout=60)
        parts = {v: [] for v in variants}
        for k0 in range(0, N_STEPS, chunk):  # interleave the instances of a thread
            for inst, v in zip(insts, variants):
                parts[v].append(runners[v].run(inst, k0, min(N_STEPS, k0 + chunk)))
        for v in variants:
            results[v] = np.concatenate(parts[v])
    finally:
        for inst in insts:
            inst.free()


def test_threads_give_the_sequential_results(fmu):
    runners = {v: F.Runner(fmu, v, N_STEPS) for v in range(N_INSTANCES)}
    threaded, errors = {}, []
    barrier = threading.Barrier(N_THREADS)

    def worker(vs):
        try:
            _run_group(fmu, vs, runners, threaded, barrier)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)
            barrier.abort()
    groups = [list(range(i, N_INSTANCES, N_THREADS)) for i in range(N_THREADS)]
    threads = [threading.Thread(target=worker, args=(g,)) for g in groups]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors, errors[0]
    assert not any(t.is_alive() for t in threads)
    sequential = {}
    for v in range(N_INSTANCES):
        _run_group(fmu, [v], runners, sequential, chunk=N_STEPS)
    for v in range(N_INSTANCES):
        assert threaded[v].shape == (N_STEPS, fmu.n_out)
        assert bits(threaded[v]) == bits(sequential[v]), f"instance {v}: threaded run differs from sequential"
    # the instances really differ (inputs and seeds), so a mix-up between them would show
    assert len({bits(sequential[v]) for v in range(N_INSTANCES)}) == N_INSTANCES


# ---- FMU states ----------------------------------------------------------------------------------
def test_fmu_state_get_set_bit_exact(fmu, instances):
    r = F.Runner(fmu, 11, 1000)
    full = r.run(ready(instances, fmu, 11), 0, 1000)
    b = ready(instances, fmu, 11)
    assert bits(r.run(b, 0, 400)) == bits(full[:400])
    s, st = b.get_state()
    assert s == OK and st
    detour = r.run(b, 400, 700)
    assert bits(detour) == bits(full[400:700])
    assert b.set_state(st) == OK, b.logger.dump()
    assert b.time() == (OK, 400 * fmu.h)
    rest = r.run(b, 400, 1000)
    assert bits(rest) == bits(full[400:1000]), "the run after fmi2SetFMUstate differs from the uninterrupted run"
    assert b.set_state(st) == OK  # a state can be set again
    assert bits(r.run(b, 400, 500)) == bits(full[400:500])
    s, p = b.free_state(st)
    assert s == OK and p is None


def test_fmu_state_serialize_into_fresh_instance(fmu, instances):
    r = F.Runner(fmu, 12, 1000)
    full = r.run(ready(instances, fmu, 12), 0, 1000)
    a = ready(instances, fmu, 12)
    r.run(a, 0, 400)
    s, st = a.get_state()
    assert s == OK
    s, data = a.serialize(st)
    assert s == OK and data[:8] == b"MEMSFMUS"
    assert a.serialize(st) == (OK, data), "serialization is not deterministic"
    assert a.free_state(st) == (OK, None)
    a.free()
    fresh = ready(instances, fmu, 12)
    s, st2 = fresh.deserialize(data)
    assert s == OK and st2, fresh.logger.dump()
    assert fresh.set_state(st2) == OK, fresh.logger.dump()
    assert fresh.time() == (OK, 400 * fmu.h)
    assert bits(r.run(fresh, 400, 1000)) == bits(full[400:]), "the run after deserialization differs"
    assert fresh.serialize(st2) == (OK, data), "deserialize -> serialize is not the identity"
    assert fresh.free_state(st2) == (OK, None)


def _serialized(instances, fmu, steps=50, variant=13):
    a = ready(instances, fmu, variant)
    F.Runner(fmu, variant, steps).run(a, 0, steps)
    s, st = a.get_state()
    assert s == OK
    s, data = a.serialize(st)
    assert s == OK
    a.free_state(st)
    return data


def _mutate(data, kind):
    b = bytearray(data)
    if kind == "wrong_magic":
        b[0] ^= 0xFF
    elif kind == "wrong_version":
        v = struct.unpack_from("<I", b, 8)[0]
        struct.pack_into("<I", b, 8, v + 1)
    elif kind == "truncated_by_one":
        del b[-1]
    elif kind == "payload_byte_flipped":
        b[HEADER + (len(b) - HEADER) // 2] ^= 0x01
    elif kind == "empty":
        b = bytearray()
    return bytes(b)


@pytest.mark.parametrize("kind", ["wrong_magic", "wrong_version", "truncated_by_one", "payload_byte_flipped",
                                  "empty", "other_fmu"])
def test_corrupt_serialized_state_rejected(fmu, all_fmus, instances, kind):
    if kind == "other_fmu":
        others = [o for o in all_fmus if o.guid != fmu.guid]
        if not others:
            pytest.skip("needs a second FMU in FMU_DIR")
        bad = _serialized(instances, others[0])
    else:
        bad = _mutate(_serialized(instances, fmu), kind)
    inst = ready(instances, fmu, 13)
    s, p = inst.deserialize(bad)
    expect(inst, s, "fmi2DeSerializeFMUstate")
    assert p is None
    # into an existing state: refused, and the state is left as it was
    s, st = inst.get_state()
    assert s == OK
    inst.logger.clear()
    s, p = inst.deserialize(bad, st)
    expect(inst, s, "fmi2DeSerializeFMUstate")
    assert p == st
    assert inst.set_state(st) == OK
    assert inst.free_state(st) == (OK, None)
    still_works(inst, fmu)


def _with_state_word(data, word):
    payload = bytearray(data[HEADER:])
    core_len = struct.unpack_from("<Q", payload, 0)[0]
    if not (12 <= core_len < len(payload)) or struct.unpack_from("<I", payload, 8)[0] != 1 << 3:
        pytest.skip("serialized layout is not (u64 core length, u32 state word = StepComplete, ...)")
    struct.pack_into("<I", payload, 8, word)
    return data[:28] + struct.pack("<Q", fnv64(payload)) + bytes(payload)


@pytest.mark.parametrize("word", [0, 1 << 4, 1 << 9], ids=["zero", "undefined_bit", "Fatal"])
def test_serialized_state_with_invalid_state_word_rejected(fmu, instances, word):
    data = _serialized(instances, fmu)
    bad = _with_state_word(data, word)
    inst = ready(instances, fmu)
    s, p = inst.deserialize(bad)
    if s == OK:
        inst.free_state(p)  # never set it: the instance could not be freed any more
    expect(inst, s, "fmi2DeSerializeFMUstate")


# ---- reset ---------------------------------------------------------------------------------------
def _perturbed_parameters(fmu):
    """Real parameters moved by 1e-6 relative (within bounds; not Ts, which sets the step)."""
    out = []
    for v in fmu.select("Real", causality="parameter"):
        if v.name == "Ts" or not v.start or not math.isfinite(v.start):
            continue
        x = v.start * (1 + 1e-6)
        if (v.min is None or x >= v.min) and (v.max is None or x <= v.max):
            out.append((v, x))
    return out


@pytest.mark.parametrize("where", ["StepComplete", "Terminated", "InitializationMode"])
def test_reset_equals_fresh_instance(fmu, instances, where):
    r5, r2 = F.Runner(fmu, 5, 300), F.Runner(fmu, 2, 500)
    a = instances(fmu, "reset")
    assert a.setup(0.0) == OK and a.enter() == OK
    # parameters away from their start values: a reset must bring them back
    for var, val in fmu.parameter_settings(5) + _perturbed_parameters(fmu):
        assert a.set(var.access, [var.vr], [val]) == OK, a.logger.dump()
    if where != "InitializationMode":
        assert a.set_real([v.vr for v in fmu.real_inputs], list(fmu.input_block(5, 1)[0])) == OK
        assert a.exit() == OK, a.logger.dump()
        r5.run(a, 0, 300)
        if where == "Terminated":
            assert a.terminate() == OK
    assert a.reset() == OK, a.logger.dump()
    # right after instantiation: stepping is not allowed yet, setup with another start time is
    expect(a, a.do_step(0.0, fmu.h), "fmi2DoStep", "Instantiated")
    F.initialize(a, fmu, 2)
    b = ready(instances, fmu, 2)
    everything = {t: [v.vr for v in fmu.select(t)] for t in ACCESS}
    for t, vrs in everything.items():
        if vrs:
            assert a.get(t, vrs) == b.get(t, vrs), f"{t} values after reset differ from a fresh instance"
    assert a.time() == b.time() == (OK, 0.0)
    assert bits(r2.run(a, 0, 500)) == bits(r2.run(b, 0, 500)), "a run after reset differs from a fresh instance"


# ---- load / free through fmpy --------------------------------------------------------------------
N_LOADS = 2000


def _rss_kib():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def test_load_free_2000_times_through_fmpy(fmu, extract_fmu):
    from fmpy.fmi2 import FMU2Slave
    d = str(extract_fmu(fmu.path))  # its own copy of the .so: nothing else holds it open
    so = os.path.join(d, "binaries", "linux64", fmu.identifier + ".so")
    settings = fmu.parameter_settings(3)
    block = fmu.input_block(3, 5)
    in_vrs = [v.vr for v in fmu.real_inputs]
    outs = fmu.outputs
    h = fmu.h

    def once(i):
        s = FMU2Slave(guid=fmu.guid, unzipDirectory=d, modelIdentifier=fmu.identifier, instanceName=f"load{i}")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        for var, val in settings:
            getattr(s, "set" + var.access)([var.vr], [val])
        if in_vrs:
            s.setReal(in_vrs, list(block[0]))
        s.exitInitializationMode()
        for k in range(5):
            if in_vrs:
                s.setReal(in_vrs, list(block[k]))
            s.doStep(k * h, h)
        y = s.getReal([v.vr for v in outs["Real"]]) if outs["Real"] else []
        y += [float(x) for x in s.getInteger([v.vr for v in outs["Integer"]])] if outs["Integer"] else []
        y += [float(x) for x in s.getBoolean([v.vr for v in outs["Boolean"]])] if outs["Boolean"] else []
        s.terminate()
        s.freeInstance()  # fmi2FreeInstance, then dlclose
        return bits(np.array(y, dtype=np.float64))

    def mappings():
        with open("/proc/self/maps") as f:
            return sum(1 for line in f if so in line)

    first = once(0)
    for i in range(1, 100):
        once(i)
    maps0, rss0 = mappings(), _rss_kib()
    last = None
    for i in range(100, N_LOADS):
        last = once(i)
    assert last == first, "outputs of the last load differ from the first"
    assert mappings() <= maps0, "every load maps the library again"
    assert _rss_kib() - rss0 < 64 * 1024, f"RSS grew by {(_rss_kib() - rss0) / 1024:.0f} MiB over {N_LOADS - 100} loads"
