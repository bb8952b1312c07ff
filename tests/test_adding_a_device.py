"""docs/ADDING_A_DEVICE.md lists the parts a device has; this test holds every MJCF folder, every
registered FMU and every case to that list, so a part left out fails here, naming it.

The FMU list is the registries' (`fmu-tool list`, `fmu-tool devices`), never kept by hand."""
import importlib
import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "target" / "release" / "fmu-tool"
DOC = (ROOT / "docs" / "ADDING_A_DEVICE.md").read_text(encoding="utf-8")
MJCF = sorted(p for p in (ROOT / "mjcf").iterdir() if p.is_dir())
CASES = sorted(p for p in (ROOT / "python" / "memscosim").iterdir() if p.is_dir() and re.fullmatch(r"case_[a-z]", p.name))


def _tool(*args):
    if not TOOL.exists():
        pytest.fail(f"{TOOL} missing: run ./run setup")
    return subprocess.run([str(TOOL), *args], check=True, capture_output=True, text=True).stdout.split("\n")


def _fmus():
    """(Id, crate) of every registered FMU."""
    return [tuple(line.split()[::2]) for line in _tool("list") if line.strip()]


def test_the_document_names_the_parts_this_test_checks():
    for part in ("<device>.xml", "scene.xml", "README.md", "## Equations", "## Parameters", "devices()", "REGISTRY",
                 "DOCUMENTATION", "modelDescription/<Id>.xml", "modelDescription/fmi3/<Id>.xml", "table of FMUs", "tests/test_<fmu>.py", "cosim.py",
                 "ident.py", "report.py", "CASE", "SYSTEMS", "CASES", "DEVICES", "METRICS", "pipeline(quick)"):
        assert part in DOC, f"docs/ADDING_A_DEVICE.md no longer mentions {part}: update this test with it"


@pytest.mark.parametrize("folder", MJCF, ids=[p.name for p in MJCF])
def test_an_mjcf_folder_has_its_parts_and_a_plant_carries_it(folder):
    d = folder.name
    for f in (f"{d}.xml", "scene.xml", "README.md"):
        assert (folder / f).is_file(), f"mjcf/{d}/ has no {f}"
    scene = (folder / "scene.xml").read_text(encoding="utf-8")
    assert re.search(r'<include\s+file="' + re.escape(f"{d}.xml") + '"', scene), f"mjcf/{d}/scene.xml does not include {d}.xml"
    readme = (folder / "README.md").read_text(encoding="utf-8")
    for h in ("## Equations", "## Parameters"):
        assert re.search(r"^" + re.escape(h), readme, re.M), f"mjcf/{d}/README.md has no section {h}"
    assert re.search(r"^## Fabrication tolerances", readme, re.M) and "<!-- tolerances: generated" in readme, \
        f"mjcf/{d}/README.md has no generated fabrication-tolerance table (mems-core/src/device.rs, DEVICES)"
    carried = {line.split()[1] for line in _tool("devices") if line.strip()}
    assert d in carried, f"mjcf/{d}/ is carried by no plant FMU (devices() of plant-models/src/fmus/mod.rs)"


def _fmu_ids():
    try:
        return _fmus()
    except Exception:  # noqa: BLE001 - reported by the test itself
        return [("fmu-tool-missing", "")]


@pytest.mark.parametrize("ident, crate", _fmu_ids(), ids=[i for i, _ in _fmu_ids()])
def test_a_registered_fmu_has_its_parts(ident, crate):
    assert (ROOT / "modelDescription" / f"{ident}.xml").is_file(), f"modelDescription/{ident}.xml missing (fmu-tool md)"
    assert (ROOT / "modelDescription" / "fmi3" / f"{ident}.xml").is_file(), \
        f"modelDescription/fmi3/{ident}.xml missing (fmu-tool md)"
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    row = re.search(r"^\| `" + re.escape(ident) + r"` \|.*\]\(([^)]+\.md)\) \| \[[^]]+\]\(([^)]+\.rs)\) \|$", readme, re.M)
    assert row, f"the README's table of FMUs has no row for {ident}"
    md, rs = ROOT / row.group(1), ROOT / row.group(2)
    assert md.is_file() and rs.is_file() and md.parent == rs.parent, f"{ident}: documentation and code not beside each other"
    assert rs.parts[-4] == crate, f"{ident}: its code {rs} is not in the crate that registers it ({crate})"
    mod = (rs.parent / "mod.rs").read_text(encoding="utf-8")
    assert f"pub mod {rs.stem};" in mod, f"{rs.parent / 'mod.rs'} does not declare {rs.stem}"
    tests = [p for p in (ROOT / "tests").glob("test_*.py") if ident in p.read_text(encoding="utf-8")
             and p.name not in ("test_adding_a_device.py",)]
    assert tests, f"no tests/test_*.py names {ident} (its physics against an independent reference)"


@pytest.mark.parametrize("folder", CASES, ids=[p.name for p in CASES])
def test_a_case_has_its_parts_and_is_in_the_report_and_the_ssp_systems(folder):
    for f in ("__init__.py", "cosim.py", "ident.py", "report.py"):
        assert (folder / f).is_file(), f"python/memscosim/{folder.name}/ has no {f}"
    import sys
    sys.path.insert(0, str(ROOT / "python"))
    case = importlib.import_module(f"memscosim.{folder.name}").CASE
    from memscosim import report, ssp
    from memscosim.case import Case
    assert isinstance(case, Case), f"memscosim.{folder.name}.CASE is not a memscosim.case.Case"
    assert case.name == folder.name[-1] and case.sections, f"{folder.name}: CASE.name / sections"
    assert case in report.CASES, f"{folder.name} is not in report.CASES"
    assert case.name in ssp.SYSTEMS, f"{folder.name} has no entry in ssp.SYSTEMS"
    assert os.path.isfile(folder / "report.py")
    rep = importlib.import_module(f"memscosim.{folder.name}.report")
    assert callable(getattr(rep, "pipeline", None)), f"{folder.name}/report.py has no pipeline(quick)"
    assert rep.METRICS and all(len(m) == 3 for m in rep.METRICS), f"{folder.name}/report.py: METRICS"
