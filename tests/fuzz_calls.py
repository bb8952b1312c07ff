"""Random FMI call sequences with random arguments on a few instances of one FMU (the child
process of `test_fuzz_random_call_sequences` in tests/test_fmu_common.py; also a command).

Memory-safe arguments only (see `Fuzzer`), everything else random: value references, values,
times, step sizes, the call order, and serialized FMU states — valid ones, corrupt ones (the
checksum then fails) and forged ones: mutations of real serialized states with the length and
checksum rewritten (`fuzz_states.mutate`), which the FMU must refuse or run, never crash on.

Run as a child process so that a crash or a hang fails the test instead of killing the run:

    python tests/fuzz_calls.py --fmu build/fmus/AmdmCircuit.fmu --seed 20240611 --calls 100000 --out r.json
"""
from __future__ import annotations

import argparse
import collections
import ctypes
import json
import os
import random
import sys
import tempfile
import time
from ctypes import byref, c_char, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fmi2_ctypes as F  # noqa: E402
import fmi3_ctypes as F3  # noqa: E402
import fuzz_states  # noqa: E402
from fmi2_ctypes import ERROR, FATAL, OK  # noqa: E402

NAN, INF = float("nan"), float("inf")
INT_MIN, INT_MAX = -2**31, 2**31 - 1
ACCESS = ["Real", "Integer", "Boolean", "String"]
HEADER = fuzz_states.HEADER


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


class _CountingLogger(F.Logger):
    """Counts every message; keeps the first 50, every fatal one, and the last 8."""

    def __init__(self):
        super().__init__(keep=50)
        self.statuses = collections.Counter()
        self.categories = collections.Counter()
        self.recent = collections.deque(maxlen=8)

    def _log(self, env, instance, status, category, message):
        try:
            self.statuses[int(status)] += 1
            self.categories[category] += 1
            self.count += 1
            rec = F.LogRecord(int(status), F._dec(category), F._dec(message), F._dec(instance))
            self.recent.append((self.count, rec))
            if len(self.records) < 50 or int(status) == FATAL:
                self.records.append(rec)
        except BaseException:
            pass

    def dump(self, last=20):
        recent = "\n".join(f"  [{F.STATUS_NAMES[r.status]}] {r.message}" for _, r in self.recent)
        return super().dump(last) + "\n  ... latest messages:\n" + recent


