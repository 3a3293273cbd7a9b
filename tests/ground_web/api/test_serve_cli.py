"""``python -m ground_web serve`` as a real process: the token is generated once, shown once,
on the terminal or in a private file, never in the log."""

from __future__ import annotations

import os
import pty
import re
import select
import signal
import stat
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


def _token_works(port: int, token: str) -> None:
    with httpx.Client(base_url=f"http://127.0.0.1:{port}", trust_env=False) as client:
        assert client.get("/healthz").json()["status"] == "ok"
        assert client.get("/api/config").json()["tile_url"] is None
        assert client.get("/api/fences").status_code == 401
        ok = client.get("/api/fences", headers={"Authorization": f"Bearer {token}"})
        assert ok.status_code == 200
        assert client.get("/").status_code == 200  # the browser UI
    with connect(f"ws://127.0.0.1:{port}/ws/ui?token={token}", proxy=None) as ws:
        ws.ping().wait(timeout=10)  # accepted and alive


def test_first_start_writes_the_token_to_a_private_file_not_the_log(tmp_path: Path) -> None:
    """stderr here is a pipe, as under systemd or docker: the log must not keep the token."""
    process, port, lines = _serve(tmp_path)
    token_file = tmp_path / "operator-token"
    try:
        assert "Operator token" not in "".join(lines)
        assert str(token_file) in "".join(lines)  # the log says where it is
        assert stat.S_IMODE(token_file.stat().st_mode) == 0o600
        token = token_file.read_text().strip()
        assert len(token) >= 24
        _token_works(port, token)
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", trust_env=False) as client:
            config = client.get("/api/config").json()
        assert config["default_start_behaviour"] == "wait_for_pilot"
    finally:
        log = _stop(process)
    log = "".join(lines) + log
    assert "/ws/ui?token=***" in log and token not in log  # the token never reaches the log
    assert token not in (tmp_path / "ground.sqlite3").read_bytes().decode("latin-1")

    token_file.unlink()  # as the operator is told to, once noted
    process, port, lines = _serve(tmp_path)
    try:
        assert "operator token" not in "".join(lines).lower()
        assert not token_file.exists()
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", trust_env=False) as client:
            ok = client.get("/api/fences", headers={"Authorization": f"Bearer {token}"})
            assert ok.status_code == 200
    finally:
        _stop(process)


def test_first_start_on_a_terminal_prints_the_token_there(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("FIELD_GROUND_")}
    master, slave = pty.openpty()
    process = subprocess.Popen(
        [sys.executable, "-m", "ground_web", "serve", "--port", "0", "--data-dir", str(tmp_path)],
        cwd=ROOT,
        env=env,
        stderr=slave,
        stdout=subprocess.DEVNULL,
    )
    os.close(slave)
    printed = ""
    try:
        for _ in range(200):  # bounded: the token and the port come within a few reads
            ready, _, _ = select.select([master], [], [], 15)
            if not ready:
                break
            printed += os.read(master, 65536).decode(errors="replace")
            if re.search(r"http://127\.0\.0\.1:(\d+)", printed):
                break
        token_match = re.search(r"Operator token.*\n\s+(\S+)", printed.replace("\r", ""))
        port_match = re.search(r"http://127\.0\.0\.1:(\d+)", printed)
        assert token_match and port_match, printed
        assert not (tmp_path / "operator-token").exists()
        _token_works(int(port_match.group(1)), token_match.group(1))
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        os.close(master)
