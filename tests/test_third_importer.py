"""A third importer written by others: the FMU Manipulation Toolbox 2.0 (Renault's
fmu-manipulation-toolbox on PyPI).

- `fmutool -input X.fmu -check` (its generic and semantic FMI 2.0 checks) on every FMU: no error.
- `fmucontainer` builds one C co-simulation container FMU from each case's SSP package (the
  package's components, connections and parameter set: memscosim.container), and fmpy runs it.
  The container's default schedule is parallel: every embedded FMU steps with the inputs of the
  previous communication point, outputs are copied after the step, and in initialisation mode the
  outputs are propagated once into the inputs. The runner's `parallel` master is that schedule,
  so the container's results must be the runner's bit for bit, every recorded connector of every
  case. Against the runner's own `spec` master (SPEC §2: the algebraic sensing circuits are
  evaluated at t_k before anyone steps) the truth — drive and plant — is the same bits too; where a
  feedthrough circuit feeds an estimator (cases A and B) the container hands the estimator the
  circuit's output one step late, so the estimate differs by at most the change of the signal
  over one step: |Δθ̂| ≤ 2·ω·h·max|θ̂| with ω the tracked mode (the test's tolerance). Case C has no
  feedthrough component: there the two schedules are the same algorithm and the bits agree.
"""
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from memscosim.case_a import cosim as cc
from memscosim import container, runner, ssp

FMUTOOL = Path(sys.executable).with_name("fmutool")
# (stop time, mode the estimator tracks [rad/s]): about 300-2000 communication steps each
RUNS = {"a": (2e-3, 2 * math.pi * 1714.5), "b": (4e-3, 2 * math.pi * 624.6), "c": (2e-4, 2 * math.pi * 15.55e3)}


def test_fmutool_check_reports_no_error(fmu):
    p = subprocess.run([str(FMUTOOL), "-input", str(fmu.path), "-check"], capture_output=True, text=True, timeout=300)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out
    assert "compliant with FMI-2.0" in out and "No semantic error" in out, out
    bad = [line for line in out.splitlines() if "ERROR" in line or "WARNING" in line]
    assert not bad, "\n".join(bad)


@pytest.fixture(scope="module")
def packages(tmp_path_factory):
    d = tmp_path_factory.mktemp("container")
    pf = d / "case_a_params_test.json"
    pf.write_text(json.dumps(dict(cc.NOMINAL_ESTIMATOR, Q=0.5, R=1e-8)))
    systems = {"a": ssp.SYSTEMS["a"](params_file=str(pf)), "b": ssp.SYSTEMS["b"](estimator={}),
               "c": ssp.SYSTEMS["c"](estimator={})}
    return d, {c: (ssp.write(s, out_dir=str(d)), s) for c, s in systems.items()}


@pytest.mark.parametrize("case", sorted(RUNS))
def test_container_gives_the_runners_results(packages, case):
    d, pk = packages
    path, system = pk[case]
    stop, omega = RUNS[case]
    h = system["step"]
    fmu, names = container.build(path, str(d / f"out_{case}"))
    res = container.simulate(fmu, names, stop, h)
    n = len(res["time"]) - 1  # the container's first row is t0 (after initialisation)
    par, summary = runner.run(path, stop_time=stop, master="parallel")
    assert summary["steps"] == n
    for name in names.values():
        got, want = res[name][1:], par[name]
        assert got.tobytes() == want.tobytes(), (
            f"case {case}: {name} differs between the container and the runner's parallel master, first at row "
            f"{int(np.argmax(got != want))}: {got[np.argmax(got != want)]!r} vs {want[np.argmax(got != want)]!r}")
    spec, _ = runner.run(path, stop_time=stop, master="spec")
    truth = [k for k in names.values() if k.split(".")[0] in ("drive", "plant")]
    for name in truth:
        assert res[name][1:].tobytes() == spec[name].tobytes(), f"case {case}: the truth {name} differs from spec"
    est = res["estimator.theta"][1:]
    diff = float(np.max(np.abs(est - spec["estimator.theta"])))
    tol = 2 * omega * h * float(np.max(np.abs(spec["estimator.theta"])))
    print(f"\ncase {case}: container = runner parallel bit for bit ({len(names)} connectors, {n} steps); "
          f"vs spec: truth identical, |dtheta_est| {diff:.3g} rad (tolerance {tol:.3g} rad)")
    if not system["feedthrough"]:
        assert diff == 0.0, f"case {case} has no feedthrough component: spec and the container must agree"
    assert diff <= tol, f"case {case}: the estimate differs by {diff} rad from spec (tolerance {tol})"
