"""Progress output: a bar on a terminal, whole lines in a log, nothing when quiet."""

import io

import pytest
from tqdm import tqdm

import lmslam.progress as progress_module
from lmslam.progress import progress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_log_gets_whole_lines_at_the_start_and_the_end():
    out = io.StringIO()
    for _ in progress(range(7), desc="evaluate", unit="run", file=out):
        pass
    lines = out.getvalue().splitlines(keepends=True)
    assert "\r" not in out.getvalue()
    assert len(lines) == 2 and all(line.endswith("\n") for line in lines)
    assert lines[0].startswith("evaluate:") and "0/7" in lines[0]
    assert "7/7" in lines[1] and "run/s" in lines[1]


def test_a_bar_with_nothing_to_do_gets_one_line():
    out = io.StringIO()
    with progress(total=5, initial=5, desc="evaluate", unit="run", file=out):
        pass  # a resumed run whose journal holds every run
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 and "5/5" in lines[0]


def test_a_log_gets_a_line_per_interval(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(progress_module, "LOG_INTERVAL_S", 0.0)
    out = io.StringIO()
    with progress(total=3, initial=1, desc="learn", unit="ep", file=out) as bar:
        for _ in range(2):
            bar.update(1)
            bar.set_postfix(gen=2, refresh=False)
    lines = out.getvalue().splitlines()
    assert [line.split()[2] for line in lines] == ["1/3", "2/3", "3/3", "3/3"]
    assert "gen=2" in lines[-1]


def test_the_monitor_thread_adds_no_line_between_intervals():
    """tqdm's monitor thread redraws a bar that has not drawn for ``maxinterval`` seconds; with that below
    the log's interval, every line of a long run was followed by a stale copy some seconds later."""
    with progress(total=3, desc="learn", unit="ep", file=io.StringIO()) as bar:
        assert bar.maxinterval >= bar.mininterval == progress_module.LOG_INTERVAL_S


def test_a_log_without_a_total_shows_no_share():
    out = io.StringIO()
    for _ in progress(iter(range(4)), desc="replay", unit="pose", file=out):
        pass
    assert out.getvalue().splitlines()[-1].startswith("replay: 4 [") and "%" not in out.getvalue()


def test_a_terminal_gets_tqdm_s_bar_and_quiet_gets_nothing():
    tty = Terminal()
    for _ in progress(range(3), desc="replay", file=tty):
        pass
    assert "\r" in tty.getvalue() and "3/3" in tty.getvalue()
    quiet = io.StringIO()
    for _ in progress(range(3), desc="replay", file=quiet, quiet=True):
        pass
    assert quiet.getvalue() == ""


def test_the_last_line_shows_the_overall_rate(monkeypatch: pytest.MonkeyPatch):
    """Not tqdm's moving average over the intervals: on a clock of its own, 1 ep in the first 100 s (a line),
    3 more in the next 3 s (no line); the last line says 103 s / 4 ep, not the 100 s/ep of that interval."""
    monkeypatch.setattr(tqdm, "monitor_interval", 0)  # no monitor thread that reads the real clock
    clock = [0.0]
    out = io.StringIO()
    bar = progress(total=4, desc="learn", unit="ep", file=out)
    bar._time = lambda: clock[0]
    bar.start_t = bar.last_print_t = 0.0
    clock[0] = 100.0
    bar.update(1)
    clock[0] = 103.0
    bar.update(3)
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 3 and "100.00s/ep" in lines[1]
    assert "4/4" in lines[-1] and "25.75s/ep" in lines[-1]


def test_a_caller_s_intervals_give_way_to_the_log_s_but_a_longer_maxinterval_is_kept():
    with progress(total=3, mininterval=0.1, maxinterval=120.0, file=io.StringIO()) as bar:
        assert bar.mininterval == progress_module.LOG_INTERVAL_S and bar.maxinterval == 120.0
