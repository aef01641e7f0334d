"""What a run leaves besides its metrics: the per-UAV trajectory table and the manifest.

* ``<stem>_trajectory.csv``: one row per UAV per mission second -- ``t_s, uav, east_m,
  north_m, lat_deg, lon_deg, alt_m, va_east_m, va_north_m, va_lat_deg, va_lon_deg, mode``
  (local metres of the mission's frame, WGS84 of the same points, the altitude above the
  origin; ``mode``: ``formation``, ``patrol``, ``reserve``, a flight mode the agent
  reported, or ``lost``/``silent``; a UAV not flying has empty positions). CSV only: no
  Parquet library is among fmon's dependencies, and every tool opens a CSV.
* ``<stem>_manifest.json``: what produced the run, so a result can be traced back --
  fmon's version and git commit, the command line, the engine, the mission (its name, the
  SHA-256 of its file and of the resolved mission as flown), the team, seed, duration,
  losses, and when it ran.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import sys
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

import fmon
from fmon import mission as mission_mod

TRAJECTORY_COLUMNS = (
    "t_s", "uav", "east_m", "north_m", "lat_deg", "lon_deg", "alt_m",
    "va_east_m", "va_north_m", "va_lat_deg", "va_lon_deg", "mode",
)  # fmt: skip


def _cell(x: float, digits: int) -> str:
    return "" if math.isnan(x) else f"{x:.{digits}f}"


def write_trajectory(path: Path, m: mission_mod.Mission, tracks: dict[str, np.ndarray]) -> Path:
    """The trajectory table of a run's ``tracks`` (module docstring)."""
    t, uav, va, alt = tracks["t"], tracks["uav"], tracks["va"], tracks["alt"]
    modes = tracks.get("mode")
    lat, lon = m.origin.to_geo_points(uav[..., 0], uav[..., 1])
    va_lat, va_lon = m.origin.to_geo_points(va[..., 0], va[..., 1])
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        out = csv.writer(f)
        out.writerow(TRAJECTORY_COLUMNS)
        for i, second in enumerate(t):
            for k in range(uav.shape[1]):
                out.writerow((
                    f"{second:g}", k, _cell(uav[i, k, 0], 2), _cell(uav[i, k, 1], 2),
                    _cell(lat[i, k], 8), _cell(lon[i, k], 8), _cell(alt[i, k], 2),
                    _cell(va[i, k, 0], 2), _cell(va[i, k, 1], 2), _cell(va_lat[i, k], 8),
                    _cell(va_lon[i, k], 8), "" if modes is None else str(modes[i][k]),
                ))  # fmt: skip
    return path


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes, read a megabyte at a time (a mission log may be large)."""
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def mission_identity(m: mission_mod.Mission, source: str | None) -> dict[str, object]:
    """The mission a run flew: its name, its file and that file's hash (a bundled name or a
    path), and the hash of the mission as resolved (referenced files merged, profile and
    overrides applied): two runs with one ``resolved_sha256`` flew the same mission."""
    out: dict[str, object] = {"name": m.name, "profile": m.mission.profile}
    if source is not None:
        try:
            path = mission_mod.resolve(source)
            out["file"] = str(path)
            out["file_sha256"] = file_sha256(path)
        except (mission_mod.MissionError, OSError):
            out["file"] = source
    out["resolved_sha256"] = mission_mod.digest(m)
    return out


def strict_json(obj: object, indent: int | None = None) -> str:
    """``obj`` as standard JSON: a float that is not finite (the closest approach of a team
    of one, inf) becomes null rather than Python's ``Infinity``, which JSON readers refuse."""

    def finite(o: object) -> object:
        if isinstance(o, float):
            return o if math.isfinite(o) else None
        if isinstance(o, dict):
            return {k: finite(v) for k, v in o.items()}
        if isinstance(o, list | tuple):
            return [finite(v) for v in o]
        return o

    return json.dumps(finite(obj), indent=indent, allow_nan=False)


def write_manifest(path: Path, record: dict[str, object]) -> Path:
    """``record`` (the run's own fields) with fmon's version, commit, command line and the
    time it was written, as JSON."""
    manifest = {
        "fmon_version": fmon.__version__, "git_commit": fmon.commit(),
        "command": [Path(sys.argv[0]).name, *sys.argv[1:]],
        "written_utc": datetime.now(UTC).isoformat(timespec="seconds"), **record,
    }  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(strict_json(manifest, indent=2) + "\n")
    return path
