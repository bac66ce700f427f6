"""breakups.progress: a tqdm bar in a terminal, a few plain lines in a log file, nothing when disabled."""
import io

import pytest

from breakups import progress
from breakups.progress import Progress


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def clock(monkeypatch):
    """A wall clock that moves only when told: ``clock.now = ...``."""
    class Clock:
        now = 0.0
    c = Clock()
    monkeypatch.setattr(progress, "perf_counter", lambda: c.now)
    return c


def _sph_run(stream, clock, n=1000, **kw):
    with Progress(total=1e-4, label="sph", unit="s", count="steps", stream=stream, **kw) as bar:
        for i in range(1, n + 1):
            clock.now = 0.01 * i
            bar.update(1e-4 * i / n, info=f"dt {1e-4 / n:.2e} s (courant)")


def test_log_file_gets_a_line_per_tenth_and_a_final_line(clock):
    log = io.StringIO()
    _sph_run(log, clock, log_gap=0.0, log_interval=float("inf"))
    text = log.getvalue()
    assert "\r" not in text and text.endswith("\n")
    lines = text.splitlines()
    assert 9 <= len(lines) <= 11
    for line in lines:
        assert line.startswith("sph: ") and "/0.0001 s [" in line
        assert " s/s, " in line and " steps/s, dt 1.00e-07 s (courant)]" in line
        assert "nan" not in line and "inf" not in line and "?" not in line
    # 1000 steps in 10 s of wall time to 1e-4 simulated s: 1e-5 s/s, 100 steps/s
    assert lines[-1] == "sph: 100% 0.0001/0.0001 s [00:10<00:00, 1e-05 s/s, 100 steps/s, dt 1.00e-07 s (courant)]"
    assert lines[4].startswith("sph:  50% 5e-05/0.0001 s [00:05<00:05, ")


def test_log_lines_are_rate_limited_and_a_stall_still_leaves_a_line(clock):
    log = io.StringIO()
    _sph_run(log, clock)  # 10 s of wall time: under the 60 s gap, only the final line
    assert log.getvalue().count("\n") == 1 and log.getvalue().startswith("sph: 100%")
    log, clock.now = io.StringIO(), 0.0
    with Progress(total=100.0, label="evolve seed 1", unit="yr", stream=log, log_gap=60.0, log_interval=600.0) as bar:
        for minute in range(1, 61):   # an hour stuck at 5 %
            clock.now = 60.0 * minute
            bar.update(5.0)
    lines = log.getvalue().splitlines()
    assert len(lines) == 6 and all(line.startswith("evolve seed 1:   5% 5/100 yr [") for line in lines)
    assert lines[0].startswith("evolve seed 1:   5% 5/100 yr [10:00<") and lines[-1].startswith(
        "evolve seed 1:   5% 5/100 yr [1:00:00<")


def test_rates_start_from_the_resumed_position_and_count_given_steps(clock):
    log = io.StringIO()
    bar = Progress(total=100.0, label="reaccumulate", unit="s", start=50.0, count="steps", stream=log)
    clock.now = 10.0
    bar.update(60.0, steps=20, info="N=3+0")
    bar.close()
    bar.close()  # closing again writes nothing
    assert log.getvalue() == "reaccumulate:  60% 60/100 s [00:10<00:40, 1 s/s, 2 steps/s, N=3+0]\n"


def test_replicates_show_their_rate_and_no_step_rate(clock):
    log = io.StringIO()
    with Progress(total=40, label="bootstrap", unit="replicates", stream=log) as bar:
        for b in range(40):
            clock.now = 0.5 * (b + 1)
            bar.update(b + 1)
    assert log.getvalue() == "bootstrap: 100% 40/40 replicates [00:20<00:00, 2 replicates/s]\n"


def test_disabled_prints_nothing_in_a_terminal_or_a_log(clock):
    for stream in (FakeTTY(), io.StringIO()):
        _sph_run(stream, clock, enabled=False, log_gap=0.0, interval=0.0)
        assert stream.getvalue() == ""


def test_no_update_leaves_no_log_line():
    log = io.StringIO()
    with Progress(total=10.0, label="sph", unit="s", stream=log):
        pass
    assert log.getvalue() == ""


def test_terminal_gets_a_tqdm_bar_with_rates_and_info(clock):
    tty = FakeTTY()
    _sph_run(tty, clock, n=50, interval=0.0)
    text = tty.getvalue()
    frames = [f for f in text.split("\r") if f.strip()]
    assert len(frames) >= 50 and text.endswith("\n")
    assert frames[0].startswith("sph:   0%|") and "[00:00<?]" in frames[0]  # nothing known yet: no rates
    assert all("nan" not in f for f in frames)
    last = frames[-1].rstrip()
    assert last.startswith("sph: 100%|") and "| 0.0001/0.0001 s [" in last
    assert last.endswith("s/s, 100 steps/s, dt 2.00e-06 s (courant)]")


def test_terminal_redraws_at_most_every_interval(clock):
    tty = FakeTTY()
    _sph_run(tty, clock, n=1000, interval=1.0)   # 10 s of wall time
    assert 10 <= tty.getvalue().count("\r") <= 14
