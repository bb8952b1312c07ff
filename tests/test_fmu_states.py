"""The conformance suite's FMU-state, thread, reset and load tests (the rest: tests/test_fmu_common.py),
on every FMU in FMU_DIR in both versions: 64 instances stepped from 4 threads give the sequential bits;
FMU states get/set and serialize/deserialize bit for bit; corrupt, foreign and forged serialized
states are refused and lose nothing; reset equals a fresh instance; 2000 load/free cycles through
fmpy neither leak nor change the results."""
import math
import os
import struct
import threading

import numpy as np
import pytest

import fmi2_ctypes as F
import fmi3_ctypes as F3
from conformance import ACCESS, HEADER, expect, fnv64, ready, still_works
from fmi2_ctypes import OK, bits

FMI_VERSIONS = (2, 3)  # conftest: `fmu` runs over the FMI 2.0 and the FMI 3.0 FMUs


# ---- threads -------------------------------------------------------------------------------------
N_INSTANCES, N_THREADS, N_STEPS = 64, 4, 2000


def _state_round_trip(inst):
    """Serialize the instance's state, deserialize it and set it back (FMU states from threads)."""
    s, st = inst.get_state()
    assert s == OK, inst.logger.dump()
    s, data = inst.serialize(st)
    assert s == OK and inst.free_state(st) == (OK, None), inst.logger.dump()
    s, st = inst.deserialize(data)
    assert s == OK, inst.logger.dump()
    assert inst.set_state(st) == OK and inst.free_state(st) == (OK, None), inst.logger.dump()


def _run_group(fmu, variants, runners, results, barrier=None, chunk=20, round_trip_at=None):
    insts = [fmu.instantiate(f"thread{v}") for v in variants]
    try:
        for inst, v in zip(insts, variants):
            F.initialize(inst, fmu, v)
        if barrier is not None:
            barrier.wait(timeout=60)
        parts = {v: [] for v in variants}
        for k0 in range(0, N_STEPS, chunk):  # interleave the instances of a thread
            for inst, v in zip(insts, variants):
                if k0 == round_trip_at:
                    _state_round_trip(inst)
                parts[v].append(runners[v].run(inst, k0, min(N_STEPS, k0 + chunk)))
        for v in variants:
            results[v] = np.concatenate(parts[v])
    finally:
        for inst in insts:
            inst.free()


def test_threads_give_the_sequential_results(fmu):
    """64 instances stepped from 4 threads at once, each with a serialized-state round trip
    half-way, give bit for bit the results of the same instances run one after another without
    one (MuJoCo plants included: each instance owns its mjModel and mjData; MuJoCo's warnings
    are collected per thread)."""
    runners = {v: F.Runner(fmu, v, N_STEPS) for v in range(N_INSTANCES)}
    threaded, errors = {}, []
    barrier = threading.Barrier(N_THREADS)

    def worker(vs):
        try:
            _run_group(fmu, vs, runners, threaded, barrier, round_trip_at=N_STEPS // 2)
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
        others = [o for o in all_fmus if o.identifier != fmu.identifier]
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
    from fmpy.fmi3 import FMU3Slave
    d = str(extract_fmu(fmu.path))  # its own copy of the .so: nothing else holds it open
    so = os.path.join(d, "binaries", "linux64" if fmu.version == 2 else F3.PLATFORM, fmu.identifier + ".so")
    v3 = fmu.version == 3
    fn = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"} if v3 else \
        {t: t for t in ("Real", "Integer", "Boolean", "String")}
    settings = fmu.parameter_settings(3)
    block = fmu.input_block(3, 5)
    in_vrs = [v.vr for v in fmu.real_inputs]
    outs = fmu.outputs
    h = fmu.h

    def once(i):
        s = (FMU3Slave if v3 else FMU2Slave)(guid=fmu.guid, unzipDirectory=d, modelIdentifier=fmu.identifier,
                                             instanceName=f"load{i}")
        s.instantiate()
        if v3:
            s.enterInitializationMode(startTime=0.0)
        else:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        for var, val in settings:
            getattr(s, "set" + fn[var.access])([var.vr], [val])
        if in_vrs:
            getattr(s, "set" + fn["Real"])(in_vrs, list(block[0]))
        s.exitInitializationMode()
        for k in range(5):
            if in_vrs:
                getattr(s, "set" + fn["Real"])(in_vrs, list(block[k]))
            s.doStep(k * h, h)
        y = []
        for t in ("Real", "Integer", "Boolean"):
            if outs[t]:
                y += [float(x) for x in getattr(s, "get" + fn[t])([v.vr for v in outs[t]])]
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
