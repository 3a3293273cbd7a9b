"""The repository root on ``sys.path``, for benchmarks run as scripts.

``.venv/bin/python benchmarks/flight.py`` puts ``benchmarks/`` first on the path, not the
repository, so the test helpers the benchmarks reuse (``tests.support``) would not import. Each
benchmark imports this module before them: one place instead of a copy in every script.
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
