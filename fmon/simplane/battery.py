"""The plane's battery: drains with time and thrust (``fmon simplane``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class Battery:
    """A 4S LiPo: current from avionics plus thrust, voltage from the charge left."""

    capacity_mah: float = 16000.0
    used_mah: float = 0.0
    current_a: float = 0.5
    IDLE_A = 0.5  #: avionics, camera, radio
    FULL_THRUST_A = 40.0  #: motor at thrust 1

    def drain(self, dt_s: float, thrust: float, motor_on: bool) -> None:
        self.current_a = self.IDLE_A + (self.FULL_THRUST_A * thrust**1.5 if motor_on else 0.0)
        self.used_mah += self.current_a * dt_s / 3.6

    @property
    def remaining(self) -> float:
        """0..1."""
        return max(0.0, 1.0 - self.used_mah / self.capacity_mah)

    @property
    def cell_mv(self) -> int:
        return int(3300 + 900 * self.remaining)
