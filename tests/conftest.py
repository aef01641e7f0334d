"""Shared fixtures: small grids and the bundled missions."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Sequence

import pytest

from fmon import mission


@pytest.fixture(scope="session")
def exp1() -> mission.Mission:
    return mission.load("exp1")


@pytest.fixture(scope="session")
def small() -> mission.Mission:
    return mission.load("small")


def run_fmon(args: Sequence[str], timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """Run the CLI in a child process (``python -m fmon``), bounded by a timeout."""
    return subprocess.run(
        [sys.executable, "-m", "fmon", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
