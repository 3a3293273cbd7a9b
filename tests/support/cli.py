"""The project's commands run as users run them: ``python -m ...`` from the repository root."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

__all__ = ["ROOT", "run_module"]

ROOT = Path(__file__).resolve().parents[2]


def run_module(*args: str, timeout_s: float) -> subprocess.CompletedProcess[str]:
    """``python -m *args`` in a subprocess; its exit code and output (as text) come back."""
    return subprocess.run(
        [sys.executable, "-m", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
