"""Forged serialized FMU states, for every FMU (tests/fuzz_states.py in a child process).

A serialized state's checksum guards against accidents only; these states carry a correct
length and FNV-1a checksum around a forged payload (mutations of real serialized states taken
at several points of a run, and random bytes), each fed to a fresh instance. The FMU must refuse
it with fmi2Error and a message (the instance then steps as before), or accept it and run it
with fmi2OK/fmi2Error statuses: never fmi2Fatal, never a crash, never a hang.

The child writes the index of the case it is running to a progress file; a child that dies
(a signal: a crash) or stops making progress for `STALL_S` seconds (a hang) fails the test with
the case's index and the command that replays it. Seeded and reproducible: CI size
`CASES` per FMU, `pytest --long` 30 times as many."""
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

import fuzz_states

CASES = 3000
SEED = 20261216
STALL_S = 60.0
FUZZER = Path(__file__).with_name("fuzz_states.py")


def _run_child(fmu, cases, seed, tmp_path):
    progress, out = tmp_path / "progress", tmp_path / "summary.json"
    cmd = [sys.executable, str(FUZZER), "--fmu", str(fmu.path), "--seed", str(seed), "--cases", str(cases),
           "--progress", str(progress), "--out", str(out)]
    replay = lambda i: f"python tests/fuzz_states.py --fmu {fmu.path} --seed {seed} --only {i} -v"
    child = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    last, since = None, time.monotonic()
    while child.poll() is None:
        time.sleep(0.2)
        now = progress.read_text().strip() if progress.exists() else None
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since > STALL_S:
            child.kill()
            child.wait()
            pytest.fail(f"{fmu.identifier}: case {last} did not finish in {STALL_S:.0f} s (a hang); replay: {replay(last)}")
    err = child.stderr.read()
    if child.returncode < 0:
        case = progress.read_text().strip() if progress.exists() else "?"
        pytest.fail(f"{fmu.identifier}: the child died of signal {-child.returncode} in case {case} (a crash); "
                    f"replay: {replay(case)}\n{err[-2000:]}")
    summary = json.loads(out.read_text())
    if "violation" in summary:
        v = summary["violation"]
        pytest.fail(f"{fmu.identifier}: case {v['case']} ({v['what']}): {v['message']}\nreplay: {replay(v['case'])}")
    assert child.returncode == 0, err[-2000:]
    return summary


def test_forged_states_are_refused_or_run(fmu, fuzz_scale, tmp_path):
    cases = CASES * fuzz_scale
    s = _run_child(fmu, cases, SEED, tmp_path)
    assert s["cases"] == cases
    outcomes = s["outcomes"]
    refused = sum(n for k, n in outcomes.items() if k.startswith("refused"))
    accepted = cases - refused
    # both sides were exercised: most forgeries are refused, and the harmless ones (a value
    # changed within its range) run
    assert refused > cases // 4 and accepted > cases // 50, outcomes
    assert set(s["mutations"]) >= set(fuzz_states.MUTATIONS) | {"random_bytes", "random_payload"}, s["mutations"]
    print(f"\n{fmu.identifier}: {cases} forged states: {outcomes}; longest fmi2DoStep "
          f"{s['longest_step_s'] * 1e3:.2f} ms (h = {s['longest_step_h']:g} s), {s['wall_s']:.1f} s")
