"""A brain compiles its step's kernels when it is made: the flight that follows (conflicts,
fire deltas, silent peers and all) compiles nothing more. In a fresh process, so that no
other test's calls have compiled a type the warm-up misses."""

from __future__ import annotations

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import numba
    from fmon import mission
    from fmon.core import (avoidance, control, dilation, failsafe, fire_map, grid, kernels,
                           neighbourhood, placement, refinement, standoff, team_control)
    from fmon.sim.engine import Engine

    def signatures():
        return {f"{mod.__name__}.{name}": len(fn.signatures)
                for mod in (avoidance, control, dilation, failsafe, fire_map, grid, kernels,
                            neighbourhood, placement, refinement, standoff, team_control)
                for name, fn in vars(mod).items()
                if isinstance(fn, numba.core.registry.CPUDispatcher)}

    m = mission.load("exp2_1")
    engine = Engine(m, seed=0, duration_s=400.0, lost={3: 20.0}, lost_plane="return")
    before = signatures()
    r = engine.run()
    after = signatures()
    assert r.final["conflicts"] > 0 and r.stats["uavs_lost"] == 1, (r.final, r.stats)
    assert any(b._climber.climbed_t > 0 for b in engine.brains)  # a refinement climb
    print("before:", {k: v for k, v in before.items() if v})
    # what the step calls from Python: the team's control steps (the engine's), a brain's
    # (in one call, or in its parts by a fence of polygons), the states' intake, the VA's
    # step, the map update (and its snapshot's bits), the camera's record, the fence's
    # candidates, the refinement's look (its first climbs come after 300 s), the reserve's
    # ranking
    called = ("team_control.team_step", "control.step", "control.steer", "control.avoid",
              "control.attitude", "neighbourhood._take", "neighbourhood._formation_pass",
              "neighbourhood._sweep", "placement._step", "dilation.or_discs", "fire_map._repack",
              "grid._write", "avoidance._turns", "avoidance._hits", "refinement._look",
              "kernels.priority_window", "standoff._ranks")
    assert all(before[f"fmon.core.{k}"] for k in called), before
    grown = {k: (before[k], after[k]) for k in after if after[k] != before[k]}
    print("compiled during the flight:", grown)
    assert not grown
""")


def test_the_flight_compiles_nothing_the_brain_did_not_compile_when_made() -> None:
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                       timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
