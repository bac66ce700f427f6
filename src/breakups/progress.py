"""Progress of a long run on stderr: a tqdm bar in a terminal, a few plain lines in a log file.

    with Progress(total=t_end, label="sph", unit="s", start=t, count="steps") as bar:
        while t < t_end:
            ...
            bar.update(t, info=f"dt {dt:.2e} s ({criterion})")

``update`` takes the absolute position (simulated time, replicates done), not an increment;
each call is one step unless ``steps`` (the steps done since the bar was made) is given. The
postfix holds the rate of the position in ``unit``/s (simulated seconds or years per wall
second, replicates/s), the rate of steps if ``count`` names them, then ``info``; no rate is
shown before the first update.

If the stream is a terminal (tqdm's ``disable=None`` test), tqdm redraws a bar at most every
``interval`` s. Otherwise the stream gets plain newline-terminated lines (no ``\\r``): one when
another 10% of ``total`` is done or after ``log_interval`` s without a line, never two within
``log_gap`` s, and on close a final line if anything changed since the last one.
``enabled=False`` prints nothing.
"""
from __future__ import annotations

import sys
from time import perf_counter

from tqdm import tqdm

_BAR = "{desc}: {percentage:3.0f}%|{bar}| {n:.3g}/{total:.3g} {unit} [{elapsed}<{remaining}{postfix}]"
_LINE = "{desc}: {percentage:3.0f}% {n:.3g}/{total:.3g} {unit} [{elapsed}<{remaining}{postfix}]"


class Progress:
    """Progress of ``position`` from ``start`` to ``total`` (see the module docstring)."""

    def __init__(self, total: float, label: str = "", unit: str = "it", *, start: float = 0.0,
                 count: str | None = None, enabled: bool = True, stream=None, interval: float = 0.5,
                 log_gap: float = 60.0, log_interval: float = 600.0):
        self.total, self.start = float(total), float(start)
        self.label, self.unit, self.count = label, unit, count
        self.interval, self.log_gap, self.log_interval = interval, log_gap, log_interval
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self._bar = None
        if enabled:
            bar = tqdm(total=self.total, initial=self.start, desc=label, unit=unit, file=self.stream,
                       bar_format=_BAR, disable=None, dynamic_ncols=True)
            self._bar = None if bar.disable else bar
        self._t0 = self._drawn = self._logged = perf_counter()
        self._position, self._steps, self._info = self.start, 0, ""
        self._decile = self._tenths()
        self._dirty = self._closed = False

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, position: float, info: str = "", *, steps: int | None = None) -> None:
        """Record ``position`` and ``info``; draw or log if it is time to."""
        if not self.enabled or self._closed:
            return
        self._position, self._info = float(position), info
        self._steps = self._steps + 1 if steps is None else steps
        self._dirty = True
        now = perf_counter()
        if self._bar is not None:
            if now - self._drawn >= self.interval:
                self._drawn = now
                self._bar.n = min(self._position, self.total)
                self._bar.set_postfix_str(self._postfix(now), refresh=False)
                self._bar.refresh()
        elif now - self._logged >= self.log_gap and (self._tenths() > self._decile
                                                      or now - self._logged >= self.log_interval):
            self._log(now)

    def close(self) -> None:
        """Leave the final state: tqdm's last bar, or a last log line if anything changed."""
        if not self.enabled or self._closed:
            return
        self._closed = True
        now = perf_counter()
        if self._bar is not None:
            self._bar.n = min(self._position, self.total)
            self._bar.set_postfix_str(self._postfix(now), refresh=False)
            self._bar.close()
        elif self._dirty:
            self._log(now)

    def _tenths(self) -> int:
        return int(10 * self._position / self.total + 1e-9) if self.total > 0 else 10

    def _postfix(self, now: float) -> str:
        """Position rate, step rate and info, e.g. '3.1e-05 s/s, 12.4 steps/s, dt 1e-07 s (courant)'."""
        elapsed = now - self._t0
        parts = []
        if self._steps and elapsed > 0:
            parts.append(f"{(self._position - self.start) / elapsed:.3g} {self.unit}/s")
            if self.count:
                parts.append(f"{self._steps / elapsed:.3g} {self.count}/s")
        if self._info:
            parts.append(self._info)
        return ", ".join(parts)

    def _log(self, now: float) -> None:
        line = tqdm.format_meter(min(self._position, self.total), self.total, now - self._t0, prefix=self.label,
                                 unit=self.unit, bar_format=_LINE, postfix=self._postfix(now), initial=self.start)
        self.stream.write(line + "\n")
        self.stream.flush()
        self._logged, self._decile, self._dirty = now, self._tenths(), False
