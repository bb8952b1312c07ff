"""The FMI 3.0 co-simulation API through ctypes: the counterpart of fmi2_ctypes, with the same
`FMU` / `Instance` / `Logger` interface, so that the conformance suite (tests/test_fmu_common.py)
runs unchanged on both versions of every FMU.

- `SIGNATURES`: restype and argtypes of all 75 FMI 3.0 functions, taken from fmpy's own FMI 3.0
  binding (fmpy.fmi3.FMU3Slave's annotated methods: an independent reading of the standard's
  headers, not ours);
- `Instance`: an fmi3Instance with the 2.0 wrapper's methods. Where 3.0 differs the wrapper maps:
  `setup(start, stop, tolerance)` keeps the values for `enter()` (fmi3EnterInitializationMode takes
  them; 3.0 has no fmi3SetupExperiment); `get`/`set` take the 2.0 type names (Real → Float64,
  Integer → Int32) and pass nValues = nValueReferences; `time()` reads the independent variable
  `time` (value reference 0) with fmi3GetFloat64; `do_step` passes the out arguments of fmi3DoStep;
- `Logger`: an fmi3LogMessageCallback (no instance name: records have instance None). Its `find`
  reads the needles of the suite in 3.0 terms (`translate`: fmi2DoStep → fmi3DoStep, fmi2SetReal
  → fmi3SetFloat64, GUID → instantiationToken, StepComplete → StepMode, ...), so one assertion
  serves both versions;
- `FMU`: an extracted 3.0 FMU (binaries/x86_64-linux/), its scalar variables typed with the 2.0
  names (its array outputs apart, in `arrays`: tests/test_fmi3.py tests them);
  the `Runner` and `initialize` of fmi2_ctypes drive it through `Instance.step_ops`.
"""
from __future__ import annotations

import ctypes
import inspect
import types
import typing
from ctypes import byref, c_bool, c_char_p, c_uint8, c_double, c_int32, c_size_t, c_uint32, c_void_p
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

import fmi2_ctypes as F2
from fmi2_ctypes import OK, LogRecord, Runner, bits, initialize, mentions_value  # noqa: F401 (re-exported)

MODEL_EXCHANGE, CO_SIMULATION = F2.MODEL_EXCHANGE, F2.CO_SIMULATION
PLATFORM = "x86_64-linux"
TIME_VR = 0


def _signatures():
    from fmpy.fmi3 import FMU3Slave
    out = {}
    for name, fn in inspect.getmembers(FMU3Slave):
        if not name.startswith("fmi3"):
            continue
        sig = inspect.signature(fn)
        argtypes = []
        for p in list(sig.parameters.values())[1:]:  # self
            a = p.annotation
            argtypes.append(typing.get_args(a)[0] if isinstance(a, types.UnionType) else a)
        r = sig.return_annotation
        out[name] = ({bytes: c_char_p, int: ctypes.c_int}.get(r, r), argtypes)
    return out


SIGNATURES = _signatures()
ALL_FUNCTIONS = tuple(sorted(SIGNATURES))
assert len(ALL_FUNCTIONS) == 75, len(ALL_FUNCTIONS)
#: the functions whose first argument is an fmi3Instance
INSTANCE_FUNCTIONS = tuple(f for f in ALL_FUNCTIONS if SIGNATURES[f][1][:1] == [c_void_p]
                           and not f.startswith("fmi3Instantiate"))


def neutral_args(name):
    """Arguments after the instance for a raw call of `name`: a neutral value of each C type of
    its signature (NULL pointers and callbacks, zeros, false)."""
    out = []
    for t in SIGNATURES[name][1][1:]:
        if hasattr(t, "_argtypes_"):
            out.append(t())  # a NULL function pointer
            continue
        pointer = t in (c_void_p, c_char_p) or not isinstance(getattr(t, "_type_", ""), str)
        out.append(None if pointer else 0.0 if t in (c_double, ctypes.c_float) else False if t is c_bool else 0)
    return out


def load_library(so_path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(so_path))
    for name, (restype, argtypes) in SIGNATURES.items():
        f = getattr(lib, name)
        f.restype = restype
        f.argtypes = argtypes
    return lib