class _Slot:
    __slots__ = ("c", "fatal", "states", "t", "phase", "has_resources")

    def __init__(self, c, has_resources=True):
        self.c, self.fatal, self.states, self.t, self.phase = c, False, [], 0.0, "inst"
        # without a resource folder a plant cannot load its device, so it cannot accept a
        # state saved after initialisation (which names a device of its resources/)
        self.has_resources = has_resources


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
        self.forged = collections.Counter()
        # the FMU loads something from its resources/ (the plants' MJCF)
        self.needs_resources = any((fmu.unzip_dir / "resources").iterdir())
        self.longest_step = 0.0

    # -- plumbing
    fn = staticmethod(lambda name: name)  # the name of a 2.0 function in this fuzzer's version

    def call(self, slot, name, *args):
        self.calls += 1
        name = self.fn(name)
        r = getattr(self.lib, name)(*args)
        if name in ("fmi2Instantiate", "fmi2FreeInstance", "fmi2GetTypesPlatform", "fmi2GetVersion",
                    "fmi3InstantiateCoSimulation", "fmi3InstantiateModelExchange",
                    "fmi3InstantiateScheduledExecution", "fmi3FreeInstance", "fmi3GetVersion"):
            return r
        assert r in F.VALID_STATUSES, f"{name} returned {r}, not an fmi2Status"
        self.status[r] += 1
        if r == OK:
            self.ok[name] += 1
        if r == FATAL and slot is not None:
            slot.fatal = True
        return r

    def why_refused(self, data):
        """The message a fresh, initialised instance gives for these bytes (the fuzzed instance
        may have its error category switched off)."""
        inst = self.fmu.instantiate("diagnose")
        try:
            F.initialize(inst, self.fmu, 0)
            s, p = inst.deserialize(data)
            if s == OK:
                inst.free_state(p)
            return f"a fresh instance returns {s}: {inst.logger.dump(2)}"
        finally:
            inst.free()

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
            self.slots[i] = _Slot(c, has_resources=bool(res))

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
        if self.without_instance(name):
            return
        if rng.random() < 0.03:  # a NULL component: an error (a no-op for FreeInstance)
            r = self.call(None, name, None, *self.null_args(name))
            assert r == (None if name.endswith("FreeInstance") else ERROR), (name, r)
            return
        live = self.live()
        if not live:
            return self.instantiate()
        slot = rng.choice(live)
        if slot.fatal:
            return self.free_slot(slot)
        if rng.random() < 0.3:  # now and then the call the tracked state machine expects next
            name = self.fn({"inst": "fmi2EnterInitializationMode", "init": "fmi2ExitInitializationMode",
                            "step": "fmi2DoStep", "term": "fmi2Reset"}[slot.phase])
        self.dispatch(slot, name)

    def without_instance(self, name):
        """The calls that take no instance (instantiation, the version): made here, True."""
        if name == "fmi2Instantiate":
            self.instantiate()
            return True
        if name in ("fmi2GetTypesPlatform", "fmi2GetVersion"):
            r = self.call(None, name)
            assert r in (b"default", b"2.0")
            return True
        return False

    null_args = staticmethod(safe_args)  # arguments after a NULL instance

    def dispatch(self, slot, name):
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
        buf = (c_char * max(1, L))()
        use_buf = None if rng.random() < 0.04 else buf
        r = self.call(slot, "fmi2SerializeFMUstate", slot.c, p, use_buf, L)
        if p is None or use_buf is None or (L < size and p is not None and n.value == size):
            assert r in (ERROR, FATAL), (r, L, size)
        if r == OK and p is not None:
            data = bytes(buf)[:size]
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
        kind = "corrupt"
        if k < 0.35:
            kind = "valid"
        elif k < 0.55:
            # forged: a mutated payload behind a correct length and checksum (fuzz_states)
            kind = "forged"
            payload = bytearray(data[HEADER:])
            for _ in range(rng.choice([1, 1, 2, 3])):
                payload = fuzz_states.mutate(payload, rng, rng.choice(fuzz_states.MUTATIONS))
            data = fuzz_states.seal(data, bytes(payload))
        elif k < 0.65:
            data = data[: rng.randrange(0, len(data))]
        elif k < 0.8:
            b = bytearray(data)
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
            data = bytes(b)
        elif k < 0.84:
            data = data + bytes([rng.randrange(256)])
        elif k < 0.9:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 600)))
        elif k < 0.94:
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
        if kind == "valid":
            if r == ERROR and not slot.has_resources and self.needs_resources:
                pass  # a plant without its resources/ cannot hold a state of a loaded device
            else:
                assert r == OK, f"valid serialized state refused ({r}): {self.why_refused(data)}\n{self.logger.dump(5)}"
        elif kind == "forged":
            assert r in (OK, ERROR), f"forged serialized state: fmi2DeSerializeFMUstate returned {r}"
            self.forged["tried"] += 1
            self.forged["accepted" if r == OK else "refused"] += 1
        else:
            assert r == ERROR, f"corrupt serialized state accepted ({r}, {len(data or b'')} bytes)"
        if r != OK:
            assert p.value == old
        if r == OK:
            assert p.value is not None and (old is None or p.value == old)
            if old is None:
                slot.states.append(p.value)
            # a forged state's time is its own: the tracked time is then a guess, and steps at
            # a wrong time are refused (which the fuzz also wants)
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
        t0 = time.perf_counter()
        r = self.call(slot, "fmi2DoStep", slot.c, t, h, rng.randrange(2))
        self.longest_step = max(self.longest_step, time.perf_counter() - t0)
        if r == OK:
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


