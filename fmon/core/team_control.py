"""A team's control steps (``control.step``) in one compiled call: the offline engine's.

A brain's control step is a few microseconds of compiled arithmetic, and as many again of
Python and of numba's checks of its arguments: with a team of brains in one process (the
offline engine) those were most of a quiet step's cost. So every brain keeps the state its
control step reads and writes -- its fire and augmentation maps, its neighbours' table
(``neighbourhood.TableRows``), its VA, the fire's edge it flies along, the avoidance
manoeuvre it holds, its altitude target and flight phase -- in its rows of arrays with a
leading axis of the team (``TeamRows``; a brain on its own has rows of a team of one), and
``team_step`` runs ``control.step`` on each brain's rows. The brain's own ``_control`` and
``team_step`` thus call the same compiled step on the same numbers: the engine's team call
flies every UAV as each brain's own step would (the tests hold the two to the same floats).

Pure: numpy, numba and math only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
import numpy.typing as npt

from fmon.core import control
from fmon.core.neighbourhood import TableRows, _silent_table

_jit = numba.njit(cache=True, nogil=True)


class ControlConstants(NamedTuple):
    """A brain's constants for its control step (``Brain.control_constants``)."""

    params: npt.NDArray[np.float64]  #: ``control.params``
    box: npt.NDArray[np.float64]  #: the box fence (4,), or empty
    homes: npt.NDArray[np.float64]  #: (H, 2) the team's homes (the failsafe's)
    times: npt.NDArray[np.float64]  #: the RVO horizon's sample times


class BrainRows(NamedTuple):
    """One brain's views of a ``TeamRows`` (one-element views for its numbers)."""

    fire: npt.NDArray[np.bool_]  #: (H, W) its fire map (``FireMaps.adopt``)
    augmentation: npt.NDArray[np.bool_]  #: (H, W) its fire augmentation map
    neighbours: TableRows  #: its neighbours' table (``Neighbourhood(rows=)``)
    va: npt.NDArray[np.float64]  #: (2,) its virtual agent, east and north, m
    va_vel: npt.NDArray[np.float64]  #: (2,) and its velocity, m/s
    edge: npt.NDArray[np.float64]  #: (2,) the fire's edge it flies along (NaN: loiter)
    hold: npt.NDArray[np.float64]  #: (2,) the manoeuvre held: (turn rate or NaN, until)
    conflict_ids: npt.NDArray[np.int64]  #: (S,) the UAVs in conflict, the first ``conflicts``
    conflicts: npt.NDArray[np.int64]  #: (1,) how many
    alt_target: npt.NDArray[np.float64]  #: (1,) its altitude target, m
    code: npt.NDArray[np.int64]  #: (1,) its flight phase (``control.PHASES``' index)


class TeamRows:
    """The control state of ``n`` brains, each in its rows (``BrainRows``), of tables of
    ``size`` UAVs and maps of ``shape``."""

    def __init__(self, n: int, size: int, shape: tuple[int, int]) -> None:
        self.n = n
        self.fire = np.zeros((n, *shape), np.bool_)
        self.augmentation = np.zeros((n, *shape), np.bool_)
        self.neighbours = TableRows.of(n, size)
        self.va, self.va_vel = np.zeros((n, 2)), np.zeros((n, 2))
        self.edge = np.full((n, 2), math.nan)
        self.hold = np.tile([math.nan, -math.inf], (n, 1))
        self.conflict_ids = np.zeros((n, size), np.int64)
        self.conflicts = np.zeros(n, np.int64)
        self.alt_target = np.zeros(n)
        self.code = np.full(n, control.TRANSIT, np.int64)
        self._no_silent = np.zeros((0, 6))

    def row(self, i: int) -> BrainRows:
        """Brain ``i``'s views."""
        one = slice(i, i + 1)
        return BrainRows(
            self.fire[i], self.augmentation[i], self.neighbours.row(i), self.va[i],
            self.va_vel[i], self.edge[i], self.hold[i], self.conflict_ids[i],
            self.conflicts[one], self.alt_target[one], self.code[one],
        )  # fmt: skip

    def step(
        self, constants: ControlConstants, active: npt.NDArray[np.bool_],
        pose: tuple[npt.NDArray[np.float64], ...], t: float, heat_c: npt.NDArray[np.float64],
        airspeed: npt.NDArray[np.float64], command: tuple[npt.NDArray[np.float64], ...],
        lowest: npt.NDArray[np.float64],
    ) -> int:  # fmt: skip
        """Every ``active`` brain's ``control.step`` at ``t`` with the brains' constants
        (``Brain.control_constants``: a team's are one config's): ``pose`` (east, north,
        alt, yaw, speed) (N,) each, ``heat_c`` and ``airspeed`` (NaN: the ground speed's)
        (N,). Writes each one's (roll, pitch, thrust) into ``command`` ((0, 0, 0) for the
        others), its rows' altitude target, phase, hold and conflicts, and the lowest speed
        flown in each phase into ``lowest`` (``control.PHASES``); returns how many
        conflicts there are in all."""
        nb, (p, box, homes, times) = self.neighbours, constants
        return team_step(
            p, active, *pose, t, heat_c, airspeed, box, homes, times, self.fire,
            self.augmentation, nb.table, nb.order, nb.count, nb.near_idx, nb.near_rows,
            nb.silent, nb.any_silent, self._no_silent, self.va, self.va_vel, self.edge,
            self.hold, self.conflict_ids, self.conflicts, self.alt_target, self.code, *command,
            lowest,
        )  # fmt: skip


@_jit
def team_step(p, active, east, north, alt, yaw, speed, t, heat_c, airspeed, box, homes, times,
              fire, aug, table, order, count, near_idx, near, silent, any_silent, no_silent,
              va, va_vel, edge, hold, conflict_ids, conflicts, alt_target, code, roll, pitch,
              thrust, lowest):  # fmt: skip
    """``TeamRows.step``: ``control.step`` on each active brain's rows (the silent peers'
    rows made as ``Neighbourhood.silent_rows`` makes them)."""
    total = 0
    for i in range(active.shape[0]):
        if not active[i]:
            roll[i] = pitch[i] = thrust[i] = 0.0
            conflicts[i] = 0
            continue
        silent_rows = _silent_table(table[i], silent[i]) if any_silent[i] else no_silent
        r, pt, th, _, _, c, at, k = control.step(
            p, east[i], north[i], alt[i], yaw[i], speed[i], va[i], va_vel[i], edge[i, 0],
            edge[i, 1], t, heat_c[i], alt_target[i], table[i], order[i], count[i],
            near_idx[i], near[i], box, silent_rows, homes, fire[i], aug[i], times, hold[i],
            conflict_ids[i], airspeed[i],
        )  # fmt: skip
        roll[i], pitch[i], thrust[i] = r, pt, th
        code[i], alt_target[i], conflicts[i] = c, at, k
        lowest[c] = min(lowest[c], speed[i])
        total += k
    return total
