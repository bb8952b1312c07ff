"""Forged serialized FMU states, fed to fresh instances of one FMU (the child process of the
state fuzz test, `tests/test_fuzz_states.py`; also a command for long runs).

A serialized state is a 36-byte header (magic, format version, interface hash, payload length,
FNV-1a checksum) and a bincode payload. A checksum guards against accidents only, so every
forged state here carries a *correct* length and checksum: what is tested is the FMU's semantic
validation of the payload, which is untrusted input.

Each case `i` of a run is a pure function of (seed, i): one of several real serialized states
of the FMU (taken at different points of a run: before initialisation, right after it, after a
few steps, after many) mutated by one to three of the mutations below, or random bytes (with or
without a valid header). For each case a fresh instance is initialised, the bytes go to
fmi2DeSerializeFMUstate, an accepted state to fmi2SetFMUstate, and an accepted state is stepped
(valid steps at its own time, one of them long) and its outputs read. Allowed outcomes: refused
with fmi2Error (the instance then still steps normally), or accepted and run with fmi2OK /
fmi2Error statuses. Not allowed: fmi2Fatal, any other status, a crash, a hang.

Before a case starts its index is written to the progress file (flushed), so a parent that sees
the process die or stall knows which case did it; `--only I` replays one case.

    python tests/fuzz_states.py --fmu build/fmus/AmdmCircuit.fmu --seed 1 --cases 2000 --out r.json
    python tests/fuzz_states.py --fmu build/fmus/AmdmCircuit.fmu --seed 1 --only 137 -v
"""
from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import random
import struct
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fmi2_ctypes as F  # noqa: E402
from fmi2_ctypes import ERROR, FATAL, OK  # noqa: E402

HEADER = 36
SPECIAL_U64 = [0, 1, 2, 7, 255, 2**16, 2**31 - 1, 2**31, 2**32 - 1, 2**32, 2**40, 2**53, 2**62,
               2**63 - 1, 2**63, 2**64 - 2, 2**64 - 1]
SPECIAL_F64 = [0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 5e-324, -5e-324, 1e300, -1e300, 1.7976931348623157e308,
               float("nan"), float("inf"), float("-inf"), 1e9, -1e9, 1e-9, 2.0**53, -2.0**63]
MUTATIONS = ("bit_flip", "byte_set", "word_special_u64", "word_special_f64", "length_like", "f64_scale",
             "truncate", "extend", "delete_slice", "duplicate_slice", "i32_special", "bool_byte")


