"""What a pre-flight check reads off an autopilot, and a pilot's reading of it
(``fmon autopilot check``; the reading itself is ``MavsdkAutopilot``'s link's ``snapshot``)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any


def _label(health_field: str) -> str:
    """``is_home_position_ok`` -> ``home position``."""
    return health_field.removeprefix("is_").removesuffix("_ok").replace("_", " ")


@dataclass(frozen=True, slots=True)
class Snapshot:
    """What a pre-flight check reads off an autopilot; NaN / None where nothing arrived."""

    url: str
    system_id: int
    vehicle: str
    autopilot: str
    mode: str | None
    armed: bool | None
    in_air: bool | None
    lat_deg: float
    lon_deg: float
    rel_alt_m: float
    abs_alt_m: float
    heading_deg: float
    groundspeed_m_s: float
    health: dict[str, bool] | None
    battery_percent: float
    battery_v: float

    def problems(self) -> list[str]:
        """Why this autopilot is not ready to fly a mission (empty when it is)."""
        out = []
        if self.vehicle != "FIXED_WING":
            out.append(f"vehicle is {self.vehicle}, not FIXED_WING")
        if self.mode is None or self.armed is None:
            out.append("no heartbeat mode/armed state")
        if not math.isfinite(self.lat_deg):
            out.append("no position")
        if self.health is None:
            out.append("no health report")
        else:
            out += [
                f"{_label(name)} not ok"
                for name, ok in self.health.items()
                if not ok and name != "is_armable"
            ]
            if not self.health.get("is_armable", False) and not self.armed:
                out.append("not armable")
        if not math.isfinite(self.battery_percent):
            out.append("no battery report")
        elif self.battery_percent < 30.0:
            out.append(f"battery {self.battery_percent:.0f}%")
        return out

    def as_dict(self) -> dict[str, Any]:
        record = asdict(self)
        record["problems"] = self.problems()
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in record.items()}  # fmt: skip


def describe(s: Snapshot) -> str:
    """A pilot's reading of a snapshot, a few lines."""

    def num(v: float, fmt: str) -> str:
        return format(v, fmt) if math.isfinite(v) else "?"

    state = "?" if s.armed is None else ("armed" if s.armed else "disarmed")
    air = "?" if s.in_air is None else ("in the air" if s.in_air else "on the ground")
    health = "?" if s.health is None else ", ".join(
        f"{_label(k)} {'ok' if v else 'NOT OK'}" for k, v in s.health.items()
    )  # fmt: skip
    problems = s.problems()
    verdict = "READY" if not problems else "NOT READY: " + "; ".join(problems)
    return "\n".join([
        f"autopilot  {s.url}: system {s.system_id}, {s.vehicle}, {s.autopilot}",
        f"mode       {s.mode or '?'}, {state}, {air}",
        f"position   {num(s.lat_deg, '.7f')} {num(s.lon_deg, '.7f')}, "
        f"{num(s.rel_alt_m, '.1f')} m above home ({num(s.abs_alt_m, '.1f')} m AMSL), "
        f"heading {num(s.heading_deg, '.0f')} deg, {num(s.groundspeed_m_s, '.1f')} m/s",
        f"health     {health}",
        f"battery    {num(s.battery_percent, '.0f')}% {num(s.battery_v, '.2f')} V",
        f"result     {verdict}",
    ])  # fmt: skip
