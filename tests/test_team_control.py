"""The offline engine's team control step (``team_control``: the brains prepare their
steps, then every control step runs in one compiled call) flies every UAV as each brain's
own ``step`` does, to the bit: the positions, the metrics and the stats of whole runs."""

from __future__ import annotations

import numpy as np
import pytest

from fmon import mission
from fmon.ports.memory_bus import Faults
from fmon.sim.engine import Engine

#: each case with what it must exercise: avoidance's conflicts and holds (8 UAVs on exp2_1);
#: a lost UAV (its plane on fmon's failsafe, a silent peer to the others), the heat
#: climb and a lossy, late mesh (small); a patrolling UAV flying along the fire's edge (exp2)
CASES = {
    "exp2_1": dict(duration_s=150.0),
    "small": dict(
        seed=2,
        duration_s=75.0,
        faults=Faults(drop=0.2, duplicate=0.2, jitter_s=1.0),
        lost={1: 50.0},
        lost_plane="return",
    ),
    "exp2": dict(uavs=1, duration_s=160.0),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_teams_one_call_flies_as_each_brains_own_step(name: str) -> None:
    m = mission.load(name)
    team, brains = (Engine(m, **CASES[name], team_step=s) for s in (True, False))
    assert team._team_step
    assert not brains._team_step
    a, b = team.run(), brains.run()
    for key in ("uav", "va", "alt"):
        assert a.tracks[key].tobytes() == b.tracks[key].tobytes(), key
    assert a.tracks["mode"].tolist() == b.tracks["mode"].tolist()
    assert a.series == b.series
    assert a.stats == b.stats
    assert team.conflicts.count == brains.conflicts.count
    modes = set(a.tracks["mode"].ravel().tolist())
    if name == "exp2_1":
        assert a.final["conflicts"] > 0
    elif name == "small":
        assert "min_airspeed_failsafe_m_s" in a.stats
        assert "min_airspeed_heat_climb_m_s" in a.stats
        assert team.rows.neighbours.any_silent.any()  # the lost UAV, silent to the others
    else:
        assert modes == {"patrol"}
        assert not np.isnan(team.rows.edge).any()  # along the fire's edge, by then
