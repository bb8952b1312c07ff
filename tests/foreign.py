"""Foreign devices for the tests of `./run identify` / `record`: a copy of one of our plant FMUs
whose MJCF joint has its stiffness and damping scaled (a user's own MJCF inside our FMU)."""
import re
import zipfile

from memscosim import fmu_path


def scaled_joint(ident, mjcf, dst, stiff, damp, joint=None):
    """`ident`.fmu copied to `dst` with the joint of `mjcf` (the file name inside the FMU, e.g.
    'scanner_ch4.xml'; `joint`: its name, or None for the file's first joint with stiffness and
    damping) scaled by `stiff` and `damp`. Returns the path as a string."""
    name = r'name="%s"[^>]*?' % re.escape(joint) if joint else ''
    pat = re.compile(name + r'stiffness="([0-9.e+-]+)" damping="([0-9.e+-]+)"')
    found = False
    with zipfile.ZipFile(fmu_path(ident)) as zin, zipfile.ZipFile(dst, 'w', zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename.endswith('/' + mjcf):
                text = data.decode()
                m = pat.search(text)
                k, b = float(m.group(1)), float(m.group(2))
                old = f'stiffness="{m.group(1)}" damping="{m.group(2)}"'
                text = text.replace(m.group(0), m.group(0).replace(old, f'stiffness="{k * stiff!r}" damping="{b * damp!r}"'))
                data, found = text.encode(), True
            zout.writestr(item, data)
    assert found, f'{ident}.fmu holds no {mjcf}'
    return str(dst)
