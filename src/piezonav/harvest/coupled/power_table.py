"""The power table: harvested power per patch, per motor and per tone against motor speed — the one form in which
the arm (:func:`piezonav.harvest.coupled.arm_table.build_lookup`) and the frame
(:func:`piezonav.harvest.coupled.frame_coupled.power_table`) hand their harvest to the mission budget, the CLI and
the navigation env — and :func:`tabulate`, the one builder both use.

Between grid speeds it is linear. Outside them it does not guess: ``extrapolate="error"`` (default) raises
``ValueError`` naming the range, ``"clamp"`` holds the end values.
"""

from __future__ import annotations

import reprlib
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from piezonav.harvest.coupled.system import CoupledSystem
from piezonav.validation import require_choice

EXTRAPOLATION = ("error", "clamp")

#: Format tag of an exported :class:`PowerTable` (``piezonav harvest frame table``).
TABLE_FORMAT = "piezonav.frame_power_table/1"
#: A tabulated solve whose energy balance is off by more than this is a bug, not round-off (≤ 6e-16 measured).
BALANCE_LIMIT = 1e-6


@dataclass(frozen=True, eq=False)
class PowerTable:
    """``power_w[i, j, k, r]``: time-mean power [W] into patch i's own load from motor j's tone k alone at
    ``rpm[r]`` [RPM] (each motor's tones are at distinct frequencies, so a motor's powers add over k).
    ``source``: what it was computed from (study or frame preset).

    With the motors at different speeds every tone has its own frequency and patch i harvests
    Σ_j Σ_k P_ijk(rpm_j) exactly (:meth:`harvest_w`). At one common speed the motors share frequencies:
    :meth:`common_speed` gives the mean over independent random phases (the same sum) and the envelope (all in
    phase); calling the table gives the mean summed over its patches, ``get_harvested_power``'s quantity.
    """

    rpm: np.ndarray
    power_w: np.ndarray
    patches: tuple[str, ...]
    tones: tuple[str, ...]
    source: str = ""
    extrapolate: str = "error"

    def __post_init__(self) -> None:
        require_choice("extrapolate", self.extrapolate, EXTRAPOLATION)

    def per_motor(self) -> np.ndarray:
        """P_ij(rpm) [W], shape (n_patches, n_motors, n_rpm): the env's table."""
        return self.power_w.sum(axis=2)

    def common_speed(self) -> dict[str, np.ndarray]:
        """Per patch (n_patches, n_rpm) with every motor at the same speed: ``mean`` and ``envelope``."""
        return {"mean": self.power_w.sum(axis=(1, 2)), "envelope": self.in_phase().power_w.sum(axis=(1, 2))}

    def in_phase(self) -> PowerTable:
        """The motors all in phase at one speed, as one equivalent motor: P_i0k = (Σ_j √P_ijk)²."""
        return replace(self, power_w=np.sqrt(self.power_w).sum(axis=1, keepdims=True) ** 2)

    def patch(self, name: str) -> PowerTable:
        """The table of one patch."""
        require_choice("patch", name, self.patches)
        i = self.patches.index(name)
        return replace(self, power_w=self.power_w[i:i + 1], patches=(name,))

    def __call__(self, rpm):
        """Power [W] summed over the patches with every motor at ``rpm`` (vectorised; a float for a scalar),
        the mean over independent phases."""
        r = np.asarray(rpm, float)
        self._check_range(r, "rpm")
        total = self.power_w.sum(axis=(1, 2)).sum(axis=0)                # common_speed()["mean"], all patches
        out = np.interp(r.ravel(), self.rpm, total).reshape(r.shape)
        return out if out.ndim else float(out)

    def harvest_w(self, motor_rpm) -> np.ndarray:
        """Power [W] into each patch, shape (…, n_patches), with motor j at ``motor_rpm[…, j]`` [RPM]:
        Σ_j P_ij(rpm_j), linear in the table between grid speeds (exact where the speeds differ; where
        two motors share a speed, the mean over random phases)."""
        r = np.asarray(motor_rpm, float)
        n_motors = self.power_w.shape[1]
        if r.ndim == 0 or r.shape[-1] != n_motors:
            raise ValueError(f"motor_rpm must end in one speed per motor ({n_motors}), got shape {r.shape}")
        self._check_range(r, "motor_rpm")
        per_motor = self.per_motor()
        out = np.zeros(r.shape[:-1] + (per_motor.shape[0],))
        for i in range(per_motor.shape[0]):
            for j in range(n_motors):
                out[..., i] += np.interp(r[..., j], self.rpm, per_motor[i, j])
        return out

    def _check_range(self, r: np.ndarray, name: str) -> None:
        if r.size == 0 or not np.all(np.isfinite(r)) or r.min() <= 0:
            raise ValueError(f"{name} must be finite and > 0, got {r.tolist()!r}")
        lo, hi = self.rpm[0], self.rpm[-1]
        if self.extrapolate == "error" and (r.min() < lo or r.max() > hi):
            raise ValueError(f"{name} must be in the tabulated range [{lo:g}, {hi:g}], got {r.min():g}–{r.max():g}; "
                             "widen the table's speeds or use extrapolate='clamp'")

    def to_json(self, **about) -> dict:
        """The table as JSON-ready data (``power_w`` nested patch × motor × tone × rpm), plus ``about``."""
        return {"format": TABLE_FORMAT, **about, "rpm": self.rpm.tolist(), "patches": list(self.patches),
                "tones": list(self.tones), "power_w": self.power_w.tolist()}

    @classmethod
    def from_json(cls, data: dict, where: str = "power table") -> PowerTable:
        """Inverse of :meth:`to_json`; a foreign or damaged file is a ``ValueError`` naming what is wrong."""
        if not isinstance(data, dict) or data.get("format") != TABLE_FORMAT:
            raise ValueError(f"{where}: not a piezonav frame power table (format must be {TABLE_FORMAT!r})")
        rpm, power = (_json_field(data, k, lambda v: np.asarray(v, float), where) for k in ("rpm", "power_w"))
        patches, tones = (_json_field(data, k, _names, where) for k in ("patches", "tones"))
        if rpm.ndim != 1 or len(rpm) < 2 or not np.all(np.isfinite(rpm)) or rpm[0] <= 0 or np.any(np.diff(rpm) <= 0):
            raise ValueError(f"{where}: rpm must be ≥ 2 finite increasing speeds > 0, got {reprlib.repr(data['rpm'])}")
        if power.shape[:1] + power.shape[2:] != (len(patches), len(tones), len(rpm)) or power.ndim != 4:
            raise ValueError(f"{where}: power_w must be patches × motors × tones × rpm, got shape {power.shape}")
        if not np.all(np.isfinite(power)) or power.min() < 0:
            raise ValueError(f"{where}: power_w must be finite and ≥ 0")
        return cls(rpm, power, patches, tones, str(data.get("preset", "")))


