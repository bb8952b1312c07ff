"""What the conformance suite's modules share (tests/test_fmu_common.py: the call rules, values,
stepping, instantiation, logging and the call fuzzer; tests/test_fmu_states.py: threads, FMU states,
reset and loading): instances ready to step, the check of a refusal and its message, whether an
instance still works, valid values, the serialized state's header. Both versions: see
fmi3_ctypes.py for how the 2.0-worded assertions read the 3.0 FMUs."""
import math

import pytest

import fmi2_ctypes as F
import fmi3_ctypes as F3
from fuzz_calls import safe_args
from fmi2_ctypes import DISCARD, ERROR, FATAL, OK

NAN, INF = float("nan"), float("inf")
INT_MIN, INT_MAX = -2**31, 2**31 - 1
ACCESS = ["Real", "Integer", "Boolean", "String"]
CATEGORY_OF = {ERROR: "logStatusError", DISCARD: "logStatusWarning", FATAL: "logStatusFatal"}


def only_fmi2(fmu, why):
    if fmu.version != 2:
        pytest.skip(f"FMI 2.0 only: {why}")


def raw_args(fmu, name):
    """Arguments for a raw call of `name` after the instance: fuzz_calls.safe_args for 2.0, and for
    3.0 a neutral value of each C type of fmpy's signature (NULL pointers, zeros, false)."""
    if fmu.version == 2:
        return safe_args(name)
    return F3.neutral_args(name)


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


def fnv64(b: bytes) -> int:
    h = 0xcbf29ce484222325
    for x in b:
        h = ((h ^ x) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


HEADER = 36  # serialized state: magic 8, version 4, interface 8, payload length 8, checksum 8


