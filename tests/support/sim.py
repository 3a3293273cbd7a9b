"""Start the simulated PX4 vehicle as a subprocess for tests and demos.

Usage::

    with running_sim(seed=3) as sim:
        mavsdk.add_any_connection(sim.mavlink_url)      # udpin://127.0.0.1:<free port>
        sim.control.request({"op": "gps_loss"})
        rows = sim.read_log()

The process always ends when the block exits (SIGTERM, then SIGKILL after a grace period).
"""

from __future__ import annotations

import asyncio
import contextlib
import csv
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tests.support.processes import stop_process

ROOT = Path(__file__).resolve().parents[2]

__all__ = ["RunningSim", "SimControl", "SimStartError", "free_udp_port", "running_sim"]


class SimStartError(RuntimeError):
    """The simulator did not come up (its output is in the message)."""


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class SimControl:
    """Client of the simulator's JSON-over-UDP control endpoint."""

    host: str
    port: int

    def request(self, body: dict[str, Any], timeout_s: float = 2.0) -> dict[str, Any]:
        """Send one request and return the JSON reply (raises TimeoutError if none)."""
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.settimeout(timeout_s)
            s.sendto(json.dumps(body).encode("utf-8"), (self.host, self.port))
            data, _ = s.recvfrom(65536)
        reply: dict[str, Any] = json.loads(data.decode("utf-8"))
        return reply

    async def arequest(self, body: dict[str, Any], timeout_s: float = 2.0) -> dict[str, Any]:
        """:meth:`request` without blocking the event loop."""
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(None, self.request, body, timeout_s)

    def status(self) -> dict[str, Any]:
        """Mode, armed, faults and the true position."""
        return self.request({"op": "status"})


@dataclass(frozen=True)
class RunningSim:
    """A live simulator process."""

    process: subprocess.Popen[bytes]
    mavlink_url: str
    mavlink_port: int
    control: SimControl
    log_path: Path

    def read_log(self) -> list[dict[str, str]]:
        """The ground-truth rows written so far."""
        with self.log_path.open(newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))


@contextlib.contextmanager
def running_sim(
    *extra_args: str,
    seed: int = 0,
    log_dir: Path | None = None,
    start_timeout_s: float = 15.0,
) -> Iterator[RunningSim]:
    """Run ``python -m onboard_daemon.sim`` on free loopback ports for the block's duration.

    ``extra_args`` go to the command line (e.g. ``"--wind-m-s", "5"``). MAVSDK should connect
    with ``mavlink_url`` (it listens; the simulator sends, as PX4 SITL does).
    """
    port = free_udp_port()
    control_port = free_udp_port()
    with contextlib.ExitStack() as stack:
        if log_dir is None:
            log_dir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="sim-")))
        log_path = log_dir / "truth.csv"
        out_path = log_dir / "sim.out"
        out = stack.enter_context(out_path.open("wb"))
        cmd = [
            sys.executable,
            "-m",
            "onboard_daemon.sim",
            "--mavlink",
            f"udpout://127.0.0.1:{port}",
            "--control",
            f"127.0.0.1:{control_port}",
            "--log",
            str(log_path),
            "--seed",
            str(seed),
            *extra_args,
        ]
        env = dict(os.environ)
        env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT, env=env)
        try:
            control = SimControl("127.0.0.1", control_port)
            deadline = time.monotonic() + start_timeout_s
            while True:
                if proc.poll() is not None:
                    raise SimStartError(
                        f"simulator exited with {proc.returncode}: "
                        f"{out_path.read_text(errors='replace')}"
                    )
                try:
                    control.request({"op": "status"}, timeout_s=0.5)
                    break
                except (TimeoutError, ConnectionRefusedError, OSError):
                    if time.monotonic() > deadline:
                        raise SimStartError(
                            f"simulator not up after {start_timeout_s} s: "
                            f"{out_path.read_text(errors='replace')}"
                        ) from None
                    time.sleep(0.1)
            yield RunningSim(proc, f"udpin://127.0.0.1:{port}", port, control, log_path)
        finally:
            stop_process(proc, timeout_s=5.0)
