"""The station's system tests' stack: a ground station, the daemon and the simulator in Beaufort 3
with an RTK position estimate, as centimetre inspection flies (the targets are on ground truth)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ground_web.demo_stack import Stack, StackConfig, free_port

__all__ = ["inspection_stack"]


def inspection_stack(
    tmp_path: Path,
    *,
    seed: int,
    sim_args: tuple[str, ...] = (),
    ground_env: Mapping[str, str] | None = None,
) -> Stack:
    """A stack (not started) in ``tmp_path / "stack"``: Beaufort 3 wind with turbulence and
    gusts, the vehicle on an RTK fix, the wind's draw fixed by ``seed``; ``sim_args`` go to
    the simulator, ``ground_env`` to the ground station."""
    config = StackConfig(
        data_dir=tmp_path / "stack",
        http_port=free_port(),
        beaufort=3,
        seed=seed,
        extra_sim_args=("--gnss", "rtk", *sim_args),
        extra_ground_env=dict(ground_env or {}),
    )
    return Stack(config)
