"""``python -m onboard_daemon profile``: the real command in a subprocess, and main() in-process."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import pytest

from onboard_daemon.cli_profile import main
from tests.support.cli import run_module

#: Limits 10 m/s, 5 m/s^2; the start 5 m along, at 3 m/s and 1 m/s^2.
MOVING_START = ("--v-max", "10", "--a-max", "5", "--p0", "5", "--v0", "3", "--a0", "1")


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return run_module("onboard_daemon", "profile", *args, timeout_s=60)


def test_figure3_json_from_the_command_line() -> None:
    proc = _run("--length-m", "50", "--v-max", "10", "--a-max", "5", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["kind"] == "piecewise"
    assert out["s_th_m"] == pytest.approx(32.84, abs=0.005)
    assert out["t_s_s"] == pytest.approx(6.158, abs=5e-4)
    assert out["cruise_s"] == pytest.approx(1.716, abs=5e-4)
    assert out["duration_s"] == pytest.approx(7.874, abs=5e-4)
    assert out["peak_velocity_m_s"] == pytest.approx(10.0)
    assert out["peak_acceleration_m_s2"] == pytest.approx(5.0)
    assert out["peak_jerk_m_s3"] == pytest.approx(60 * out["s_th_m"] / out["t_s_s"] ** 3)


def test_samples_end_on_the_end_state(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(["--length-m", "20", "--v-max", "10", "--a-max", "5", "--samples", "0.1", "--json"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["kind"] == "min_jerk"
    assert len(out["t_s"]) == len(out["p_m"]) == len(out["v_m_s"]) == len(out["a_m_s2"])
    assert out["t_s"][0] == 0.0 and out["t_s"][-1] == pytest.approx(out["duration_s"])
    assert out["p_m"][-1] == 20.0 and out["v_m_s"][-1] == 0.0
    assert max(out["v_m_s"]) <= out["peak_velocity_m_s"] + 1e-12


def _moving_start(capsys: pytest.CaptureFixture[str], length_m: str, *extra: str) -> dict[str, Any]:
    """main()'s JSON for a segment of ``length_m`` flown from a :data:`MOVING_START`."""
    assert main(["--length-m", length_m, *MOVING_START, *extra, "--json"]) == 0
    out: dict[str, Any] = json.loads(capsys.readouterr().out)
    return out


def test_moving_start(capsys: pytest.CaptureFixture[str]) -> None:
    out = _moving_start(capsys, "50")
    # Far enough to ramp onto v_max, then cruise and brake as the paper's profile does.
    assert out["kind"] == "piecewise" and out["within_limits"] is True
    assert out["t_s_s"] + out["cruise_s"] == pytest.approx(out["duration_s"])
    assert out["length_m"] == 45.0
    assert out["peak_velocity_m_s"] <= 10.0 * (1 + 1e-9)
    assert out["peak_acceleration_m_s2"] <= 5.0 * (1 + 1e-9)


def test_moving_start_near_the_end(capsys: pytest.CaptureFixture[str]) -> None:
    out = _moving_start(capsys, "10", "--samples", "0.05")
    assert out["kind"] == "min_jerk" and out["cruise_s"] == 0.0
    assert out["p_m"][0] == 5.0 and out["v_m_s"][0] == 3.0 and out["a_m_s2"][0] == 1.0
    assert out["p_m"][-1] == 10.0 and out["v_m_s"][-1] == 0.0


def test_plot_writes_a_png(tmp_path: Path) -> None:
    target = tmp_path / "fig3.png"
    assert main(["--length-m", "50", "--v-max", "10", "--a-max", "5", "--plot", str(target)]) == 0
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--length-m", "50", "--v-max", "0", "--a-max", "5"], "v_max_m_s"),
        (["--length-m", "-3", "--v-max", "1", "--a-max", "5"], "length_m"),
        (["--length-m", "x", "--v-max", "1", "--a-max", "5"], "--length-m"),
        (["--length-m", "nan", "--v-max", "1", "--a-max", "5"], "--length-m"),
        (["--v-max", "1", "--a-max", "5"], "--length-m"),
        (["--length-m", "5", "--v-max", "1", "--a-max", "5", "--samples", "0"], "--samples"),
        (["--length-m", "5", "--v-max", "1", "--a-max", "5", "--samples", "1e-9"], "samples"),
    ],
)
def test_bad_arguments_one_line_and_nonzero(
    args: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err


def test_unwritable_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "missing" / "fig.png"
    assert main(["--length-m", "5", "--v-max", "1", "--a-max", "5", "--plot", str(target)]) == 1
    assert "cannot write" in capsys.readouterr().err
