"""The progress of a long run when stderr is not a terminal: a plain line at every tenth, with the
simulated time, the speed-up measured from the first update on, and the time left."""

from __future__ import annotations

import io

from sim_harness.progress import RunProgress, describe


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_plain_lines_at_every_tenth_with_speed_and_time_left():
    clock, stream = Clock(), io.StringIO()
    with RunProgress("run", 120.0, stream=stream, clock=clock) as progress:
        clock.now += 3.0  # start-up: not counted in the speed
        for tick in range(0, 1201):  # 0.1 s simulated per tick, 4 ms of wall each: 25x real time
            progress.update(tick * 0.1)
            clock.now += 0.004
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10  # 12, 24, ... 120 s
    assert lines[4] == "run: 60.0 of 120 s simulated, 25.0x real time, about 2 s left"  # 60 s left / 25
    assert lines[-1].startswith("run: 120.0 of 120 s simulated, 25.0x real time, about 0 s left")


def test_nothing_when_disabled_or_within_the_first_second():
    clock, stream = Clock(), io.StringIO()
    with RunProgress("quiet", 10.0, enabled=False, stream=stream, clock=clock) as progress:
        for k in range(11):
            progress.update(float(k))
            clock.now += 1.0
    with RunProgress("fast", 10.0, stream=stream, clock=clock) as progress:
        for k in range(11):
            progress.update(float(k))
            clock.now += 0.05
    assert stream.getvalue() == ""


def test_a_file_being_read_in_megabytes():
    assert describe(12.0, 85.0, 40.0, unit="MB") == "12.0 of 85.0 MB read, 40.0 MB/s, about 2 s left"
    assert describe(0.0, 120.0, None) == "0.0 of 120 s simulated"


def test_the_summary_gives_the_speed_the_progress_gave_and_the_start_up_apart(capsys):
    """The run's summary and its progress agree (both from the first simulated time on); the start-up
    before it is said on its own, and counted also with --json (progress disabled)."""
    from sim_harness.handlers import _print_summary

    for enabled in (True, False):
        clock, stream = Clock(), io.StringIO()
        with RunProgress("run", 120.0, enabled=enabled, stream=stream, clock=clock) as progress:
            clock.now += 3.0  # start-up
            for tick in range(0, 1201):
                progress.update(tick * 0.1)
                clock.now += 0.004
        startup, flight = progress.split()
        assert startup == 3.0 and abs(flight - 1201 * 0.004) < 1e-9
    _print_summary("run", 120.0, (startup, flight), {})
    assert capsys.readouterr().out == "run: 120 s simulated in 4.80 s (25x real time), after 3.0 s of start-up\n"
