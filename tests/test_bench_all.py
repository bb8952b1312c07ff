"""tests/bench_all.py: the quick run in a child process writes every key of REQUIRED, finite and
positive (plant_rtf, runner_vs_fmpy_ssp and runner_vs_fmpy_master: objects by plant / case),
every ratio with both sides' raw figures, the run's date, commit and cores; and the table in
README.md names the keys such a run gives (and those only --sweeps adds, bench_all.OPTIONAL).
No timing is asserted: the speeds are reported.

About 20-40 s on 2 cores once the bench binaries are built (scripts/setup.sh builds them; on a
checkout without them the child process builds them first, about 2 min more, inside the
timeout).
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import bench_all

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT = 600  # s: the quick run itself takes 20-40 s; the rest is room for a first build


def positive(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def test_quick_run_writes_every_key_and_the_readme_table_names_them(tmp_path):
    out = tmp_path / 'bench.json'
    p = subprocess.run([sys.executable, str(ROOT / 'tests' / 'bench_all.py'), '--quick', '--json', str(out)],
                       cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT)
    assert out.exists(), p.stderr[-3000:]
    j = json.loads(out.read_text())
    assert not j['errors'], j['errors']
    assert p.returncode == 0, f'checks failed: {[k for k, ok in j["checks"].items() if not ok]}\n{p.stderr[-3000:]}'
    assert j['quick'] is True
    bad = {k: bench_all._get(j, k) for k in bench_all.REQUIRED if not positive(bench_all._get(j, k))}
    assert not bad, f'missing, not finite or not positive: {bad}'
    assert set(j['plant_rtf']) == {'piezo_stage', 'scanner_ch4', 'scanner_ch5'}
    assert set(j['runner_vs_fmpy_ssp']) == {'a', 'b', 'c'}
    for obj in ('plant_rtf', 'runner_vs_fmpy_ssp', 'runner_vs_fmpy_master'):
        assert j[obj] and all(positive(v) for v in j[obj].values()), (obj, j[obj])
    # every ratio of the required keys (and every other) with both sides' raw figures
    for k in ('stage_ekf_default_ratio_4ch', 'runner_vs_fmpy_ssp.a', 'runner_vs_fmpy_ssp.b', 'runner_vs_fmpy_ssp.c',
              'runner_vs_fmpy_master.a', 'runner_vs_fmpy_master.b', 'runner_vs_fmpy_master.c',
              'plant_speedup_vs_euler.scanner_ch5'):
        assert k in j['ratios'], k
    for k, r in j['ratios'].items():
        num, den = r['numerator']['value'], r['denominator']['value']
        assert positive(num) and positive(den) and math.isclose(r['value'], num / den, rel_tol=1e-9), (k, r)
    # the plants ran at the cases' communication steps on their MJCF's own timestep
    steps = {k: d['h'] for k, d in j['details']['plant_rtf'].items()}
    assert steps == {'piezo_stage': 1.6e-6, 'scanner_ch4': 2e-6, 'scanner_ch5': 1e-7}
    assert all(d['timestep_param'] == 0 for d in j['details']['plant_rtf'].values())
    assert j['date'] and len(j['git_commit']) == 40 and j['machine']['cores'] >= 1
    # README.md's table: the rows name the keys this run gives (and every required one), each a key of the JSON
    named = bench_all.readme_keys((ROOT / 'README.md').read_text())
    assert named, 'README.md has no bench_all table between its markers'
    assert len(named) == len(set(named))
    assert set(named) - bench_all.OPTIONAL == {row[0] for row in bench_all.table_rows(j)} - bench_all.OPTIONAL
    assert set(bench_all.REQUIRED) <= set(named)
    for k in set(named) - bench_all.OPTIONAL:
        v = bench_all.lookup(j, k)
        assert (math.isfinite(v) if k.startswith(bench_all.SIGNED_PREFIXES) else positive(v)), (k, v)
    # where the runner's time goes: every component of every case's package
    assert {k.split('_')[0] for k in j['runner_profile_us']} == {'a', 'b', 'c'}
