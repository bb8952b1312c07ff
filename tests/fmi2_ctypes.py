"""The FMI 2.0 co-simulation API through ctypes, for tests that call an FMU's shared object
directly (no fmpy in between), with a Python logger that records every message.

One module holds the binding so every test uses the same signatures:

- `SIGNATURES`: restype and argtypes of all 34 FMI 2.0 functions (25 common, 9 co-simulation);
- `load_library(so)`: a `ctypes.CDLL` with those prototypes applied;
- `Logger`: the fmi2CallbackLogger. In C it is variadic; ctypes cannot declare that, so it is
  declared as `CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p)`. That is correct
  for this layer, which passes the complete message as the format (every '%' doubled) and no
  variadic arguments. Records are `LogRecord(status, category, message, instance)`;
- `Instance`: one FMU instance with thin, non-raising wrappers (they return the fmi2Status);
- `FMU`: an extracted FMU: model description (fmpy), variables, the loaded library, helpers to
  derive valid values generically (small Real inputs, seed / noise parameters);
- `Runner`: fast stepping over precomputed per-step inputs (ctypes arrays, no per-step
  allocation), returning all outputs as a float64 array for bit-exact comparisons.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import math
import os
import re
import zipfile
from collections import namedtuple
from ctypes import (CFUNCTYPE, POINTER, Structure, byref, c_char, c_char_p, c_double, c_int,
                    c_size_t, c_uint, c_void_p)
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

# ---- types and constants (fmi2TypesPlatform.h, fmi2FunctionTypes.h) ----------------------------
fmi2Component = c_void_p
fmi2ComponentEnvironment = c_void_p
fmi2FMUstate = c_void_p
fmi2ValueReference = c_uint
fmi2Real = c_double
fmi2Integer = c_int
fmi2Boolean = c_int
fmi2Char = c_char
fmi2String = c_char_p
fmi2Byte = c_char
fmi2Status = c_int
fmi2StatusKind = c_int
fmi2Type = c_int

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
STATUS_NAMES = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
VALID_STATUSES = frozenset({OK, WARNING, DISCARD, ERROR, FATAL})
MODEL_EXCHANGE, CO_SIMULATION = 0, 1
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = range(4)
LOG_CATEGORIES = ("logStatusWarning", "logStatusError", "logStatusFatal", "logAll")

LOGGER = CFUNCTYPE(None, fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String)
ALLOCATE = CFUNCTYPE(c_void_p, c_size_t, c_size_t)
FREE = CFUNCTYPE(None, c_void_p)
STEP_FINISHED = CFUNCTYPE(None, fmi2ComponentEnvironment, fmi2Status)


class CallbackFunctions(Structure):
    _fields_ = [
        ("logger", LOGGER),
        ("allocateMemory", ALLOCATE),
        ("freeMemory", FREE),
        ("stepFinished", STEP_FINISHED),
        ("componentEnvironment", fmi2ComponentEnvironment),
    ]


P = POINTER
_VR = P(fmi2ValueReference)
_ST = fmi2Status
_C = fmi2Component

#: name -> (restype, argtypes), in the order of the standard's header.
SIGNATURES = {
    # common functions
    "fmi2GetTypesPlatform": (c_char_p, []),
    "fmi2GetVersion": (c_char_p, []),
    "fmi2SetDebugLogging": (_ST, [_C, fmi2Boolean, c_size_t, P(fmi2String)]),
    "fmi2Instantiate": (_C, [fmi2String, fmi2Type, fmi2String, fmi2String, P(CallbackFunctions), fmi2Boolean, fmi2Boolean]),
    "fmi2FreeInstance": (None, [_C]),
    "fmi2SetupExperiment": (_ST, [_C, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real]),
    "fmi2EnterInitializationMode": (_ST, [_C]),
    "fmi2ExitInitializationMode": (_ST, [_C]),
    "fmi2Terminate": (_ST, [_C]),
    "fmi2Reset": (_ST, [_C]),
    "fmi2GetReal": (_ST, [_C, _VR, c_size_t, P(fmi2Real)]),
    "fmi2GetInteger": (_ST, [_C, _VR, c_size_t, P(fmi2Integer)]),
    "fmi2GetBoolean": (_ST, [_C, _VR, c_size_t, P(fmi2Boolean)]),
    "fmi2GetString": (_ST, [_C, _VR, c_size_t, P(fmi2String)]),
    "fmi2SetReal": (_ST, [_C, _VR, c_size_t, P(fmi2Real)]),
    "fmi2SetInteger": (_ST, [_C, _VR, c_size_t, P(fmi2Integer)]),
    "fmi2SetBoolean": (_ST, [_C, _VR, c_size_t, P(fmi2Boolean)]),
    "fmi2SetString": (_ST, [_C, _VR, c_size_t, P(fmi2String)]),
    "fmi2GetFMUstate": (_ST, [_C, P(fmi2FMUstate)]),
    "fmi2SetFMUstate": (_ST, [_C, fmi2FMUstate]),
    "fmi2FreeFMUstate": (_ST, [_C, P(fmi2FMUstate)]),
    "fmi2SerializedFMUstateSize": (_ST, [_C, fmi2FMUstate, P(c_size_t)]),
    "fmi2SerializeFMUstate": (_ST, [_C, fmi2FMUstate, P(fmi2Byte), c_size_t]),
    "fmi2DeSerializeFMUstate": (_ST, [_C, P(fmi2Byte), c_size_t, P(fmi2FMUstate)]),
    "fmi2GetDirectionalDerivative": (_ST, [_C, _VR, c_size_t, _VR, c_size_t, P(fmi2Real), P(fmi2Real)]),
    # co-simulation functions
    "fmi2SetRealInputDerivatives": (_ST, [_C, _VR, c_size_t, P(fmi2Integer), P(fmi2Real)]),
    "fmi2GetRealOutputDerivatives": (_ST, [_C, _VR, c_size_t, P(fmi2Integer), P(fmi2Real)]),
    "fmi2DoStep": (_ST, [_C, fmi2Real, fmi2Real, fmi2Boolean]),
    "fmi2CancelStep": (_ST, [_C]),
    "fmi2GetStatus": (_ST, [_C, fmi2StatusKind, P(fmi2Status)]),
    "fmi2GetRealStatus": (_ST, [_C, fmi2StatusKind, P(fmi2Real)]),
    "fmi2GetIntegerStatus": (_ST, [_C, fmi2StatusKind, P(fmi2Integer)]),
    "fmi2GetBooleanStatus": (_ST, [_C, fmi2StatusKind, P(fmi2Boolean)]),
    "fmi2GetStringStatus": (_ST, [_C, fmi2StatusKind, P(fmi2String)]),
}
ALL_FUNCTIONS = tuple(SIGNATURES)
COMMON_FUNCTIONS = ALL_FUNCTIONS[:25]
CS_FUNCTIONS = ALL_FUNCTIONS[25:]
assert len(ALL_FUNCTIONS) == 34 and len(CS_FUNCTIONS) == 9
#: the functions whose first argument is an fmi2Component
COMPONENT_FUNCTIONS = tuple(f for f in ALL_FUNCTIONS if SIGNATURES[f][1][:1] == [_C])

_libc = ctypes.CDLL(ctypes.util.find_library("c"))
_calloc = ctypes.cast(_libc.calloc, ALLOCATE)
_free = ctypes.cast(_libc.free, FREE)


def load_library(so_path) -> ctypes.CDLL:
    """Loads an FMU's shared object and applies the prototypes of all 34 functions."""
    lib = ctypes.CDLL(str(so_path))
    for name, (restype, argtypes) in SIGNATURES.items():
        f = getattr(lib, name)
        f.restype = restype
        f.argtypes = argtypes
    return lib


