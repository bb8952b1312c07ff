"""The short fmpy run of every FMU that scripts/memcheck.sh runs under valgrind memcheck.

For each FMU (fmpy's FMU2Slave, so the calls come from the importer our users run): instantiate,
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
import os
import shutil
import sys
import tempfile

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fuzz_states  # noqa: E402

STEPS = 20


def run(path, log):
    md = read_model_description(path)
    d = extract(path)
    try:
        Ts = next((float(v.start) for v in md.modelVariables if v.name == "Ts"), None)
        h = Ts or 1e-5
        s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="memcheck")
        s.instantiate(loggingOn=False, callbacks=None)
        by = {v.name: v for v in md.modelVariables}
        inputs = [v.valueReference for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        outputs = {t: [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == t]
                   for t in ("Real", "Integer", "Boolean")}

        def init():
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            if "seed" in by:
                s.setInteger([by["seed"].valueReference], [3])
            if "noise_sigma" in by:
                s.setReal([by["noise_sigma"].valueReference], [1e-4])
            if "model" in by and by["model"].type == "String":
                s.setString([by["model"].valueReference], [by["model"].start])
            s.exitInitializationMode()

        def steps(t0, n):
            t = t0
            for k in range(n):
                if inputs:
                    s.setReal(inputs, [1e-5 * (1 + k % 3)] * len(inputs))
                s.doStep(t, h)
                t += h
                for typ, vrs in outputs.items():
                    if vrs:
                        getattr(s, "get" + typ)(vrs)
            return t

        init()
        t = steps(0.0, STEPS)
        state = s.getFMUstate()
        data = s.serializeFMUstate(state)
        s.freeFMUstate(state)
        t_saved = t
        t = steps(t, STEPS)
        state = s.deSerializeFMUstate(data)
        s.setFMUstate(state)
        s.freeFMUstate(state)
        steps(t_saved, STEPS)
        # a forged state (correct length and checksum, wrong payload) is refused
        payload = bytearray(data[fuzz_states.HEADER:])
        payload[len(payload) // 2] ^= 0xFF
        forged = fuzz_states.seal(data, bytes(payload))
        buf = (ctypes.c_char * len(forged)).from_buffer_copy(forged)
        st = ctypes.c_void_p()
        r = "OK"
        try:
            s.fmi2DeSerializeFMUstate(s.component, buf, len(forged), ctypes.byref(st))
            s.freeFMUstate(st)
        except FMICallException as e:
            r = e.status
        # a refused set (an unknown value reference)
        try:
            s.setReal([10 ** 6], [0.0])
        except FMICallException:
            pass
        s.reset()
        init()
        steps(0.0, STEPS)
        s.terminate()
        s.freeInstance()
        log.write(f"{md.coSimulation.modelIdentifier}: ok (forged state returned {r})\n")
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