class Fuzzer3(Fuzzer):
    """The same fuzz on the FMI 3.0 functions of an FMI 3.0 FMU (fmi3_ctypes): the state
    functions, Exit/Terminate/Reset and SetDebugLogging are the 2.0 fuzzer's under their 3.0 names
    (`fn`); what 3.0 calls differently is here: instantiation (co-simulation, and the model-exchange
    and scheduled-execution interfaces, which must return NULL), fmi3EnterInitializationMode with
    the experiment, get/set with nValues (sometimes not the values the references hold) over
    references of every type, the array outputs and `time`, fmi3DoStep's out-arguments, and every
    other function with neutral arguments (those of features these FMUs lack must refuse).
    Buffers always hold 64 values, more than any nValues passed (at most 32 here)."""

    fn = staticmethod(F3.translate)
    TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}

    def __init__(self, fmu, seed, n_slots=4):
        super().__init__(fmu, seed, n_slots)
        self.cb3 = F3.LOGGER(lambda env, status, cat, msg: self.logger._log(env, None, status, cat, msg))
        self.names = list(F3.ALL_FUNCTIONS)
        weights = {F3.translate(k): v for k, v in self.WEIGHTS.items() if k != "fmi2SetupExperiment"}
        weights.update({"fmi3SetFloat64": 5, "fmi3GetFloat64": 5, "fmi3InstantiateModelExchange": 0.2,
                        "fmi3InstantiateScheduledExecution": 0.2})
        self.weights = [weights.get(n, 1) for n in self.names]
        self.vr = (c_uint * 8)()
        self.bufs = {"Real": (c_double * 64)(), "Integer": (ctypes.c_int32 * 64)(),
                     "Boolean": (ctypes.c_bool * 64)(), "String": (c_char_p * 64)()}
        self.sizes = {int(v.valueReference): (int(np_prod(v)) if v.dimensions else 1)
                      for v in fmu.md.modelVariables}
        self.vars["Real"].update({int(v.valueReference): None for v in fmu.arrays})
        self.vars["Real"][F3.TIME_VR] = None
        # the byte buffers of the 2.0 fuzzer's state methods (c_char arrays) for fmi3Byte*
        self.lib.fmi3SerializeFMUState.argtypes = [c_void_p, c_void_p, c_void_p, c_size_t]
        self.lib.fmi3DeserializeFMUState.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
        self.out = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), c_double())

    def instantiate(self):
        rng = self.rng
        if None not in self.slots:
            self.free_slot(rng.choice(self.live()))
        i = self.slots.index(None)
        name = rng.choice([b"fz", b"fz%s%n%d", "\u00e9t\u00e9".encode(), b"x" * 300])
        token, res = self.fmu.guid.encode(), self.fmu.resource_uri.encode()
        log = self.cb3 if rng.random() < 0.9 else F3.LOGGER()  # NULL: allowed, logs nothing
        expect = "ok"
        r = rng.random()
        if r < 0.1:
            res, expect = rng.choice([None, b"", b"/no/such/folder/"]), "maybe"
        elif r < 0.25:
            expect = "null"
            if rng.random() < 0.6:
                token = rng.choice([b"{00000000-0000-0000-0000-000000000000}", None, b"", token[:-1]])
            else:
                name = rng.choice([None, b"", b"\xff\xfe"])
        req, n_req = None, 0
        if rng.random() < 0.05:  # intermediate variables asked for: these FMUs have no intermediate update
            req, n_req, expect = (c_uint * 2)(self.rvr("Real"), 2**32 - 1), rng.randrange(1, 3), "null"
        event_mode = rng.random() < 0.05  # asked for: these FMUs have none
        if event_mode:
            expect = "null"
        c = self.call(None, "fmi3InstantiateCoSimulation", name, token, res, bool(rng.randrange(2)),
                      bool(rng.randrange(2)), event_mode, rng.random() < 0.05, req, n_req,
                      None, log, F3.SIGNATURES["fmi3InstantiateCoSimulation"][1][11]())
        if expect == "ok":
            assert c, f"valid fmi3InstantiateCoSimulation returned NULL\n{self.logger.dump()}"
        elif expect == "null":
            assert c is None, f"invalid fmi3InstantiateCoSimulation ({name}, {token}) returned an instance"
        if c:
            self.slots[i] = _Slot(c, has_resources=res not in (None, b"", b"/no/such/folder/"))

    null_args = staticmethod(F3.neutral_args)

    def without_instance(self, name):
        if name == "fmi3InstantiateCoSimulation":
            self.instantiate()
            return True
        if name in ("fmi3InstantiateModelExchange", "fmi3InstantiateScheduledExecution"):
            args = [self.fmu.identifier.encode(), self.fmu.guid.encode(), None] + F3.neutral_args(name)[2:]
            args[6] = self.cb3  # the logMessage callback
            assert self.call(None, name, *args) is None, f"{name} returned an instance"
            return True
        if name == "fmi3GetVersion":
            assert self.call(None, name) == b"3.0"
            return True
        return False

    def dispatch(self, slot, name):
        base = name[4:].replace("FMUState", "FMUstate").replace("Deserialize", "DeSerialize")
        t = next((t for t in self.TYPES if base in ("Get" + t, "Set" + t)), None)
        if t is not None:
            return (self._get3 if base.startswith("Get") else self._set3)(slot, t)
        if hasattr(self, "do_" + base) and base not in ("GetDirectionalDerivative",):
            return getattr(self, "do_" + base)(slot)
        # the rest with neutral arguments: no-ops (a type with no references) or refusals
        r = self.call(slot, name, slot.c, *F3.neutral_args(name))
        if name.startswith(("fmi3Enter", "fmi3Update", "fmi3GetNumberOf", "fmi3Completed", "fmi3Activate")):
            assert r == ERROR, (name, r)

    def arrays3(self, t, setting):
        rng = self.rng
        n = rng.randrange(0, 9)
        vrs = [self.rvr(self.TYPES[t]) for _ in range(n)]
        for i, v in enumerate(vrs):
            self.vr[i] = v
        need = sum(self.sizes.get(v, 1) for v in vrs)
        nvalues = need if rng.random() < 0.85 else rng.randrange(0, 17)
        buf = self.bufs[self.TYPES[t]]
        if setting:
            for i in range(nvalues):
                var = self.vars[self.TYPES[t]].get(vrs[i]) if i < n else None
                if t == "Float64":
                    buf[i] = self.real_value(var)
                elif t == "Int32":
                    buf[i] = self.int_value(var)
                elif t == "Boolean":
                    buf[i] = rng.random() < 0.5
                else:
                    buf[i] = rng.choice([b"", b"abc", b"%s%n%d", None, b"x" * 100])
        vr = None if rng.random() < 0.04 else self.vr
        val = None if rng.random() < 0.04 else buf
        return vr, n, val, nvalues

    def _get3(self, slot, t):
        vr, n, val, nv = self.arrays3(t, False)
        r = self.call(slot, f"fmi3Get{t}", slot.c, vr, n, val, nv)
        if r == OK and t == "String" and val is not None:
            for i in range(nv):
                assert isinstance(val[i], bytes)

    def _set3(self, slot, t):
        vr, n, val, nv = self.arrays3(t, True)
        self.call(slot, f"fmi3Set{t}", slot.c, vr, n, val, nv)

    def do_EnterInitializationMode(self, slot):
        rng = self.rng
        start = rng.choice([0.0, 0.0, 0.0, 1.0, -1.0, 1e-3, NAN, INF, 1e6])
        stop = rng.choice([start + 1.0, start - 1.0, NAN, INF, start])
        if self.call(slot, "fmi3EnterInitializationMode", slot.c, rng.random() < 0.5,
                     rng.choice([1e-6, 0.0, NAN, -1.0]), start, rng.random() < 0.5, stop) == OK:
            slot.t, slot.phase = start, "init"

    def do_DoStep(self, slot):
        rng = self.rng
        r = rng.random()
        t = slot.t if r < 0.8 else rng.choice([slot.t + self.h, slot.t - self.h, NAN, INF, -1.0, 0.0, 1e9])
        r = rng.random()
        h = self.h * rng.randrange(1, 4) if r < 0.7 else self.h * rng.uniform(0.1, 10) if r < 0.8 else \
            rng.choice([0.0, -self.h, NAN, INF, -INF, 5e-324, 1e-300])
        e, term, early, last = self.out
        outs = [byref(x) for x in self.out]
        if rng.random() < 0.03:
            outs[rng.randrange(4)] = None
        t0 = time.perf_counter()
        r = self.call(slot, "fmi3DoStep", slot.c, t, h, rng.random() < 0.5, *outs)
        self.longest_step = max(self.longest_step, time.perf_counter() - t0)
        if None in outs:
            assert r == ERROR, r
        elif r == OK:
            assert not (e.value or term.value or early.value), (e.value, term.value, early.value)
            assert abs(last.value - (t + h)) <= 1e-9 * max(1.0, abs(t + h)), (t, h, last.value)
            slot.t = last.value


