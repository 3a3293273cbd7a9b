"""``python -m ground_web serve`` as a real process: the token is generated once, shown once."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import httpx
from websockets.sync.client import connect

ROOT = Path(__file__).resolve().parents[3]


def _serve(data_dir: Path) -> tuple[subprocess.Popen[str], int, list[str]]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("FIELD_GROUND_")}
    process = subprocess.Popen(
        [sys.executable, "-m", "ground_web", "serve", "--port", "0", "--data-dir", str(data_dir)],
        cwd=ROOT,
        env=env,
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    )
    lines: list[str] = []
    assert process.stderr is not None
    for _ in range(200):  # bounded: uvicorn announces its port within a few lines
        line = process.stderr.readline()
        if not line:
            break
        lines.append(line)
        match = re.search(r"http://127\.0\.0\.1:(\d+)", line)
        if match:
            return process, int(match.group(1)), lines
    process.kill()
    raise AssertionError("no port announced:\n" + "".join(lines))


def _stop(process: subprocess.Popen[str]) -> str:
    """Stop the server; returns the rest of its log."""
    process.send_signal(signal.SIGINT)
    try:
        _, rest = process.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        process.kill()
        _, rest = process.communicate()
    return rest or ""


def test_first_start_prints_a_token_that_works_and_second_start_does_not(tmp_path: Path) -> None:
    process, port, lines = _serve(tmp_path)
    try:
        printed = "".join(lines)
        match = re.search(r"Operator token.*\n\s+(\S+)", printed)
        assert match, printed
        token = match.group(1)
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", trust_env=False) as client:
            assert client.get("/healthz").json()["status"] == "ok"
            config = client.get("/api/config").json()
            assert config["tile_url"] is None
            assert config["default_start_behaviour"] == "wait_for_pilot"
            assert client.get("/api/fences").status_code == 401
            ok = client.get("/api/fences", headers={"Authorization": f"Bearer {token}"})
            assert ok.status_code == 200
            assert client.get("/").status_code == 200  # the browser UI
        with connect(f"ws://127.0.0.1:{port}/ws/ui?token={token}", proxy=None) as ws:
            ws.ping().wait(timeout=10)  # accepted and alive
    finally:
        log = _stop(process)
    assert "/ws/ui?token=***" in log and token not in log  # the token never reaches the log
    assert token not in (tmp_path / "ground.sqlite3").read_bytes().decode("latin-1")

    process, port, lines = _serve(tmp_path)
    try:
        assert "Operator token" not in "".join(lines)
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", trust_env=False) as client:
            ok = client.get("/api/fences", headers={"Authorization": f"Bearer {token}"})
            assert ok.status_code == 200
    finally:
        _stop(process)
