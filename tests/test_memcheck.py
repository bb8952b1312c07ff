"""valgrind memcheck of every FMU, FMI 2.0 and FMI 3.0, driven by fmpy (scripts/memcheck.sh, tests/memcheck_run.py):
no invalid read, write or free anywhere and no error with a frame of ours (an FMU's shared object,
libmujoco) in a short run of each FMU that exercises instantiation, steps, values, FMU state
get/set/serialize/deserialize, a forged state, a refused set, reset and free. The self-test shows
that the check sees our code: an importer that overstates a buffer's size to
fmi2SerializeFMUstate makes our code write out of bounds, and memcheck must say so."""
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "memcheck.sh"

pytestmark = pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed (scripts/setup.sh installs it)")


def _run(*args):
    return subprocess.run([str(SCRIPT), *args], cwd=ROOT, capture_output=True, text=True, timeout=1800)


def test_every_fmu_is_clean_under_memcheck(fmu_paths):
    p = _run()
    print("\n" + p.stdout)
    assert p.returncode == 0, p.stdout + p.stderr
    for path in fmu_paths:
        for name in (Path(path).stem, f"fmi3/{Path(path).stem}"):  # both versions of every FMU
            assert f"ran {name}: ok" in p.stdout, f"{name} was not run under memcheck\n{p.stdout}"
    assert "0 error(s) in our code" in p.stdout


def test_memcheck_sees_an_out_of_bounds_write_in_our_code():
    p = _run("--selftest")
    assert p.returncode != 0, "the deliberate out-of-bounds write went unnoticed\n" + p.stdout
    assert "FAIL InvalidWrite" in p.stdout and "fmi2SerializeFMUstate" in p.stdout, p.stdout
