"""The simulator's models and mode logic stay pure: no I/O, no clock, no MAVLink."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.test_purity import FORBIDDEN, _imported_roots

SIM = Path(__file__).resolve().parents[3] / "onboard_daemon" / "sim"
PURE = [
    "physics",
    "airframes",
    "wind",
    "sensors",
    "battery",
    "control",
    "modes",
    "faults",
    "params",
]


@pytest.mark.parametrize("name", PURE)
def test_sim_model_module_imports_no_io(name: str) -> None:
    bad = _imported_roots(SIM / f"{name}.py") & (FORBIDDEN | {"__import__", "random"})
    assert not bad, f"onboard_daemon/sim/{name}.py imports {sorted(bad)}"


def test_every_sim_module_is_either_pure_or_a_known_adapter() -> None:
    adapters = {"__init__", "__main__", "vehicle", "server", "telemetry"}
    modules = {p.stem for p in SIM.glob("*.py")}
    assert modules == set(PURE) | adapters