# ---- logging ------------------------------------------------------------------------------------
LogRecord = namedtuple("LogRecord", "status category message instance")


def _dec(b: Optional[bytes]) -> Optional[str]:
    return None if b is None else b.decode("utf-8", errors="replace")


class Logger:
    """An fmi2CallbackLogger that records (status, category, message, instanceName).

    `keep` bounds the number of kept records (None: all); `count` counts every call."""

    def __init__(self, keep: Optional[int] = None):
        self.records: list[LogRecord] = []
        self.keep = keep
        self.count = 0
        self.callback = LOGGER(self._log)

    def _log(self, env, instance, status, category, message):
        try:
            self.count += 1
            self.records.append(LogRecord(int(status), _dec(category), _dec(message), _dec(instance)))
            if self.keep is not None and len(self.records) > 2 * self.keep:
                del self.records[: len(self.records) - self.keep]
        except BaseException:  # never raise into the FMU
            pass

    def clear(self):
        self.records.clear()

    def find(self, *needles: str, status: Optional[int] = None) -> list[LogRecord]:
        """Records whose message contains every needle (and has the status, if given)."""
        return [r for r in self.records
                if (status is None or r.status == status) and r.message is not None
                and all(n in r.message for n in needles)]

    def dump(self, last: int = 20) -> str:
        return "\n".join(f"  [{STATUS_NAMES[r.status] if 0 <= r.status < 6 else r.status}] "
                         f"({r.category}) {r.instance}: {r.message}" for r in self.records[-last:]) or "  (no log records)"


