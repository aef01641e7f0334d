"""Mission files (TOML) -> validated, frozen configuration (paper tables 1 and 2).

A mission file has the sections ``[mission]``, ``[area]``, ``[fire]``, ``[team]``, ``[uav]``,
``[monitoring]``, ``[modules]``, ``[formation]``, ``[plane]`` and ``[guidance]``; see
``missions/exp1.toml`` for a commented example.
``load(path_or_name)`` accepts a path to a ``.toml`` file or the name of a bundled mission
(``"exp1"``, ``"small"``...). Any defect raises ``MissionError`` whose message is ONE line
naming the file, the key and why; the CLI prints it and exits with code 2.
"""

from fmon.mission.files import (
    GENES,
    MissionError,
    bundled_dir,
    bundled_names,
    digest,
    load,
    parse,
    resolve,
    to_toml,
    with_perimeter,
)
from fmon.mission.profiles import PAPER, paper_profile
from fmon.mission.schema import (
    Area,
    Fire,
    Formation,
    Guidance,
    Mission,
    MissionInfo,
    Modules,
    Monitoring,
    Plane,
    Team,
    Uav,
)

__all__ = [
    "GENES", "PAPER", "Area", "Fire", "Formation", "Guidance", "Mission", "MissionError",
    "MissionInfo", "Modules", "Monitoring", "Plane", "Team", "Uav", "bundled_dir",
    "bundled_names", "digest", "load", "paper_profile", "parse", "resolve", "to_toml",
    "with_perimeter",
]  # fmt: skip
