"""Zips staged FMU folders (from `fmu-tool stage`) into <out>/<Id>.fmu, with their documentation.

usage: package_fmus.py <staging dir> <out dir>
The FMI 2.0 FMUs of <staging>/<Id>/ become <out>/<Id>.fmu, the FMI 3.0 ones of <staging>/fmi3/<Id>/
<out>/fmi3/<Id>.fmu. Each archive holds modelDescription.xml, binaries/linux64/<Id>.so, whatever the staging folder
has besides (resources/, documentation/description.md) and documentation/index.html, generated
here - never hand-written - from two sources of truth: the FMU's documentation file beside its
code (staged as documentation/description.md by `fmu-tool stage`, first line `# <Id> (<role>)`:
purpose, equations, parameters and their sources) and the model description (itself generated
from the FMU's variable table): identification, capabilities, default experiment and the table of
every variable (name, causality, variability, type, unit, start, min/max, description). An FMU
without its documentation is an error. Timestamps are fixed so that the same inputs give
byte-identical archives (a second set-up run changes nothing).
"""
import html
import os
import re
import sys
import xml.etree.ElementTree as ET
import zipfile

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))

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


# ---- documentation/index.html ------------------------------------------------------------

def description(src: str, ident: str) -> tuple[str, str]:
    """(title, markdown) of the staged documentation file of the FMU in `src`."""
    path = os.path.join(src, 'documentation', 'description.md')
    if not os.path.isfile(path):
        raise SystemExit(f'package_fmus: {ident} has no documentation/description.md: every FMU needs '
                         f'its documentation file beside its code (purpose, equations, parameters and '
                         f'their sources; Model::DOCUMENTATION); it becomes its documentation/index.html')
    with open(path, encoding='utf-8') as fh:
        text = fh.read()
    m = re.match(r'# (' + re.escape(ident) + r'(?:\s.*)?)\n', text)
    if not m:
        raise SystemExit(f'package_fmus: {path} must start with "# {ident} (<role>)"')
    return m.group(1).strip(), text[m.end():].strip('\n')


def _inline(text: str) -> str:
    """`code`, **bold**, *emphasis*, [text](link) of one line of markdown, HTML-escaped."""
    out, pos = [], 0
    for m in re.finditer(r'`([^`]+)`', text):
        out.append(_span(text[pos:m.start()]))
        out.append('<code>' + html.escape(m.group(1)) + '</code>')
        pos = m.end()
    out.append(_span(text[pos:]))
    return ''.join(out)


def _span(t: str) -> str:
    t = html.escape(t, quote=False)
    t = re.sub(r'\*\*(.+?)\*\*', r'<strong>\1</strong>', t)
    t = re.sub(r'(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])', r'<em>\1</em>', t)
    t = re.sub(r'\[([^\]]+)\]\(([^)\s]+)\)', r'<a href="\2">\1</a>', t)
    return t


def markdown_to_html(md: str) -> str:
    """The markdown the README uses: paragraphs, bullet lists (continuation lines indented),
    fenced code blocks, pipe tables, inline code/bold/emphasis/links."""
    lines = md.split('\n')
    out, i = [], 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
            continue
        if line.startswith('```'):
            j = i + 1
            while j < len(lines) and not lines[j].startswith('```'):
                j += 1
            out.append('<pre>' + html.escape('\n'.join(lines[i + 1:j])) + '</pre>')
            i = j + 1
            continue
        if line.lstrip().startswith('|'):
            rows = []
            while i < len(lines) and lines[i].lstrip().startswith('|'):
                cells = [c.strip() for c in lines[i].strip().strip('|').split('|')]
                if not all(re.fullmatch(r':?-+:?', c) for c in cells):
                    rows.append(cells)
                i += 1
            head, *body = rows
            t = ['<table class="md"><tr>' + ''.join(f'<th>{_inline(c)}</th>' for c in head) + '</tr>']
            t += ['<tr>' + ''.join(f'<td>{_inline(c)}</td>' for c in r) + '</tr>' for r in body]
            out.append('\n'.join(t) + '</table>')
            continue
        if re.match(r'\s*[-*] ', line):
            items = []
            while i < len(lines) and lines[i].strip():
                if re.match(r'\s*[-*] ', lines[i]):
                    items.append(re.sub(r'^\s*[-*] ', '', lines[i]))
                else:
                    items[-1] += ' ' + lines[i].strip()
                i += 1
            out.append('<ul>' + ''.join(f'<li>{_inline(x)}</li>' for x in items) + '</ul>')
            continue
        para = []
        while i < len(lines) and lines[i].strip() and not re.match(r'\s*[-*] ', lines[i]) \
                and not lines[i].startswith('```'):
            para.append(lines[i].strip())
            i += 1
        out.append('<p>' + _inline(' '.join(para)) + '</p>')
    return '\n'.join(out)


CSS = """body{font-family:sans-serif;max-width:70em;margin:1em auto;padding:0 1em;line-height:1.4}
code,pre{background:#f3f3f3;padding:0 .2em}table{border-collapse:collapse;margin:.5em 0}
td,th{border:1px solid #ccc;padding:.15em .4em;vertical-align:top;font-size:.9em}th{background:#eee}
td.n{font-family:monospace;white-space:nowrap}"""