def make_callbacks(logger: Optional[Logger], env: Optional[int] = None) -> CallbackFunctions:
    cb = CallbackFunctions()
    if logger is not None:
        cb.logger = logger.callback
    cb.allocateMemory = _calloc
    cb.freeMemory = _free
    cb.componentEnvironment = env
    return cb


_NUM = re.compile(r"-?inf|NaN|[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def mentions_value(message: str, x) -> bool:
    """Does the message contain the number x (in any decimal or exponent notation)?"""
    for tok in _NUM.findall(message):
        if isinstance(x, float) and math.isnan(x):
            if tok == "NaN":
                return True
            continue
        try:
            y = float(tok) if isinstance(x, float) else int(tok)
        except ValueError:
            continue
        if y == x or (isinstance(x, float) and math.isfinite(x) and x != 0
                      and abs(y - x) <= 1e-12 * abs(x)):
            return True
    return False


# ---- one instance -------------------------------------------------------------------------------
_KEEPALIVE: list = []  # callbacks of instances that were never freed (a fatal or leaked one)

_ARRAY_TYPES = {"Real": fmi2Real, "Integer": fmi2Integer, "Boolean": fmi2Boolean, "String": fmi2String}


def access_type(t: str) -> str:
    """The FMI get/set family of a variable type (Enumeration is read as Integer)."""
    return "Integer" if t == "Enumeration" else t


class Instance:
    """An fmi2Component with non-raising wrappers; `c` is None if instantiation failed.

    The calls that are the same in FMI 3.0 but for their names go through `_f` (the function of
    this version for a 2.0 name): fmi3_ctypes.Instance inherits them."""

    version = 2
    fn = staticmethod(lambda name: name)  # the name of a 2.0 function in this version
    BYTE = c_char  # the element of a serialized state's buffer

    def _f(self, name):
        return getattr(self.lib, self.fn(name))

    def __init__(self, lib, guid, name="instance", fmu_type=CO_SIMULATION, resource_uri=None,
                 logging_on=False, logger: Optional[Logger] = None, visible=False, callbacks=True):
        self.lib = lib
        self.logger = logger if logger is not None else Logger()
        self.callbacks = make_callbacks(self.logger) if callbacks else None
        enc = lambda s: s.encode() if isinstance(s, str) else s
        self.c = lib.fmi2Instantiate(enc(name), fmu_type, enc(guid), enc(resource_uri),
                                     byref(self.callbacks) if callbacks else None, int(visible), int(logging_on))
        self.freed = False
        _KEEPALIVE.append((self.logger, self.callbacks))

    def __bool__(self):
        return self.c is not None and not self.freed

    # lifetime and call sequence
    def setup(self, start=0.0, stop=None, tolerance=None):
        return self.lib.fmi2SetupExperiment(self.c, tolerance is not None, tolerance or 0.0, start,
                                            stop is not None, stop if stop is not None else 0.0)

    def enter(self):
        return self.lib.fmi2EnterInitializationMode(self.c)

    def exit(self):
        return self._f("fmi2ExitInitializationMode")(self.c)

    def terminate(self):
        return self._f("fmi2Terminate")(self.c)

    def reset(self):
        return self._f("fmi2Reset")(self.c)

    def free(self):
        if self.c is not None and not self.freed:
            self._f("fmi2FreeInstance")(self.c)
            self.freed = True

    def set_debug_logging(self, on, categories: Optional[Sequence[Optional[str]]] = None, n=None):
        if categories is None:
            arr, count = None, 0 if n is None else n
        else:
            arr = (fmi2String * max(1, len(categories)))(*[None if c is None else c.encode() for c in categories])
            count = len(categories) if n is None else n
        return self._f("fmi2SetDebugLogging")(self.c, int(on), count, arr)

    def do_step(self, t, h, no_prior=True):
        return self.lib.fmi2DoStep(self.c, t, h, int(no_prior))

    # values
    def get(self, t: str, vrs: Sequence[int]):
        t = access_type(t)
        n = len(vrs)
        vr = (fmi2ValueReference * max(1, n))(*vrs)
        out = (_ARRAY_TYPES[t] * max(1, n))()
        s = getattr(self.lib, f"fmi2Get{t}")(self.c, vr, n, out)
        vals = list(out)[:n]
        if t == "String":
            vals = [_dec(v) for v in vals]
        return s, vals

    def set(self, t: str, vrs: Sequence[int], values: Sequence):
        t = access_type(t)
        n = len(vrs)
        vr = (fmi2ValueReference * max(1, n))(*vrs)
        if t == "String":
            values = [None if v is None else (v.encode() if isinstance(v, str) else v) for v in values]
        elif t != "Real":
            values = [int(v) for v in values]
        arr = (_ARRAY_TYPES[t] * max(1, n))(*values)
        return getattr(self.lib, f"fmi2Set{t}")(self.c, vr, n, arr)

    def get_real(self, vrs):
        return self.get("Real", vrs)

    def set_real(self, vrs, values):
        return self.set("Real", vrs, values)

    def time(self):
        v = fmi2Real()
        s = self.lib.fmi2GetRealStatus(self.c, LAST_SUCCESSFUL_TIME, byref(v))
        return s, v.value

    def step_ops(self):
        """The raw calls of a Runner's loop: set_real(vr, n, values), do_step(t, h) and, per
        output type, (get(vr, n, out), its C type, its numpy type)."""
        lib, c = self.lib, self.c
        set_real, do_step = lib.fmi2SetReal, lib.fmi2DoStep
        get_r, get_i, get_b = lib.fmi2GetReal, lib.fmi2GetInteger, lib.fmi2GetBoolean
        return (lambda vr, n, x: set_real(c, vr, n, x), lambda t, h: do_step(c, t, h, 1),
                {"Real": (lambda vr, n, out: get_r(c, vr, n, out), c_double, np.float64),
                 "Integer": (lambda vr, n, out: get_i(c, vr, n, out), c_int, np.int32),
                 "Boolean": (lambda vr, n, out: get_b(c, vr, n, out), c_int, np.int32)})

    # FMU states
    def get_state(self, state=None):
        p = fmi2FMUstate(state)
        s = self._f("fmi2GetFMUstate")(self.c, byref(p))
        return s, p.value

    def set_state(self, state):
        return self._f("fmi2SetFMUstate")(self.c, state)

    def free_state(self, state):
        p = fmi2FMUstate(state)
        s = self._f("fmi2FreeFMUstate")(self.c, byref(p))
        return s, p.value

    def serialize(self, state):
        n = c_size_t()
        s = self._f("fmi2SerializedFMUstateSize")(self.c, state, byref(n))
        if s != OK:
            return s, None
        buf = (self.BYTE * max(1, n.value))()
        s = self._f("fmi2SerializeFMUstate")(self.c, state, buf, n.value)
        return s, (bytes(buf)[: n.value] if s == OK else None)

    def deserialize(self, data: bytes, state=None):
        buf = (self.BYTE * max(1, len(data))).from_buffer_copy(data if data else b"\0")
        p = fmi2FMUstate(state)
        s = self._f("fmi2DeSerializeFMUstate")(self.c, buf, len(data), byref(p))
        return s, p.value


# ---- an extracted FMU ---------------------------------------------------------------------------
@dataclass
class Var:
    name: str
    vr: int
    type: str  # Real, Integer, Boolean, String, Enumeration
    causality: str
    variability: str
    start: object
    min: object
    max: object

    @property
    def access(self) -> str:
        return access_type(self.type)


def _parse(t, s):
    if s is None:
        return None
    if t == "Real":
        return float(s)
    if t in ("Integer", "Enumeration"):
        return int(s)
    if t == "Boolean":
        return s in ("true", "1")
    return s


def extract(fmu_path, dest) -> Path:
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu_path) as z:
        z.extractall(dest)
    return dest


