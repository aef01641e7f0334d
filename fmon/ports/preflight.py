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
    #: the parameters a pilot checks (failsafe, airspeed limits); None where unreadable
    params: dict[str, float | None] | None = None
    #: from the start point of the mission's UAV (``--mission``/``--uav``), and the limit
    start_distance_m: float = math.nan
    start_tolerance_m: float = math.nan
    start_of: str = ""  #: "UAV 2 of exp2_1" when a mission was given
    start_lat_deg: float = math.nan  #: the start point (what PX4 SITL's home should be)
    start_lon_deg: float = math.nan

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
        if self.start_distance_m > self.start_tolerance_m:
            tol = self.start_tolerance_m
            out.append(f"{far(self.start_distance_m)} from the start point of {self.start_of} "
                       f"(tolerance {tol:.0f} m): set its home there")  # fmt: skip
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
        *_param_lines(s),
        *([f"start      {far(s.start_distance_m)} from the start point of {s.start_of} "
           f"({s.start_lat_deg:.7f} {s.start_lon_deg:.7f})"]
          if math.isfinite(s.start_distance_m) else []),
        f"result     {verdict}",
    ])  # fmt: skip


#: what a pilot reads before a flight: PX4's offboard-loss failsafe and airspeed limits
CHECKED_PARAMS = ("COM_OBL_RC_ACT", "COM_OF_LOSS_T", "RTL_RETURN_ALT", "FW_AIRSPD_STALL",
                  "FW_AIRSPD_MIN", "FW_AIRSPD_TRIM", "FW_AIRSPD_MAX", "FW_THR_TRIM")  # fmt: skip
INT_PARAMS = frozenset({"COM_OBL_RC_ACT"})
_OBL = {0: "Position (straight on)", 1: "Altitude", 2: "Manual", 3: "Return", 4: "Land",
        5: "Hold", 6: "Terminate", 7: "Disarm"}  # fmt: skip


def far(distance_m: float) -> str:
    """``1550.3 km`` or ``420 m``."""
    return f"{distance_m / 1000:.1f} km" if distance_m >= 10_000 else f"{distance_m:.0f} m"


def _param_lines(s: Snapshot) -> list[str]:
    if s.params is None:
        return []
    p = s.params

    def v(name: str, fmt: str = ".1f") -> str:
        x = p.get(name)
        return "?" if x is None else format(x, fmt)

    action = p.get("COM_OBL_RC_ACT")
    obl = "?" if action is None else _OBL.get(int(action), str(int(action)))
    return [
        f"failsafe   offboard loss after {v('COM_OF_LOSS_T', 'g')} s: {obl}; "
        f"return altitude {v('RTL_RETURN_ALT', '.0f')} m (fmon's agent sets its own)",
        f"airspeed   stall {v('FW_AIRSPD_STALL')}, min {v('FW_AIRSPD_MIN')}, trim "
        f"{v('FW_AIRSPD_TRIM')}, max {v('FW_AIRSPD_MAX')} m/s; trim throttle "
        f"{v('FW_THR_TRIM', '.2f')}",
    ]