def _names(value) -> tuple[str, ...]:
    if not isinstance(value, list):
        raise TypeError(f"a list of names expected, got {reprlib.repr(value)}")
    return tuple(map(str, value))


def _json_field(data: dict, name: str, convert, where: str):
    """``convert(data[name])``; a missing or malformed field a ``ValueError`` naming it."""
    if name not in data:
        raise ValueError(f"{where}: missing or malformed field {name} (absent)")
    try:
        return convert(data[name])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: missing or malformed field {name} ({exc})") from None


@dataclass(frozen=True)
class ToneLoad:
    """One tone of one motor at one speed: ``speed`` (index into the table's speeds), frequency [Hz], ``motor`` and
    ``tone`` (indices into the table's motors and tone names), complex ``force`` on the system's DOFs (n,) [N]."""

    speed: int
    freq_hz: float
    motor: int
    tone: int
    force: np.ndarray


#: How :func:`tabulate` solves: ``direct`` factorises each frequency (any structure: the frame, whose free hub's
#: rigid-body modes make a modal basis too coarse); ``modal`` solves every tone of every speed at once in the
#: system's modal basis (:meth:`CoupledSystem.solve_modal`, exact where the eigen-decomposition is: the clamped arm).
#: On the arm the two agree to 5.8e-6 (f450 P1) and modal builds a table 14–19× faster
#: (``benchmarks/harvest/modal_vs_direct.py``).
SOLVERS = ("direct", "modal")


def tabulate(system: CoupledSystem, rpm, tone_loads: Sequence[ToneLoad], patches: Sequence[str],
             tones: Sequence[str], n_motors: int, loads_ohm, source: str = "", extrapolate: str = "error",
             solver: str = "direct") -> PowerTable:
    """The :class:`PowerTable` of ``system`` (each patch on its own ``loads_ohm`` load) on the speeds ``rpm``
    [RPM]: every tone of ``tone_loads`` solved by ``solver`` (:data:`SOLVERS`; ``direct`` solves the tones of
    one speed that share a frequency together, one factorisation), each patch's power booked to its motor and
    tone; ``RuntimeError`` where a solve's energy balance exceeds :data:`BALANCE_LIMIT`."""
    require_choice("solver", solver, SOLVERS)
    rpm = np.atleast_1d(np.asarray(rpm, float))
    loads = np.broadcast_to(np.asarray(loads_ohm, float), (system.n_patches,))
    out = np.zeros((system.n_patches, n_motors, len(tones), len(rpm)))
    booked = [(tone.speed, tone) for tone in tone_loads]
    if solver == "modal":
        freqs = np.array([tone.freq_hz for _, tone in booked])
        sol = system.solve_modal(freqs, np.stack([tone.force for _, tone in booked]), loads)
        _check_balance(sol.energy_balance_error, freqs)
        powers = sol.load_power_w
    else:
        groups: dict[tuple[int, float], list[int]] = defaultdict(list)
        for i, (r, tone) in enumerate(booked):
            groups[(r, round(tone.freq_hz, 9))].append(i)
        powers = np.zeros((len(booked), system.n_patches))
        for members in groups.values():
            freq = booked[members[0]][1].freq_hz
            sol = system.solve_direct(freq, np.stack([booked[i][1].force for i in members], axis=1), loads)
            _check_balance(sol.energy_balance_error, np.full(len(members), freq))
            powers[members] = sol.load_power_w
    for (r, tone), power in zip(booked, powers, strict=True):
        out[:, tone.motor, tone.tone, r] = power
    return PowerTable(rpm, out, tuple(patches), tuple(tones), source, extrapolate)


def _check_balance(errors: np.ndarray, freqs_hz: np.ndarray) -> None:
    """``RuntimeError`` naming the frequency [Hz] of the worst energy-balance residual above :data:`BALANCE_LIMIT`."""
    worst = int(np.argmax(errors))
    if errors[worst] > BALANCE_LIMIT:
        raise RuntimeError(f"energy balance violated ({errors[worst]:.1e}) at {freqs_hz[worst]:.1f} Hz")