def model_description(fmu_path):
    from fmpy import read_model_description
    return read_model_description(str(fmu_path))


def sample_time(md) -> Optional[float]:
    """Start value of the parameter `Ts` of a sampled FMU, else None."""
    for v in md.modelVariables:
        if v.name == "Ts" and v.causality == "parameter":
            return float(v.start) if v.start is not None else None
    return None


class FMU:
    """An FMU extracted to `unzip_dir`, its shared object loaded with ctypes."""

    def __init__(self, fmu_path, unzip_dir, load=True):
        self.path = Path(fmu_path)
        self.md = model_description(fmu_path)
        self.identifier = self.md.coSimulation.modelIdentifier
        self.guid = self.md.guid
        self.unzip_dir = extract(fmu_path, unzip_dir)
        self.so_path = self.unzip_dir / "binaries" / "linux64" / f"{self.identifier}.so"
        res = self.unzip_dir / "resources"
        res.mkdir(exist_ok=True)
        self.resource_uri = res.as_uri()
        self.lib = load_library(self.so_path) if load else None
        self._index(self.md.modelVariables)

    version = 2

    def _index(self, variables, type_of=lambda t: t):
        """The variables (their type named as in FMI 2.0 by `type_of`) and what is derived from them."""
        self.vars = []
        for v in variables:
            t = type_of(v.type)
            self.vars.append(Var(v.name, int(v.valueReference), t, v.causality, v.variability or "continuous",
                                 _parse(t, v.start), _parse(t, v.min), _parse(t, v.max)))
        self.by_name = {v.name: v for v in self.vars}
        self.Ts = sample_time(self.md)
        self.h = self.Ts if self.Ts else 1e-5  # the communication step of the tests
        self.real_inputs = self.select("Real", causality="input")
        self.outputs = {t: self.select(t, causality="output") for t in ("Real", "Integer", "Boolean")}
        self.n_out = sum(len(v) for v in self.outputs.values())

    def __repr__(self):
        return f"FMU({self.identifier})"

    def select(self, access: Optional[str] = None, causality=None, variability=None) -> list[Var]:
        return [v for v in self.vars
                if (access is None or v.access == access)
                and (causality is None or v.causality == causality)
                and (variability is None or v.variability == variability)]

    def unknown_vr(self, access: str) -> int:
        vrs = [v.vr for v in self.vars if v.access == access]
        return max(vrs) + 1 if vrs else 0

    def instantiate(self, name="instance", **kw) -> Instance:
        kw.setdefault("resource_uri", self.resource_uri)
        guid = kw.pop("guid", self.guid)
        return Instance(self.lib, guid, name=name, **kw)

    # generic valid values ------------------------------------------------------------------
    def parameter_settings(self, variant: int) -> list[tuple[Var, object]]:
        """Per-variant parameter values that are valid for every FMU: a different `seed`
        (Integer parameter) and, where a `noise_sigma` parameter exists, a small noise so that
        the seed matters."""
        out = []
        seed = self.by_name.get("seed")
        if seed is not None and seed.causality == "parameter" and seed.access == "Integer":
            lo = seed.min if seed.min is not None else 0
            hi = seed.max if seed.max is not None else 2**31 - 1
            out.append((seed, lo + (1 + 7919 * variant) % max(1, hi - lo + 1)))
        noise = self.by_name.get("noise_sigma")
        if noise is not None and noise.causality == "parameter" and noise.type == "Real":
            out.append((noise, 1e-4))
        return out

    def input_block(self, variant: int, n_steps: int) -> np.ndarray:
        """Real input values for steps 0..n_steps-1, shape (n_steps, n_real_inputs): small
        (0 .. 1e-4), smooth, different for every variant."""
        k = np.arange(n_steps)[:, None]
        j = np.arange(len(self.real_inputs))[None, :]
        phase = 0.37 * variant + 1.3 * j
        freq = 2 * np.pi * (1 + j + 0.1 * variant) / 500.0
        return 1e-4 * (0.5 + 0.5 * np.sin(freq * k + phase))


