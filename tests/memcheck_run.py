"""The short fmpy run of every FMU that scripts/memcheck.sh runs under valgrind memcheck.

For each FMU (fmpy's FMU2Slave, or FMU3Slave for an FMI 3.0 one, so the calls come from the importer our users run): instantiate,
setup, parameters (a seed and a small noise where the FMU has them), exit initialisation, steps
with inputs, fmi2GetFMUstate / SerializedFMUstateSize / SerializeFMUstate / DeSerializeFMUstate /
SetFMUstate / FreeFMUstate, a forged serialized state (refused), a refused set, fmi2Reset,
initialisation again, steps, terminate, free. Everything our FFI boundary does with the importer's
memory (arrays, strings, the state buffers, the logger) is exercised.

    python tests/memcheck_run.py build/fmus/*.fmu          (the run; under valgrind by the script)
    python tests/memcheck_run.py --report memcheck.xml     (the verdict on valgrind's XML)
    python tests/memcheck_run.py --selftest X.fmu          (a deliberate importer bug, see below)

The verdict: an error whose stack has a frame in an FMU's shared object or in libmujoco (ours
or at our FFI boundary) fails, as does any invalid read, write or free anywhere (memory we
corrupted could surface in someone else's frame); everything else valgrind reports (CPython's
own uninitialised-value reports of a build without valgrind support, its leaks at exit) is
listed, not failed.
"""
import collections
import ctypes
import math
import os
import shutil
import sys
import tempfile

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fuzz_states  # noqa: E402

STEPS = 20


def run(path, log):
    """The run of one FMU, FMI 2.0 (FMU2Slave) or FMI 3.0 (FMU3Slave: the 3.0 names of the same
    calls, and the array outputs read with the scalars)."""
    md = read_model_description(path)
    v3 = md.fmiVersion.startswith("3.")
    d = extract(path)
    # the get/set family of each 2.0 type name in this version
    T = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"} if v3 else \
        {t: t for t in ("Real", "Integer", "Boolean", "String")}
    try:
        Ts = next((float(v.start) for v in md.modelVariables if v.name == "Ts"), None)
        h = Ts or 1e-5
        if v3:
            s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="memcheck")
            s.instantiate(loggingOn=False)
        else:
            s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="memcheck")
            s.instantiate(loggingOn=False, callbacks=None)
        get = {t: getattr(s, "get" + T[t]) for t in T}
        set_ = {t: getattr(s, "set" + T[t]) for t in T}
        by = {v.name: v for v in md.modelVariables}
        inputs = [v.valueReference for v in md.modelVariables if v.causality == "input" and v.type == T["Real"]]
        outputs = {t: [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == T[t]
                       and not getattr(v, "dimensions", None)] for t in ("Real", "Integer", "Boolean")}
        # FMI 3.0's array outputs, read in one call with nValues their elements
        arrays = [v for v in md.modelVariables if getattr(v, "dimensions", None)]
        n_array = sum(int(math.prod(int(x.start) for x in v.dimensions)) for v in arrays)

        def init():
            if v3:
                s.enterInitializationMode(startTime=0.0)
            else:
                s.setupExperiment(startTime=0.0)
                s.enterInitializationMode()
            if "seed" in by:
                set_["Integer"]([by["seed"].valueReference], [3])
            if "noise_sigma" in by:
                set_["Real"]([by["noise_sigma"].valueReference], [1e-4])
            if "model" in by and by["model"].type == "String":
                set_["String"]([by["model"].valueReference], [by["model"].start])
            s.exitInitializationMode()

        def steps(t0, n):
            t = t0
            for k in range(n):
                if inputs:
                    set_["Real"](inputs, [1e-5 * (1 + k % 3)] * len(inputs))
                s.doStep(t, h)
                t += h
                for typ, vrs in outputs.items():
                    if vrs:
                        get[typ](vrs)
                if arrays:
                    s.getFloat64([v.valueReference for v in arrays] + [0], n_array + 1)
            return t

        names = ("getFMUState", "serializeFMUState", "freeFMUState", "deserializeFMUState", "setFMUState") if v3 \
            else ("getFMUstate", "serializeFMUstate", "freeFMUstate", "deSerializeFMUstate", "setFMUstate")
        get_state, serialize, free_state, deserialize, set_state = (getattr(s, n) for n in names)
        init()
        t = steps(0.0, STEPS)
        state = get_state()
        data = serialize(state)
        free_state(state)
        t_saved = t
        t = steps(t, STEPS)
        state = deserialize(data)
        set_state(state)
        free_state(state)
        steps(t_saved, STEPS)
        # a forged state (correct length and checksum, wrong payload) is refused
        payload = bytearray(data[fuzz_states.HEADER:])
        payload[len(payload) // 2] ^= 0xFF
        forged = fuzz_states.seal(data, bytes(payload))
        buf = ((ctypes.c_uint8 if v3 else ctypes.c_char) * len(forged)).from_buffer_copy(forged)
        st = ctypes.c_void_p()
        r = "OK"
        try:
            raw = s.fmi3DeserializeFMUState if v3 else s.fmi2DeSerializeFMUstate
            raw(s.component, buf, len(forged), ctypes.byref(st))
            free_state(st)
        except FMICallException as e:
            r = e.status
        # a refused set (an unknown value reference)
        try:
            set_["Real"]([10 ** 6], [0.0])
        except FMICallException:
            pass
        s.reset()
        init()
        steps(0.0, STEPS)
        s.terminate()
        s.freeInstance()
        name = ("fmi3/" if v3 else "") + md.coSimulation.modelIdentifier
        log.write(f"{name}: ok (forged state returned {r})\n")
    finally:
        shutil.rmtree(d, ignore_errors=True)


def selftest(path):
    """An importer bug that makes our code write out of bounds: fmi2SerializeFMUstate told that a
    buffer 8 bytes short of the state holds the whole state. Under memcheck this must be reported
    as an invalid write in our frame: it shows that the check sees our code at all."""
    md = read_model_description(path)
    d = extract(path)
    try:
        s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="selftest")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        state = s.getFMUstate()
        n = ctypes.c_size_t()
        s.fmi2SerializedFMUstateSize(s.component, state, ctypes.byref(n))
        libc = ctypes.CDLL(None)
        libc.malloc.restype = ctypes.c_void_p
        buf = libc.malloc(n.value - 8)
        s.fmi2SerializeFMUstate(s.component, state, ctypes.cast(buf, ctypes.POINTER(ctypes.c_char)), n.value)  # the lie
        libc.free.argtypes = [ctypes.c_void_p]
        libc.free(buf)
        s.freeFMUstate(state)
        s.freeInstance()
    finally:
        shutil.rmtree(d, ignore_errors=True)