def np_prod(v):
    n = 1
    for d in v.dimensions:
        n *= int(d.start)
    return n


def run(fmu_path, seed, calls, workdir):
    """Runs the fuzzer (the FMI 3.0 one for an FMI 3.0 FMU); returns a JSON-able summary (raises
    AssertionError on a violation)."""
    v3 = F.model_description(fmu_path).fmiVersion.startswith("3.")
    fmu = (F3.FMU if v3 else F.FMU)(fmu_path, workdir)
    fz = (Fuzzer3 if v3 else Fuzzer)(fmu, seed=seed)
    t0 = time.perf_counter()
    fz.run(calls)
    assert fz.calls >= calls
    assert set(fz.status) <= F.VALID_STATUSES
    assert set(fz.logger.statuses) <= F.VALID_STATUSES, fz.logger.statuses
    assert set(fz.logger.categories) <= {c.encode() for c in F.LOG_CATEGORIES}, fz.logger.categories
    assert fz.status[FATAL] == 0, f"fmi2Fatal returned {fz.status[FATAL]} times\n{fz.logger.dump()}"
    return {"fmu": fmu.identifier, "seed": seed, "calls": fz.calls, "wall_s": time.perf_counter() - t0,
            "ok": dict(fz.ok), "status": {F.STATUS_NAMES[k]: v for k, v in fz.status.items()},
            "forged": dict(fz.forged), "longest_step_s": fz.longest_step}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", required=True)
    ap.add_argument("--seed", type=int, default=20240611)
    ap.add_argument("--calls", type=int, default=100_000)
    ap.add_argument("--out", help="JSON summary")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        try:
            summary = run(a.fmu, a.seed, a.calls, Path(tmp) / "x")
        except AssertionError as e:
            summary = {"violation": str(e)[-4000:]}
            print(summary["violation"], file=sys.stderr)
    text = json.dumps(summary, indent=1)
    if a.out:
        Path(a.out).write_text(text)
    else:
        print(text)
    return 1 if "violation" in summary else 0


if __name__ == "__main__":
    sys.exit(main())
