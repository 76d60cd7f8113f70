"""A dependency-free progress bar for long work (stderr; one line per 10 % when not a TTY)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


def _fmt_seconds(s: float) -> str:
    s = int(round(s))
    return f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"


class ProgressBar:
    def __init__(self, total: float, unit: str = "", stream: TextIO | None = None,
                 enabled: bool = True, width: int = 28, scale: float = 1.0, scale_unit: str = ""):
        self.total = max(float(total), 1e-12)
        self.unit = unit
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.width = width
        self.scale, self.scale_unit = scale, scale_unit
        self.done = 0.0
        self.start = time.monotonic()
        self._last_draw = 0.0
        self._last_decile = -1
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def advance(self, n: float = 1.0, status: str = "") -> None:
        self.done = min(self.total, self.done + n)
        self._draw(status)

    def _draw(self, status: str, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        frac = self.done / self.total
        if self._tty:
            if not final and now - self._last_draw < 0.1:
                return
        else:
            decile = int(frac * 10)
            if not final and decile == self._last_decile:
                return
            self._last_decile = decile
        self._last_draw = now
        elapsed = now - self.start
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        bar = "#" * int(frac * self.width) + "-" * (self.width - int(frac * self.width))
        amount = (f"{self.done / self.scale:.1f}/{self.total / self.scale:.1f}"
                  f"{self.scale_unit} {self.unit}").strip()
        tail = f"elapsed {_fmt_seconds(elapsed)}"
        if frac < 1 and eta == eta:
            tail += f", ETA {_fmt_seconds(eta)}"
        line = f"[{bar}] {100 * frac:5.1f}%  {amount}  {status}  {tail}"
        if self._tty:
            self.stream.write("\r" + line.ljust(110)[:160])
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self, status: str = "done") -> None:
        if self.enabled:
            self._draw(status, final=True)
            if self._tty:
                self.stream.write("\n")
                self.stream.flush()