# ---- the suite's needles in 3.0 terms ----------------------------------------------------------
_RENAMES = [("fmi2Instantiate", "fmi3InstantiateCoSimulation"),
            ("fmi2SetupExperiment", "fmi3EnterInitializationMode"),
            ("DeSerializeFMUstate", "DeserializeFMUState"), ("FMUstate", "FMUState"),
            ("GetReal", "GetFloat64"), ("SetReal", "SetFloat64"),
            ("GetInteger", "GetInt32"), ("SetInteger", "SetInt32"),
            ("fmi2", "fmi3"), ("GUID", "instantiationToken"), ("StepComplete", "StepMode")]


def translate(needle: str) -> str:
    for a, b in _RENAMES:
        needle = needle.replace(a, b)
    return needle


LOGGER = SIGNATURES["fmi3InstantiateCoSimulation"][1][10]  # fmi3LogMessageCallback


class Logger(F2.Logger):
    """An fmi3LogMessageCallback that records (status, category, message, None)."""

    def __init__(self, keep: Optional[int] = None):
        super().__init__(keep)
        self.callback = LOGGER(lambda env, status, cat, msg: self._log(env, None, status, cat, msg))

    def find(self, *needles: str, status: Optional[int] = None):
        return super().find(*(translate(n) for n in needles), status=status)


# ---- one instance -------------------------------------------------------------------------------
_KEEPALIVE: list = []
_ARRAY_TYPES = {"Real": c_double, "Integer": c_int32, "Boolean": c_bool, "String": c_char_p}
_NAMES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


class Instance(F2.Instance):
    """An fmi3Instance with the non-raising wrappers of fmi2_ctypes.Instance: what is the same but
    for the names is inherited (`fn` = translate); what 3.0 calls differently is here."""

    version = 3
    fn = staticmethod(translate)
    BYTE = c_uint8

    def __init__(self, lib, token, name="instance", fmu_type=CO_SIMULATION, resource_uri=None,
                 logging_on=False, logger: Optional[Logger] = None, visible=False, callbacks=True):
        self.lib = lib
        self.logger = logger if logger is not None else Logger()
        sig = SIGNATURES["fmi3InstantiateCoSimulation"][1]
        cb = self.logger.callback if callbacks else sig[10]()  # a NULL function pointer
        enc = lambda s: s.encode() if isinstance(s, str) else s
        if fmu_type == MODEL_EXCHANGE:
            self.c = lib.fmi3InstantiateModelExchange(enc(name), enc(token), enc(resource_uri), bool(visible),
                                                      bool(logging_on), None, cb)
        else:
            self.c = lib.fmi3InstantiateCoSimulation(enc(name), enc(token), enc(resource_uri), bool(visible),
                                                     bool(logging_on), False, False, None, 0, None, cb, sig[11]())
        self.freed = False
        self.experiment = (0.0, None, None)
        self._out = (c_bool(), c_bool(), c_bool(), c_double())
        _KEEPALIVE.append((self.logger, cb))

    def setup(self, start=0.0, stop=None, tolerance=None):
        """3.0 has no setupExperiment: the values go to fmi3EnterInitializationMode."""
        self.experiment = (start, stop, tolerance)
        return OK

    def enter(self):
        start, stop, tol = self.experiment
        return self.lib.fmi3EnterInitializationMode(self.c, tol is not None, tol or 0.0, start,
                                                    stop is not None, stop if stop is not None else 0.0)

    def do_step(self, t, h, no_prior=True):
        e, term, early, last = self._out
        return self.lib.fmi3DoStep(self.c, t, h, bool(no_prior), byref(e), byref(term), byref(early), byref(last))

    def get(self, t: str, vrs: Sequence[int]):
        t = F2.access_type(t)
        n = len(vrs)
        vr = (c_uint32 * max(1, n))(*vrs)
        out = (_ARRAY_TYPES[t] * max(1, n))()
        s = getattr(self.lib, f"fmi3Get{_NAMES[t]}")(self.c, vr, n, out, n)
        vals = list(out)[:n]
        if t == "String":
            vals = [F2._dec(v) for v in vals]
        elif t == "Boolean":
            vals = [int(v) for v in vals]
        return s, vals

    def set(self, t: str, vrs: Sequence[int], values: Sequence):
        t = F2.access_type(t)
        n = len(vrs)
        vr = (c_uint32 * max(1, n))(*vrs)
        if t == "String":
            values = [None if v is None else (v.encode() if isinstance(v, str) else v) for v in values]
        elif t == "Boolean":
            values = [bool(v) for v in values]
        elif t == "Integer":
            values = [int(v) for v in values]
        arr = (_ARRAY_TYPES[t] * max(1, n))(*values)
        return getattr(self.lib, f"fmi3Set{_NAMES[t]}")(self.c, vr, n, arr, n)

    def time(self):
        s, v = self.get_real([TIME_VR])
        return s, v[0]

    def step_ops(self):
        lib, c = self.lib, self.c
        set_f, do_step = lib.fmi3SetFloat64, lib.fmi3DoStep
        get_f, get_i, get_b = lib.fmi3GetFloat64, lib.fmi3GetInt32, lib.fmi3GetBoolean
        e, term, early, last = (byref(x) for x in self._out)
        return (lambda vr, n, x: set_f(c, vr, n, x, n), lambda t, h: do_step(c, t, h, True, e, term, early, last),
                {"Real": (lambda vr, n, out: get_f(c, vr, n, out, n), c_double, np.float64),
                 "Integer": (lambda vr, n, out: get_i(c, vr, n, out, n), c_int32, np.int32),
                 "Boolean": (lambda vr, n, out: get_b(c, vr, n, out, n), c_bool, np.bool_)})

