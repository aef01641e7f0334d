"""PX4's flight modes as the emulator flies them, and the attitude a setpoint asks for."""

from __future__ import annotations

import enum
import math


class Mode(enum.Enum):
    """PX4 flight modes the emulator flies, as (main mode, sub mode)."""

    POSITION = (3, 0)  #: POSCTL: a fixed-wing with centred sticks flies straight on
    HOLD = (4, 3)  #: AUTO.LOITER
    TAKEOFF = (4, 2)
    RTL = (4, 5)
    LAND = (4, 6)
    OFFBOARD = (6, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return main << 16 | sub << 24

    @classmethod
    def from_px4(cls, main: int, sub: int) -> Mode | None:
        for mode in cls:
            if mode.value[0] == main and (main != 4 or mode.value[1] == sub):
                return mode
        return None


#: the mode each ``COM_OBL_RC_ACT`` value leaves offboard for (Altitude and Manual fly as
#: Position here: no sticks)
OFFBOARD_LOSS_MODES = {0: Mode.POSITION, 1: Mode.POSITION, 2: Mode.POSITION, 3: Mode.RTL,
                       4: Mode.LAND, 5: Mode.HOLD}  # fmt: skip


def roll_pitch(q: list[float]) -> tuple[float, float] | None:
    """Roll and pitch of a (w, x, y, z) quaternion; None unless it is a unit quaternion."""
    w, x, y, z = q
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(norm) or abs(norm - 1.0) > 0.05:
        return None
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    return roll, pitch
