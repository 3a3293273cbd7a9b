"""``python -m ground_web demo`` as a user runs it: the whole stack, headless, on a real field."""

from __future__ import annotations

import io
import os
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ground_web.demo import ProgressBar
from ground_web.demo_stack import ROOT, free_port
from tests.support.cli import run_module

FIELDS = ROOT / "tests" / "data" / "fields"
#: The small real field the headless demos fly, and how.
# Three lines of a real field (16 m apart): the whole demo in a couple of minutes.
SMALL_FIELD = (
    "--field", str(FIELDS / "isoxml_py.geojson"),
    "--feature", "isoxml_blt",
    "--width-m", "16",
    "--altitude-m", "12",
)  # fmt: skip


def _demo(*args: str, timeout_s: float) -> subprocess.CompletedProcess[str]:
    return run_module("ground_web", "demo", *args, timeout_s=timeout_s)


def test_bad_field_exits_2_with_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "field.geojson"
    bad.write_text('{"type": "Polygon", "coordinates": [[[5, 52], [5.001, 52], [5, 52]]]}')
    out = _demo("--field", str(bad), "--feature", "", "--data-dir", str(tmp_path), timeout_s=60)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot load" in lines[0] and "Traceback" not in out.stderr


@pytest.mark.system
@pytest.mark.timeout(420)
def test_headless_demo_flies_a_real_field_and_reports(tmp_path: Path) -> None:
    out = _demo(
        "--headless",
        "--port", str(free_port()),
        "--data-dir", str(tmp_path),
        *SMALL_FIELD,
        "--timeout-s", "300",
        timeout_s=400,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    report = out.stdout
    for label in (
        "mission completed:    yes",
        "working rate:",
        "coverage (flown):",
        "path deviation:",
    ):
        assert label in report, report
    # Every process was stopped: no demo child is left holding the data dir's logs.
    leftovers = subprocess.run(
        ["pgrep", "-f", str(tmp_path)], capture_output=True, text=True, check=False
    )
    assert leftovers.stdout.strip() == "", leftovers.stdout


def test_progress_bar_redraws_one_line_on_a_terminal() -> None:
    out = io.StringIO()
    bar = ProgressBar(out, tty=True)
    for i in range(101):
        bar.update("coverage", i / 100, f"{i // 4 + 1}/26")
    bar.close()
    text = out.getvalue()
    assert text.count("\n") == 1 and text.endswith("\n")
    assert text.count("\r") == 101
    assert "[########################] 100.0 %" in text.split("\r")[-1]


def test_progress_bar_writes_a_line_every_tenth_into_a_file() -> None:
    out = io.StringIO()
    bar = ProgressBar(out, tty=False)
    for i in range(301):  # as many reports as a real flight sends
        bar.update("coverage", i / 300, "3/26")
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 11, lines  # 0 %, 10 %, ..., 100 %
    assert "\r" not in out.getvalue()
    bar.update("ending", 1.0, "26/26")  # a new phase is news too
    assert out.getvalue().splitlines()[-1].split()[-3] == "ending"


def _headless(data_dir: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable, "-m", "ground_web", "demo", "--headless",
            "--port", str(free_port()),
            "--data-dir", str(data_dir),
            *SMALL_FIELD,
            *args,
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip


def _read_until(proc: subprocess.Popen[str], needle: str, limit_s: float) -> str:
    """stdout up to the first line holding ``needle`` (bounded by ``limit_s``)."""
    assert proc.stdout is not None
    seen = ""
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        end = time.monotonic() + limit_s
        while needle not in seen and time.monotonic() < end and proc.poll() is None:
            if sel.select(timeout=1.0):
                seen += proc.stdout.readline()
    assert needle in seen, seen
    return seen


@pytest.mark.system
@pytest.mark.timeout(420)
def test_sigterm_fails_the_flight_and_the_next_run_starts_clean(tmp_path: Path) -> None:
    first = _headless(tmp_path)
    try:
        _read_until(first, " coverage ", limit_s=200)
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=90)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 143, err
    assert "stopped by SIGTERM before the mission completed" in err

    # The daemon kept the unfinished mission; the next run discards it and flies its own, here
    # against a time limit too short to finish.
    second = _headless(tmp_path, "--timeout-s", "20")
    out, err = second.communicate(timeout=300)
    assert second.returncode == 3, out[-3000:] + err[-3000:]
    assert "unfinished from an earlier run; aborting it" in out, out
    assert "did not end within the time limit of 20 s" in err, err
    assert "Traceback" not in err
    progress = [line for line in out.splitlines() if "segment" in line and "%" in line]
    assert progress and all(" idle " not in line for line in progress[1:]), out