# ---- an extracted FMU ---------------------------------------------------------------------------
_TYPE_2 = {"Float64": "Real", "Int32": "Integer"}


class FMU(F2.FMU):
    """An FMI 3.0 FMU extracted to `unzip_dir`, its shared object loaded with ctypes; variables
    typed with the 2.0 names (Float64 → Real, Int32 → Integer), `guid` its instantiationToken,
    `resource_uri` the resource path 3.0 takes (a directory path ending in '/')."""

    version = 3

    def __init__(self, fmu_path, unzip_dir, load=True):
        self.path = Path(fmu_path)
        self.md = F2.model_description(fmu_path)
        assert self.md.fmiVersion.startswith("3."), (fmu_path, self.md.fmiVersion)
        self.identifier = self.md.coSimulation.modelIdentifier
        self.guid = self.md.instantiationToken
        self.unzip_dir = F2.extract(fmu_path, unzip_dir)
        self.so_path = self.unzip_dir / "binaries" / PLATFORM / f"{self.identifier}.so"
        res = self.unzip_dir / "resources"
        res.mkdir(exist_ok=True)
        self.resource_uri = str(res) + "/"
        self.lib = load_library(self.so_path) if load else None
        # the scalars the suite's rules are about: not `time`, not the array outputs (tests/test_fmi3.py)
        self._index([v for v in self.md.modelVariables if v.causality != "independent" and not v.dimensions],
                    lambda t: _TYPE_2.get(t, t))
        self.arrays = [v for v in self.md.modelVariables if v.dimensions]

    def __repr__(self):
        return f"FMU3({self.identifier})"

    def unknown_vr(self, access: str) -> int:
        """3.0 numbers all variables in one sequence: the first reference of no variable."""
        return max(int(v.valueReference) for v in self.md.modelVariables) + 1

    def instantiate(self, name="instance", **kw) -> Instance:
        kw.setdefault("resource_uri", self.resource_uri)
        token = kw.pop("guid", self.guid)
        return Instance(self.lib, token, name=name, **kw)


def discover(fmu_dir) -> list[Path]:
    return sorted((Path(fmu_dir) / "fmi3").glob("*.fmu"))


__all__ = ["FMU", "Instance", "Logger", "Runner", "initialize", "bits", "translate", "SIGNATURES",
           "ALL_FUNCTIONS", "INSTANCE_FUNCTIONS", "load_library", "discover", "neutral_args"]
