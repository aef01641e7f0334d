"""fmon: persistent wildfire monitoring with a team of fixed-wing UAVs.

``__version__`` is the installed distribution's; ``commit()`` the git commit of the source
tree fmon runs from, when it runs from a checkout (what a run's manifest records).
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

try:
    __version__ = metadata.version("fmon")
except metadata.PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"


def commit() -> str | None:
    """The commit of the checkout fmon's sources are in ("<hash>-dirty" with changes to
    tracked files), or None outside one or without git."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short=12", "HEAD"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{head}-dirty" if dirty else head or None
