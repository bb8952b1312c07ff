"""Progress of long stages on stderr: a bar with the count, the rate and the ETA.

On a terminal the bar is redrawn in place; otherwise (CI logs) a line is printed at every tenth
of the work and at the end, so a log stays short and still shows that the stage is alive."""
import sys
import time


class Progress:
    def __init__(self, total, label, unit='task', stream=None):
        self.total, self.label, self.unit = int(total), label, unit
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.done = 0
        self.t0 = time.perf_counter()
        self._next_line = 0.0
        self._draw(force=True)

    def _draw(self, force=False):
        frac = self.done / self.total if self.total else 1.0
        dt = time.perf_counter() - self.t0
        rate = self.done / dt if dt > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float('nan')
        bar = '#' * int(30 * frac) + '.' * (30 - int(30 * frac))
        eta_s = f'{eta:5.0f} s' if eta == eta else '    ? s'
        text = (f'[{self.label}] [{bar}] {self.done}/{self.total} {self.unit}s '
                f'{rate:6.2f}/s  elapsed {dt:5.0f} s  ETA {eta_s}')
        if self.tty:
            self.stream.write('\r' + text + ('\n' if self.done >= self.total else ''))
            self.stream.flush()
        elif force or frac >= self._next_line or self.done >= self.total:
            self.stream.write(text + '\n')
            self.stream.flush()
            self._next_line = frac + 0.1

    def update(self, n=1):
        self.done += n
        self._draw()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.done < self.total and exc[0] is None:
            self.done = self.total
            self._draw(force=True)