OURS = ("/binaries/linux64/", "libmujoco")
ALWAYS_FAIL = {"InvalidRead", "InvalidWrite", "InvalidFree", "MismatchedFree", "InvalidJump", "Overlap",
               "InvalidMemPool", "FishyValue"}


def report(xml_path):
    """Prints the verdict on valgrind's XML; returns the number of failing errors."""
    import xml.etree.ElementTree as ET
    root = ET.parse(xml_path).getroot()
    counts, bad = collections.Counter(), []
    for e in root.findall("error"):
        kind = e.findtext("kind")
        frames = e.find("stack").findall("frame") if e.find("stack") is not None else []
        objs = [f.findtext("obj") or "" for f in frames]
        ours = any(any(m in o for m in OURS) for o in objs)
        counts[(kind, "ours" if ours else "elsewhere")] += 1
        if ours or kind in ALWAYS_FAIL:
            where = [f"{(f.findtext('obj') or '?').split('/')[-1]}:{f.findtext('fn') or '?'}" for f in frames[:15]]
            bad.append(f"{kind}: {e.findtext('what') or (e.find('xwhat') is not None and e.find('xwhat').findtext('text'))}\n    "
                       + "\n    ".join(where))
    for (kind, where), n in sorted(counts.items()):
        print(f"  {n:5d} {kind} ({where})")
    for pair in root.findall("suppcounts/pair"):
        print(f"  {int(pair.findtext('count')):5d} suppressed: {pair.findtext('name')}")
    for b in bad:
        print("FAIL " + b)
    print(f"memcheck: {len(bad)} error(s) in our code, at our FFI boundary or corrupting memory; "
          f"{sum(counts.values()) - len(bad)} elsewhere (not ours, listed above)")
    return len(bad)


def main(argv):
    if argv[:1] == ["--report"]:
        return 1 if report(argv[1]) else 0
    if argv[:1] == ["--selftest"]:
        selftest(argv[1])
        return 0
    for p in argv:
        run(p, sys.stdout)
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
