"""A flight as the harvest sees it: phases of motor speed (§2.12's 10-minute default mission), and the sensor load
the harvest is set against (the paper's 8 × VL53L1X proximity sensors, 5 mW in all, as it states)."""

from __future__ import annotations

from dataclasses import dataclass

from piezonav.validation import require_positive

SENSOR_LOAD_W = 5e-3


@dataclass(frozen=True)
class FlightPhase:
    """``duration_s`` [s] at ``rpm``, ramping to ``rpm_end`` if given."""

    name: str
    duration_s: float
    rpm: float
    rpm_end: float | None = None

    def __post_init__(self) -> None:
        require_positive(f"phase {self.name}: duration_s", self.duration_s)
        require_positive(f"phase {self.name}: rpm", self.rpm)
        if self.rpm_end is not None:
            require_positive(f"phase {self.name}: rpm_end", self.rpm_end)


def default_mission() -> tuple[FlightPhase, ...]:
    """A 10-minute profile: take-off, hover, four climb–hover–descent cycles, landing (600 s)."""
    cycle = (FlightPhase("climb", 30, 7100), FlightPhase("hover", 45, 5200), FlightPhase("descent", 30, 4600))
    return (
        FlightPhase("take-off", 20, 9000),
        FlightPhase("hover", 150, 5200),
        *(phase for _ in range(4) for phase in cycle),
        FlightPhase("landing", 10, 5200, 4600),
    )
