"""A third importer written by others: the FMU Manipulation Toolbox's `fmucontainer` (a C
co-simulation container) built from one of our SSP packages, run by fmpy.

`fmucontainer` reads an SSP package's components and connections itself, but not its parameter
set (`.ssv`); its JSON description has start values. So the container is described in JSON from
the package itself: every component of the SSD (its FMU from the package's `resources/`, copied
as `<component>.fmu` so that the container's embedded names are our component names), every
connection as a link, every `.ssv` entry as a start value, and every recorded connector
exposed as a container output `<component>.<variable>`.

    python -m memscosim.container build/ssp/case_b.ssp --out build/container   -> case_b_container.fmu

The toolbox's container steps all embedded FMUs with the inputs of the previous communication
point and copies outputs to inputs after the step (its default, parallel schedule): every
connection is one step late, as in fmpy.ssp's Jacobi loop (the runner's `--master jacobi`).
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile

import numpy as np

from . import ssp as _ssp

SSD = {'ssd': 'http://ssp-standard.org/SSP1/SystemStructureDescription',
       'ssc': 'http://ssp-standard.org/SSP1/SystemStructureCommon'}


def describe(ssp_path):
    """(components [(name, fmu resource)], connections [(a, b)], outputs [(comp, var)], step)."""
    with zipfile.ZipFile(ssp_path) as z:
        root = ET.fromstring(z.read('SystemStructure.ssd'))
    sys_ = root.find('ssd:System', SSD)
    comps, outputs = [], []
    for c in sys_.find('ssd:Elements', SSD).findall('ssd:Component', SSD):
        comps.append((c.get('name'), c.get('source')))
        for con in c.find('ssd:Connectors', SSD).findall('ssd:Connector', SSD):
            if con.get('kind') == 'output':
                outputs.append((c.get('name'), con.get('name')))
    conns = [(f"{x.get('startElement')}.{x.get('startConnector')}", f"{x.get('endElement')}.{x.get('endConnector')}")
             for x in sys_.find('ssd:Connections', SSD).findall('ssd:Connection', SSD)]
    master = root.find('.//{urn:memscosim:master}Master')
    return comps, conns, outputs, float(master.get('stepSize'))


def _start(v):
    if isinstance(v, bool):
        return 'true' if v else 'false'
    return repr(v) if isinstance(v, float) else str(v)


def build(ssp_path, out_dir, name=None, step=None):
    """Builds `<out_dir>/<name>.fmu` with fmucontainer; returns (path, the container's outputs
    as {container output name: 'component.variable'})."""
    comps, conns, outputs, h = describe(ssp_path)
    step = step or h
    name = name or os.path.splitext(os.path.basename(ssp_path))[0] + '_container'
    os.makedirs(out_dir, exist_ok=True)
    work = tempfile.mkdtemp(dir=out_dir)
    try:
        with zipfile.ZipFile(ssp_path) as z:
            for comp, src in comps:
                with open(os.path.join(work, f'{comp}.fmu'), 'wb') as fh:
                    fh.write(z.read(src))
        params = _ssp.parameters(ssp_path)
        desc = {
            'name': f'{name}.fmu', 'step_size': step, 'mt': False, 'sequential': False,
            'auto_link': False, 'auto_input': False, 'auto_output': False, 'auto_parameter': False,
            'fmu': [f'{c}.fmu' for c, _ in comps],
            'link': [[f'{a.split(".", 1)[0]}.fmu', a.split('.', 1)[1], f'{b.split(".", 1)[0]}.fmu', b.split('.', 1)[1]]
                     for a, b in conns],
            # exposed under their own names: `<component>.<variable>` is what the container
            # already calls the local copy of a linked output
            'output': [[f'{c}.fmu', v, f'out_{c}_{v}'] for c, v in outputs],
            'start': [[f'{k.split(".", 1)[0]}.fmu', k.split('.', 1)[1], _start(v)] for k, v in params.items()],
        }
        jpath = os.path.join(work, f'{name}.json')
        with open(jpath, 'w') as fh:
            json.dump(desc, fh, indent=1)
        tool = os.path.join(os.path.dirname(sys.executable), 'fmucontainer')
        p = subprocess.run([tool, '-container', os.path.basename(jpath), '-fmu-directory', work],
                           cwd=work, capture_output=True, text=True)
        built = os.path.join(work, f'{name}.fmu')
        if p.returncode != 0 or not os.path.exists(built):
            raise RuntimeError(f'fmucontainer failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}')
        dst = os.path.join(out_dir, f'{name}.fmu')
        shutil.move(built, dst)
        shutil.copy(jpath, os.path.join(out_dir, f'{name}.json'))
        return dst, {f'out_{c}_{v}': f'{c}.{v}' for c, v in outputs}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def simulate(container_fmu, names, stop_time, step):
    """fmpy runs the container; returns {'component.variable': array} and 'time'."""
    from fmpy import simulate_fmu
    res = simulate_fmu(container_fmu, stop_time=stop_time, step_size=step, output_interval=step,
                       fmi_type='CoSimulation', output=list(names))
    out = {names.get(n, n): np.ascontiguousarray(res[n], dtype=np.float64) for n in res.dtype.names}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('ssp')
    ap.add_argument('--out', default=os.path.join(_ssp.ROOT, 'build', 'container'))
    a = ap.parse_args(argv)
    path, _ = build(a.ssp, a.out)
    print(path)


if __name__ == '__main__':
    main()