class InitError(AssertionError):
    pass


def initialize(inst: Instance, fmu: FMU, variant: int = 0, start: float = 0.0, inputs=None):
    """setupExperiment, enterInitializationMode, parameters of `variant`, first inputs,
    exitInitializationMode; raises InitError (with the log) if anything is refused."""
    def check(what, s):
        if s != OK:
            raise InitError(f"{fmu.identifier}: {what} returned {s}\n{inst.logger.dump()}")
    if not inst:
        raise InitError(f"{fmu.identifier}: fmi2Instantiate returned NULL\n{inst.logger.dump()}")
    check("fmi2SetupExperiment", inst.setup(start))
    check("fmi2EnterInitializationMode", inst.enter())
    for var, value in fmu.parameter_settings(variant):
        check(f"set {var.name} = {value}", inst.set(var.access, [var.vr], [value]))
    if fmu.real_inputs:
        first = fmu.input_block(variant, 1)[0] if inputs is None else inputs
        check("set Real inputs", inst.set_real([v.vr for v in fmu.real_inputs], list(first)))
    check("fmi2ExitInitializationMode", inst.exit())


class StepError(AssertionError):
    pass


class Runner:
    """Steps an instance over precomputed inputs: step k uses inputs[k] on [t0+k·h, t0+(k+1)·h]
    and records all outputs (Reals, then Integers, then Booleans) after it."""

    def __init__(self, fmu: FMU, variant: int, n_steps: int, h: Optional[float] = None, t0: float = 0.0):
        self.fmu, self.n_steps, self.t0 = fmu, n_steps, t0
        self.h = fmu.h if h is None else h
        block = fmu.input_block(variant, n_steps)
        self.n_in = block.shape[1]
        self.inputs = (c_double * max(1, block.size))(*block.ravel().tolist())
        # one array view per step (ctypes accepts a c_double array for a double* argument)
        row = c_double * max(1, self.n_in)
        self.rows = [row.from_buffer(self.inputs, 8 * k * self.n_in) for k in range(n_steps)] if self.n_in else []
        self.in_vr = (fmi2ValueReference * max(1, self.n_in))(*[v.vr for v in fmu.real_inputs])
        self.out_vr = {t: (fmi2ValueReference * max(1, len(vs)))(*[v.vr for v in vs]) for t, vs in fmu.outputs.items()}
        self.n_real_out = len(fmu.outputs["Real"])
        self.n_int_out = len(fmu.outputs["Integer"])
        self.n_bool_out = len(fmu.outputs["Boolean"])

    def run(self, inst: Instance, k0: int, k1: int) -> np.ndarray:
        h, t0 = self.h, self.t0
        n = k1 - k0
        set_real, do_step, getters = inst.step_ops()
        counts = {"Real": self.n_real_out, "Integer": self.n_int_out, "Boolean": self.n_bool_out}
        gets = [(getters[t][0], self.out_vr[t], counts[t], getters[t][1], getters[t][2]) for t in counts if counts[t]]
        bufs = [(g[3] * max(1, n * g[2]))() for g in gets]
        views = [[(g[3] * g[2]).from_buffer(b, ctypes.sizeof(g[3]) * i * g[2]) for i in range(n)]
                 for g, b in zip(gets, bufs)]
        in_vr, nin, rows = self.in_vr, self.n_in, self.rows
        for k in range(k0, k1):
            i = k - k0
            s1 = set_real(in_vr, nin, rows[k]) if nin else 0
            s2 = do_step(t0 + k * h, h)
            s3 = 0
            for (get, vr, m, _, _), v in zip(gets, views):
                s3 |= get(vr, m, v[i])
            if s1 or s2 or s3:
                raise StepError(f"{self.fmu.identifier}: step {k} (t = {t0 + k * h!r}): statuses "
                                f"set {s1}, doStep {s2}, get {s3}\n{inst.logger.dump()}")
        parts = [np.frombuffer(b, dtype=g[4])[: n * g[2]].reshape(n, g[2]).astype(np.float64)
                 for g, b in zip(gets, bufs)]
        return np.concatenate(parts, axis=1) if parts else np.zeros((n, 0))


def bits(a: np.ndarray) -> bytes:
    """The exact bytes of a float array (for bit-for-bit comparisons, NaN included)."""
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


def discover(fmu_dir) -> list[Path]:
    return sorted(Path(fmu_dir).glob("*.fmu"))


def default_fmu_dir() -> Path:
    return Path(os.environ.get("FMU_DIR", "/work/main/build/fmus"))
