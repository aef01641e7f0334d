"""The lowest airspeed a plane flies, with fmon's airspeed guard and with the command as it
was before it (pitch for the climb the altitude error asks, thrust as asked), side by side.

Three cases, all on the kinematic model whose climbs cost speed (``fmon/core/aircraft.py``):

1. ``climb``: one plane climbing in offboard from PX4's 40 m takeoff to the mission altitude
   (what the agent flies after the takeoff), at the lowest thrust synchronisation asks (0.4)
   and at nominal thrust (0.7), for the plane of each ``--missions``;
2. ``engine``: the offline engine on exp2_1 with the heat limit lowered to ``--heat-c`` (so
   UAVs climb away from the fire's heat) and UAV 3 lost at 600 s (its failsafe climbs to its
   return altitude), seeds ``--seeds``: the lowest airspeed per phase, seconds below
   ``FW_AIRSPD_MIN``;
3. ``emulator``: simplane's own modes (PX4's takeoff, then RTL climbing to 240 m).

Prints a table per case; the last line is one JSON object.

    python benchmarks/airspeed.py [--missions small,exp2_1] [--seeds 0-2] [--heat-c 30]
"""

from __future__ import annotations

import argparse
import functools
import json
import math
from concurrent.futures import ProcessPoolExecutor

import msgspec
import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fmon import mission
from fmon.core import aircraft, guidance
from fmon.core.aircraft import PlaneStates, Pose
from fmon.sim.engine import Engine
from fmon.simplane.autopilot_emulator import EmulatedPx4

GUARDED = guidance.attitude_command
#: the command before the airspeed guard (``[guidance] airspeed_guard = false``)
UNGUARDED = functools.partial(guidance.attitude_command, guard=False)


def climb(name: str, thrust: float, command) -> dict[str, float]:
    m = mission.load(name)
    p = m.plane_params
    s = PlaneStates(*(np.array([v], dtype=float) for v in (0, 0, 40.0, 0, p.v_min_m_s + 1)))
    lowest, t, below = math.inf, 0.0, 0.0
    while float(s.alt_m[0]) < m.uav.alt_m - 1.0 and t < 900:
        pose = Pose(*(float(a[0]) for a in (s.east_m, s.north_m, s.alt_m, s.yaw_rad,
                                             s.speed_m_s)))  # fmt: skip
        c = command(0.0, pose, m.uav.alt_m, 0.0, thrust, p, m.guidance.altitude_gain)
        aircraft.step(s, np.array([c.roll_rad]), np.array([c.pitch_rad]), np.array([c.thrust]),
                      p, 0.1)  # fmt: skip
        v = float(s.speed_m_s[0])
        lowest, t = min(lowest, v), t + 0.1
        below += 0.1 if v < p.airframe_min_m_s else 0.0
    return {"lowest_m_s": round(lowest, 2), "climb_s": round(t, 1), "below_min_s": round(below, 1),
            "airframe_min_m_s": p.airframe_min_m_s, "v_min_m_s": p.v_min_m_s}  # fmt: skip


def engine_run(case: tuple[int, float, bool]) -> dict[str, object]:
    seed, heat_c, guard = case
    m = mission.load("exp2_1")
    m = msgspec.structs.replace(
        m, guidance=msgspec.structs.replace(m.guidance, heat_limit_c=heat_c,
                                            sync_when_level=guard, airspeed_guard=guard),
    )  # fmt: skip
    r = Engine(m, seed=seed, lost={3: 600.0}, lost_plane="return").run()
    out = {k: v for k, v in r.stats.items() if "airspeed" in k}
    return {"seed": seed, "guard": guard, **out, "va_coverage": round(r.final["va_coverage"], 3)}


def emulator() -> dict[str, float]:
    m = mission.load("small")
    states = PlaneStates(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
    plane = EmulatedPx4(1, 0, states, (0.0, 0.0), m.origin, m.plane_params, 60.0,
                        gps_fix_after_s=0.0)  # fmt: skip
    plane.params["RTL_RETURN_ALT"].value = 240.0
    gcs = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
    for cmd, p1 in ((mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1), (mavlink.MAV_CMD_NAV_TAKEOFF, 0)):
        plane.receive(gcs.command_long_encode(1, 1, cmd, 0, p1, 0, 0, 0, 0, 0, 0).pack(gcs))
    for seconds, then in ((40.0, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH), (150.0, None)):
        for _ in range(round(seconds / 0.02)):
            roll, pitch, thrust = plane.command()
            before = float(states.alt_m[0])
            aircraft.step(states, np.array([roll]), np.array([pitch]), np.array([thrust]),
                          plane.plane, 0.02)  # fmt: skip
            plane.after_step(plane.t + 0.02, 0.02, before, thrust)
        if then is not None:
            plane.receive(gcs.command_long_encode(1, 1, then, 0, 0, 0, 0, 0, 0, 0, 0).pack(gcs))
    return {k: round(v, 2) for k, v in sorted(plane.min_airspeed.items())} | {
        "FW_AIRSPD_MIN": float(plane.params["FW_AIRSPD_MIN"].value)
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", default="small,exp2_1")
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--heat-c", type=float, default=30.0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    lo, _, hi = args.seeds.partition("-")
    seeds = range(int(lo), int(hi or lo) + 1)
    report: dict[str, object] = {"climb": [], "engine": [], "emulator": emulator()}
    print("1. offboard climb from 40 m to the mission altitude")
    for name in args.missions.split(","):
        for thrust in (0.4, 0.7):
            for label, command in (("guarded", GUARDED), ("unguarded", UNGUARDED)):
                row = {"mission": name, "thrust": thrust, "command": label,
                       **climb(name, thrust, command)}  # fmt: skip
                report["climb"].append(row)  # type: ignore[attr-defined]
                print(f"  {name:7} thrust {thrust}: {label:9} lowest {row['lowest_m_s']:5.1f} "
                      f"m/s (FW_AIRSPD_MIN {row['airframe_min_m_s']:.1f}, v_min "
                      f"{row['v_min_m_s']:.1f}), {row['below_min_s']:5.1f} s below, climb "
                      f"{row['climb_s']:.0f} s")  # fmt: skip
    print(f"2. offline engine, exp2_1, heat limit {args.heat_c:g} C, UAV 3 lost at 600 s")
    cases = [(s, args.heat_c, g) for g in (True, False) for s in seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        for row in pool.map(engine_run, cases):
            report["engine"].append(row)  # type: ignore[attr-defined]
            phases = ", ".join(
                f"{k.removeprefix('min_airspeed_').removesuffix('_m_s')} {v:.1f}"
                for k, v in row.items() if k.startswith("min_airspeed_")
            )  # fmt: skip
            print(f"  seed {row['seed']} {'guarded' if row['guard'] else 'unguarded':9}: "
                  f"{phases}; below min {row['below_min_airspeed_s']} s; VA "
                  f"{row['va_coverage']}")  # fmt: skip
    print(f"3. emulator (small's plane): takeoff, RTL to 240 m: {report['emulator']}")
    print(json.dumps(report))


if __name__ == "__main__":
    main()