def fnv64(b: bytes) -> int:
    h = 0xcbf29ce484222325
    for x in b:
        h = ((h ^ x) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


def seal(header: bytes, payload: bytes) -> bytes:
    """A serialized state with the header of `header` and a correct length and checksum."""
    return header[:20] + struct.pack("<Q", len(payload)) + struct.pack("<Q", fnv64(payload)) + payload


def model_offset(payload) -> int:
    """Where the model's bincode starts: after the core snapshot (a u64 length, its bytes)."""
    if len(payload) < 8:
        return 0
    core = struct.unpack_from("<Q", payload, 0)[0]
    return 8 + core if 8 + core <= len(payload) else 0


def mutate(payload: bytearray, rng: random.Random, kind: str) -> bytearray:
    n = len(payload)
    base = model_offset(payload)
    if n == 0:
        return bytearray(rng.randbytes(rng.randrange(1, 64)))
    at = rng.randrange(n)
    if kind == "bit_flip":
        for _ in range(rng.randrange(1, 4)):
            i = rng.randrange(n)
            payload[i] ^= 1 << rng.randrange(8)
    elif kind == "byte_set":
        payload[at] = rng.choice([0, 1, 0x7F, 0x80, 0xFF, rng.randrange(256)])
    elif kind in ("word_special_u64", "word_special_f64"):
        at = min(at, max(0, n - 8))
        if rng.random() < 0.7 and at >= base:
            at -= (at - base) % 8  # bincode fixint fields are mostly 8 bytes: often aligned within the model
        word = (struct.pack("<Q", rng.choice(SPECIAL_U64)) if kind == "word_special_u64"
                else struct.pack("<d", rng.choice(SPECIAL_F64)))
        payload[at:at + 8] = word[: n - at]
    elif kind == "length_like":
        # u64 words whose value could be a length, an index or a counter: change them
        cands = [i for i in range(0, n - 7) if 0 < struct.unpack_from("<Q", payload, i)[0] <= 4 * n + 64]
        if cands:
            i = rng.choice(cands)
            v = struct.unpack_from("<Q", payload, i)[0]
            new = rng.choice([v + 1, v - 1, v * 2, v + 1000, 2**32 + v, 2**40, 2**63, 2**64 - 1, 0])
            struct.pack_into("<Q", payload, i, new % 2**64)
    elif kind == "f64_scale":
        cands = [i for i in range(base, n - 7)
                 if math.isfinite(x := struct.unpack_from("<d", payload, i)[0]) and 1e-30 < abs(x) < 1e30]
        if cands:
            i = rng.choice(cands)
            x = struct.unpack_from("<d", payload, i)[0]
            struct.pack_into("<d", payload, i, x * rng.choice([-1.0, 1 + 1e-12, 1.001, 2.0, 1e6, 1e-6, 1e12]))
    elif kind == "truncate":
        del payload[rng.randrange(n):]
    elif kind == "extend":
        payload += rng.randbytes(rng.randrange(1, 65))
    elif kind == "delete_slice":
        del payload[at:at + rng.randrange(1, 33)]
    elif kind == "duplicate_slice":
        k = rng.randrange(1, 33)
        payload[at:at] = payload[at:at + k]
    elif kind == "i32_special":
        at = min(at, max(0, n - 4))
        word = struct.pack("<i", rng.choice([0, -1, 1, 2, 3, 99, 2**31 - 1, -2**31]))
        payload[at:at + 4] = word[: n - at]
    elif kind == "bool_byte":
        cands = [i for i in range(n) if payload[i] in (0, 1)]
        if cands:
            payload[rng.choice(cands)] = rng.choice([2, 3, 0x80, 0xFF])
    return payload


class Target:
    """One FMU, its base states, and fresh instances to feed."""

    def __init__(self, fmu_path, workdir):
        self.fmu = F.FMU(fmu_path, workdir)
        self.base = self._base_states()

    def fresh(self, variant=13):
        inst = self.fmu.instantiate("fuzz")
        F.initialize(inst, self.fmu, variant)
        return inst

    def _base_states(self):
        fmu, out = self.fmu, []
        for label, steps in (("instantiated", None), ("initialized", 0), ("few", 7), ("many", 600)):
            inst = fmu.instantiate("base")
            if steps is None:
                assert inst.setup(0.0) == OK
            else:
                F.initialize(inst, fmu, 13)
                if steps:
                    F.Runner(fmu, 13, steps).run(inst, 0, steps)
            s, st = inst.get_state()
            assert s == OK, inst.logger.dump()
            s, data = inst.serialize(st)
            assert s == OK, inst.logger.dump()
            inst.free_state(st)
            inst.free()
            out.append((label, data))
        return out

    def forged(self, seed: int, i: int) -> tuple[str, bytes]:
        """Case i of the run with `seed`: (description, bytes)."""
        rng = random.Random(f"{seed}:{i}")
        r = rng.random()
        label, data = rng.choice(self.base)
        if r < 0.04:
            return "random_bytes", rng.randbytes(rng.randrange(0, 2 * len(data)))
        if r < 0.10:
            return f"{label}: random_payload", seal(data, rng.randbytes(rng.randrange(0, 2 * len(data))))
        payload = bytearray(data[HEADER:])
        kinds = [rng.choice(MUTATIONS) for _ in range(rng.choice([1, 1, 1, 2, 3]))]
        for k in kinds:
            payload = mutate(payload, rng, k)
        return f"{label}: {'+'.join(kinds)}", seal(data, bytes(payload))


def run_case(target: Target, forged: bytes, stats: dict, verbose=False) -> str:
    """Feeds one forged state to a fresh instance; returns the outcome; raises on a violation."""
    fmu = target.fmu
    inst = target.fresh()
    try:
        s, p = inst.deserialize(forged)
        if s != OK:
            if s != ERROR:
                raise AssertionError(f"fmi2DeSerializeFMUstate returned {s}")
            if not inst.logger.find("fmi2DeSerializeFMUstate", status=ERROR):
                raise AssertionError("a refused state without an error message")
            outcome = "refused_deserialize"
        else:
            s = inst.set_state(p)
            if s not in (OK, ERROR):
                raise AssertionError(f"fmi2SetFMUstate returned {s}\n{inst.logger.dump()}")
            outcome = "refused_set" if s == ERROR else "accepted"
            inst.free_state(p)
        if verbose:
            print(outcome, inst.logger.dump(3))
        # the instance goes on: with the accepted state, or (refused) as it was
        st, t = inst.time()
        if st != OK:
            # a state of before initialisation (no time status there): initialise it now
            for name, call in (("fmi2SetupExperiment", lambda: inst.setup(0.0)), ("fmi2EnterInitializationMode", inst.enter),
                               ("fmi2ExitInitializationMode", inst.exit)):
                s = call()
                if s not in (OK, ERROR):
                    raise AssertionError(f"{name} returned {s} after {outcome}\n{inst.logger.dump()}")
            st, t = inst.time()
            if st != OK:
                return outcome + "_not_initialisable"
        statuses = []
        for h in (fmu.h, fmu.h, 50 * fmu.h, fmu.h):
            t0 = time.perf_counter()
            s = inst.do_step(t, h)
            dt = time.perf_counter() - t0
            if dt > stats["longest_step_s"]:
                stats["longest_step_s"], stats["longest_step_h"] = dt, h
                stats["longest_step_case"] = stats.get("case")
            if s not in (OK, ERROR):
                raise AssertionError(f"fmi2DoStep returned {s} after {outcome}\n{inst.logger.dump()}")
            statuses.append(s)
            if s != OK:
                break
            t += h
            for kind, vs in fmu.outputs.items():
                if vs:
                    g, _ = inst.get(kind, [v.vr for v in vs])
                    if g not in (OK, ERROR):
                        raise AssertionError(f"fmi2Get{kind} returned {g}")
        if outcome.startswith("refused") and statuses[0] != OK:
            raise AssertionError(f"the instance no longer steps after a refused state\n{inst.logger.dump()}")
        if outcome == "accepted" and any(s != OK for s in statuses):
            outcome = "accepted_then_step_refused"
        return outcome
    finally:
        inst.free()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", required=True)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cases", type=int, default=1000)
    ap.add_argument("--first", type=int, default=0, help="index of the first case (resume after a failure)")
    ap.add_argument("--only", type=int, help="replay one case")
    ap.add_argument("--progress", help="file that holds the index of the case being run")
    ap.add_argument("--out", help="JSON summary")
    ap.add_argument("-v", "--verbose", action="store_true")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        target = Target(a.fmu, Path(tmp) / "x")
        stats = {"fmu": target.fmu.identifier, "seed": a.seed, "cases": 0, "outcomes": {},
                 "mutations": {}, "longest_step_s": 0.0, "longest_step_h": None,
                 "base_states": {lbl: len(d) for lbl, d in target.base}}
        idx = [a.only] if a.only is not None else range(a.first, a.first + a.cases)
        progress = open(a.progress, "w") if a.progress else None
        t_start = time.perf_counter()
        for i in idx:
            desc, data = target.forged(a.seed, i)
            if progress:
                progress.seek(0)
                progress.write(f"{i:12d}\n")
                progress.flush()
            if a.verbose:
                print(f"case {i}: {desc} ({len(data)} bytes)")
            stats["case"] = i
            try:
                outcome = run_case(target, data, stats, a.verbose)
            except AssertionError as e:
                print(f"case {i} ({desc}): {e}", file=sys.stderr)
                stats["violation"] = {"case": i, "what": desc, "message": str(e)}
                break
            stats["cases"] += 1
            stats["outcomes"][outcome] = stats["outcomes"].get(outcome, 0) + 1
            for k in desc.split(": ", 1)[-1].split("+"):
                stats["mutations"][k] = stats["mutations"].get(k, 0) + 1
        stats["wall_s"] = time.perf_counter() - t_start
        stats.pop("case", None)
        if progress:
            progress.seek(0)
            progress.write("done\n")
            progress.close()
    text = json.dumps(stats, indent=1)
    if a.out:
        Path(a.out).write_text(text)
    else:
        print(text)
    return 1 if "violation" in stats else 0


if __name__ == "__main__":
    sys.exit(main())
