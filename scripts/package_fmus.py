"""Zips staged FMU folders (from `fmu-tool stage`) into <out>/<Id>.fmu.

usage: package_fmus.py <staging dir> <out dir>
Each archive holds modelDescription.xml, binaries/linux64/<Id>.so and whatever the staging
folder has besides (resources/, documentation/). Timestamps are fixed so that the same inputs
give byte-identical archives (a second set-up run changes nothing).
"""
import os
import sys
import zipfile

FIXED = (2026, 1, 1, 0, 0, 0)


def pack(src: str, dst: str) -> None:
    tmp = dst + '.tmp'
    with zipfile.ZipFile(tmp, 'w', zipfile.ZIP_DEFLATED) as z:
        for root, dirs, files in os.walk(src):
            dirs.sort()
            rel_root = os.path.relpath(root, src)
            if rel_root != '.' and not files and not dirs:
                info = zipfile.ZipInfo(rel_root.replace(os.sep, '/') + '/', FIXED)
                z.writestr(info, b'')
            for f in sorted(files):
                path = os.path.join(root, f)
                arc = os.path.relpath(path, src).replace(os.sep, '/')
                info = zipfile.ZipInfo(arc, FIXED)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = (0o755 if f.endswith('.so') else 0o644) << 16
                with open(path, 'rb') as fh:
                    z.writestr(info, fh.read())
    os.replace(tmp, dst)


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    staging, out = sys.argv[1], sys.argv[2]
    os.makedirs(out, exist_ok=True)
    for ident in sorted(os.listdir(staging)):
        src = os.path.join(staging, ident)
        if os.path.isfile(os.path.join(src, 'modelDescription.xml')):
            pack(src, os.path.join(out, ident + '.fmu'))
            print(f'packaged {os.path.join(out, ident + ".fmu")}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