def documentation(md_xml: bytes, src: str, resource_docs=()) -> str:
    root = ET.fromstring(md_xml)
    cs = root.find('CoSimulation')
    ident = cs.get('modelIdentifier')
    title, body = description(src, ident)
    h = ['<!DOCTYPE html>', '<html lang="en"><head><meta charset="utf-8">',
         f'<title>{html.escape(ident)} - FMU documentation</title><style>{CSS}</style></head><body>',
         f'<h1>{html.escape(title)}</h1>',
         f'<p>{html.escape(root.get("description") or "")}</p>',
         '<h2>Purpose, equations, parameters and their sources</h2>',
         '<p><em>From the documentation file beside this FMU\'s code.</em></p>',
         markdown_to_html(body),
         '<h2>Identification and capabilities</h2><table>']
    is3 = root.get('fmiVersion', '').startswith('3')
    token = ('instantiationToken', root.get('instantiationToken')) if is3 else ('guid', root.get('guid'))
    facts = [('fmiVersion', root.get('fmiVersion')), ('modelName', root.get('modelName')),
             ('modelIdentifier', ident), token,
             ('generationTool', root.get('generationTool')),
             ('variableNamingConvention', root.get('variableNamingConvention'))]
    facts += [(k, v) for k, v in cs.attrib.items() if k != 'modelIdentifier']
    de = root.find('DefaultExperiment')
    if de is not None:
        facts += [(f'DefaultExperiment {k}', v) for k, v in de.attrib.items()]
    cats = [c.get('name') for c in root.iter('Category')]
    if cats:
        facts.append(('log categories', ', '.join(cats)))
    h += [f'<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>' for k, v in facts if v is not None]
    h.append('</table>')
    if resource_docs:
        h.append('<h2>Model descriptions carried in resources/</h2><ul>')
        h += [f'<li><a href="../{html.escape(r)}">{html.escape(r)}</a></li>' for r in resource_docs]
        h.append('</ul>')
    h.append('<h2>Variables</h2><p><em>Every variable of modelDescription.xml, in value-reference '
             + ('order (FMI 3.0: one sequence over all types).' if is3 else 'order per type.') + '</em></p>')
    h.append('<table><tr><th>name</th><th>causality</th><th>variability</th><th>type</th><th>vr</th>'
             '<th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>')
    for sv, t, start in variables(root, is3):
        # an FMI 3.0 array's type with its dimensions, e.g. Float64[2×2]
        dims = [d.get('start', '?') for d in t.findall('Dimension')]
        typ = t.tag + (f"[{'×'.join(dims)}]" if dims else '')
        cells = [sv.get('name'), sv.get('causality', 'local'), sv.get('variability', 'continuous'), typ,
                 sv.get('valueReference'), t.get('unit', ''), start, t.get('min', ''),
                 t.get('max', ''), sv.get('description', '')]
        h.append('<tr>' + ''.join(f'<td class="n">{html.escape(c)}</td>' for c in cells[:9])
                 + f'<td>{html.escape(cells[9])}</td></tr>')
    h.append('</table></body></html>')
    return '\n'.join(h) + '\n'


def variables(root, is3):
    """(variable element, element with the type's attributes, start text) of every variable: FMI
    2.0's ScalarVariable holds a type element; FMI 3.0's variable is its type element (a String's
    start a <Start value> child)."""
    if not is3:
        for sv in root.iter('ScalarVariable'):
            t = next(iter(sv))
            yield sv, t, t.get('start', '')
        return
    for v in root.find('ModelVariables'):
        st = v.find('Start')
        yield v, v, v.get('start', '') if st is None else st.get('value', '')


def write_documentation(src: str) -> str:
    # the device READMEs a plant FMU carries with its MJCF (equations, parameters, provenance)
    res = os.path.join(src, 'resources')
    docs = sorted(os.path.relpath(os.path.join(r, f), src).replace(os.sep, '/')
                  for r, _, fs in os.walk(res) for f in fs if f.lower() == 'readme.md')
    with open(os.path.join(src, 'modelDescription.xml'), 'rb') as fh:
        doc = documentation(fh.read(), src, docs)
    os.makedirs(os.path.join(src, 'documentation'), exist_ok=True)
    path = os.path.join(src, 'documentation', 'index.html')
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(doc)
    return path


def main() -> int:
    args = sys.argv[1:]
    if len(args) != 2:
        print(__doc__)
        return 2
    staging, out = args
    os.makedirs(out, exist_ok=True)
    # the FMI 3.0 FMUs in <staging>/fmi3/<Id>/, then the FMI 2.0 ones in <staging>/<Id>/: last, so that
    # a tool that looks for <Id>.fmu below <out> and takes the newest (the SPEC's check_catalogue.py)
    # finds the FMI 2.0 FMU the catalogue describes
    for sub in ('fmi3', ''):
        folder, dst = os.path.join(staging, sub), os.path.join(out, sub)
        if not os.path.isdir(folder):
            continue
        os.makedirs(dst, exist_ok=True)
        for ident in sorted(os.listdir(folder)):
            src = os.path.join(folder, ident)
            if os.path.isfile(os.path.join(src, 'modelDescription.xml')):
                write_documentation(src)
                pack(src, os.path.join(dst, ident + '.fmu'))
                print(f'packaged {os.path.join(dst, ident + ".fmu")}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
