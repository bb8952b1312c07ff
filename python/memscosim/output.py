"""What every report section writes: CSV tables and matplotlib figures (headless), and JSON."""
import csv


def jsonable(x):
    """x with numpy scalars and arrays turned into Python numbers and lists (dict keys as str), for
    json.dump."""
    import numpy as np
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display on CI machines or Dask workers)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path, dpi=110):
    """Lays out, writes and closes a figure; returns the file's name (for a section's list)."""
    import os
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return os.path.basename(path)


def write_csv(path, rows, fields=None):
    """Rows given as dicts (fields: the first row's keys unless given; extra keys ignored)."""
    fields = fields or list(rows[0].keys())
    with open(path, 'w', newline='') as fh:
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction='ignore')
        w.writeheader()
        for r in rows:
            w.writerow(r)
    return path


def write_rows(path, header, rows):
    """Rows given as sequences under a header."""
    with open(path, 'w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path
