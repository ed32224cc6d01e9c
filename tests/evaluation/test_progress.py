"""Progress lines of the long evaluations: plain lines when stderr is not a terminal, in-place heartbeats on one."""
from __future__ import annotations

import io

import pytest

from esm_lit.evaluation._progress import Progress


class Clock:
    """A settable monotonic clock (seconds)."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_lines_go_to_stderr_as_plain_lines(capfd):
    clock = Clock()
    p = Progress("fig6", clock=clock)
    clock.now += 41.2
    p.report("PU", 3, 9, "episodes")
    p.report("BoW", 3, 9, "episodes", detail="500 frames")
    p.done()
    out, err = capfd.readouterr()
    assert out == ""
    assert err == "fig6: PU 3/9 episodes, 41 s\nfig6: BoW 3/9 episodes, 500 frames, 41 s\nfig6: done, 41 s\n"


def test_heartbeats_off_a_terminal_are_plain_and_rate_limited():
    clock, stream = Clock(), io.StringIO()
    p = Progress("table1", stream=stream, interval=30.0, clock=clock)
    for t in range(1, 201):
        clock.now += 0.5  # 100 s over the episode
        p.heartbeat("HDU+BVU", t, 200, "steps", detail="episode 1/3")
    p.report("HDU+BVU", 1, 3, "episodes", detail="200 steps")
    text = stream.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert len(lines) == 4  # heartbeats at 30, 60 and 90 s, then the episode's line
    assert lines[:3] == [f"table1: HDU+BVU {t}/200 steps, episode 1/3, {s} s" for t, s in ((60, 30), (120, 60),
                                                                                          (180, 90))]
    assert lines[-1] == "table1: HDU+BVU 1/3 episodes, 200 steps, 100 s"


def test_on_a_terminal_heartbeats_rewrite_one_line_and_reports_end_it():
    clock, stream = Clock(), Terminal()
    p = Progress("table1", stream=stream, clock=clock)
    for t in (1, 2, 3):
        clock.now += 2.0
        p.heartbeat("HDU+BVU", t, 3, "steps")
    p.report("HDU+BVU", 1, 1, "episodes")
    assert stream.getvalue() == ("\rtable1: HDU+BVU 1/3 steps, 2 s\r\x1b[Ktable1: HDU+BVU 2/3 steps, 4 s"
                                 "\r\x1b[Ktable1: HDU+BVU 3/3 steps, 6 s\r\x1b[Ktable1: HDU+BVU 1/1 episodes, 6 s\n")


def test_disabled_is_silent_and_the_setting_must_be_a_bool(capfd):
    p = Progress("fig6", enabled=False)
    p.report("PU", 1, 2, "episodes")
    p.heartbeat("PU", 1, 2, "steps")
    p.done()
    assert capfd.readouterr().err == ""
    with pytest.raises(ValueError, match="progress='yes': must be true or false"):
        Progress("fig6", enabled="yes")


@pytest.mark.parametrize("name", ["fig6", "table1"])
def test_the_long_evaluations_take_a_progress_key(name):
    import importlib
    import inspect

    from esm_lit.evaluation.cli import parse_kwargs

    run = importlib.import_module(f"esm_lit.evaluation.{name}").run
    assert inspect.signature(run).parameters["progress"].default is True
    required = ["root=r", "out_dir=o"] + (["bvu_ckpt=b"] if name == "table1" else [])
    kwargs, _ = parse_kwargs(name, [*required, "progress=false"])
    assert kwargs["progress"] is False
