"""The vehicle behind the env's acceleration command: one protocol, two implementations.

:class:`PointMass` is the paper's (§4.1): the command is the acceleration, the battery follows its linear drain
model. :class:`Quadrotor` flies :mod:`piezonav.nav.quadrotor`'s rigid body through its cascaded controller: the
command is an acceleration set-point, the battery pays the electrical energy of the motors, and each arm's patch
harvests from the motor speeds. The env calls only the :class:`Dynamics` protocol; what a step hands back is a
:class:`Flight`.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.nav import quadrotor as quad
from piezonav.nav.params import DR_FIELDS, EnvParams, default_table_overrides, leaf, paper_default
from piezonav.nav.power import accel_to_rpm, arm_power_w, harvested_power_w
from piezonav.pytrees import pytree_dataclass

#: The quadrotor's pack: 11.1 V × 2.8 Ah [J] (the paper's §2.12 pack).
PACK_J = 11.1 * 2.8 * 3600.0
#: The speeds [RPM] the quadrotor's default harvest table spans: the whole package table, 4,000–10,000 RPM, which
#: holds the F450's motors from below hover (4,920 RPM; the point mass's table starts at its 5,200) to the top of
#: :func:`~piezonav.nav.quadrotor.f450_params`' speed range (10,000).
QUAD_TABLE_RPM = (4000.0, 10_000.0)
#: The instrumented arms of the quadrotor: all four (the paper's §6.5 deployment: patches at the four arm roots).
QUAD_HARVEST_ARMS = 4
#: The quadrotor's stopping-point reaction time with ``stop_in_arena`` [s]: ``fly``'s two 20 Hz periods and its brake
#: lag, 0.4 s (it tilts before it brakes; ``benchmarks/env/hold_stops.py``, ``deploy.safety.BRAKE_LAG_S``).
QUAD_STOP_REACTION_S = 0.5
#: Length of the (1 − cos) discrete gust [s] — the shape of the discrete gust of MIL-F-8785C / CS-25;
#: the length is an assumption (a gust crossing the drone in a few of its body lengths at flight speed,
#: slow enough for the 20 Hz policy to react).
GUST_S = 2.0


class Flight(NamedTuple):
    """What one step of the dynamics hands the env."""

    pos: jax.Array           # (3,) m
    vel: jax.Array           # (3,) m/s
    rpm: jax.Array           # mean motor speed [RPM] (the climb share counts it)
    motor_rpm: jax.Array     # (4,) motor speeds [RPM]
    arm_power_w: jax.Array   # (4,) W harvested on each arm
    power_w: jax.Array       # W harvested in all (the observation and the reward read it)
    drain_pct: jax.Array     # % of the battery used in this step, harvest credit included (before clipping)


class Dynamics(Protocol):
    """What the env needs of a vehicle. States are pytrees; every method is pure and jit/vmap-able."""

    name: str
    #: The static airframe (:class:`~piezonav.nav.quadrotor.QuadParams`), None for a vehicle whose physics are all
    #: in the traced :class:`EnvParams` (the point mass).
    airframe: quad.QuadParams | None

    def static_key(self) -> tuple:
        """The static configuration, for hashing and equality of the env."""

    def default_overrides(self) -> dict[str, Any]:
        """The env params this vehicle changes from the paper's."""

    def init(self, pos: jax.Array, params: EnvParams, key: jax.Array | None) -> Any:
        """The vehicle at rest at ``pos``; ``key`` draws the episode's randomisation (None: nominal)."""

    def initial_power_w(self, state: Any, params: EnvParams) -> jax.Array:
        """The total harvest [W] at the state :meth:`init` returned, as :meth:`step` computes harvest: the first
        observation's power."""

    def step(self, state: Any, pos: jax.Array, vel: jax.Array, accel_cmd: jax.Array, wind_mps2: jax.Array,
             time: jax.Array, params: EnvParams) -> tuple[Any, Flight]:
        """One env step of ``params.world.dt_s`` under the commanded acceleration and the wind (m/s², per axis) at
        step ``time`` of the episode, from position ``pos`` and velocity ``vel``."""

    def max_power_w(self, params: EnvParams) -> jax.Array:
        """The largest total harvest the tables allow (the observation's power scale)."""

    def rotation(self, state: Any) -> jax.Array | None:
        """Body-to-world rotation matrix (3, 3), or None for a vehicle without attitude."""

    def episode_info(self, state: Any, flight: Flight) -> dict[str, jax.Array]:
        """What this vehicle adds to the step's info (:mod:`piezonav.episodes`)."""


class PointMass:
    """The paper's point mass (§4.1): ``v ← clamp((v + (a + w)·Δt)·(1 − ζ), ‖v‖ ≤ v_max)``, ``p ← p + v·Δt``
    (semi-implicit Euler); the RPM proxy ``rpm_hover + min(‖a‖/a_full, 1)·(rpm_max − rpm_hover)`` of all four
    motors; harvest ``harvest_arms × P(RPM)``; battery drain ``b_hover + k_thrust·‖a‖ − k_harvest·P[mW]`` (%, §3.2).
    The wind costs no battery. Its state is empty: position and velocity are the env's. It reads
    ``params.point_mass`` (and the shared groups), never ``params.quadrotor``."""

    name = "point-mass"
    airframe = None

    def static_key(self) -> tuple:
        return ()

    def default_overrides(self) -> dict[str, Any]:
        return {}

    def init(self, pos: jax.Array, params: EnvParams, key: jax.Array | None) -> tuple:
        return ()

    def initial_power_w(self, state: tuple, params: EnvParams) -> jax.Array:
        """No command yet: the RPM proxy at zero acceleration (``rpm_hover``) through the one-arm table."""
        return harvested_power_w(accel_to_rpm(jnp.float32(0.0), params), params)

    def step(self, state: tuple, pos: jax.Array, vel: jax.Array, accel_cmd: jax.Array, wind_mps2: jax.Array,
             time: jax.Array, params: EnvParams) -> tuple[tuple, Flight]:
        a_norm = jnp.linalg.norm(accel_cmd)
        rpm = accel_to_rpm(a_norm, params)
        p_w = harvested_power_w(rpm, params)
        pm, n_arms, dt = params.point_mass, params.common.harvest_arms, params.world.dt_s
        drain = pm.b_hover_pct + pm.k_thrust_pct_per_mps2 * a_norm - pm.k_harvest_pct_per_mw * p_w * 1e3
        v = (vel + (accel_cmd + wind_mps2) * dt) * (1.0 - pm.drag)
        speed = jnp.linalg.norm(v)
        v = v * jnp.minimum(1.0, params.common.v_max_mps / jnp.maximum(speed, 1e-12))
        arms = jnp.arange(4) < n_arms
        return (), Flight(pos + v * dt, v, rpm, jnp.full(4, rpm), arms * p_w / n_arms, p_w, drain)

    def max_power_w(self, params: EnvParams) -> jax.Array:
        return params.common.harvest_arms * jnp.max(params.point_mass.harvest_power_w)

    def rotation(self, state: tuple) -> None:
        return None

    def episode_info(self, state: tuple, flight: Flight) -> dict[str, jax.Array]:
        return {}


@pytree_dataclass
class QuadrotorState:
    body: quad.QuadState          # the rigid body and its rotors
    arm_harvested_j: jax.Array    # (4,) J harvested on each arm this episode
    energy_used_j: jax.Array      # J drawn from the pack this episode
    scale: jax.Array              # (5,) this episode's airframe multipliers (DR_FIELDS)
    gust: jax.Array               # (4,) this episode's gust: peak acceleration (3,) m/s², start s


class Quadrotor:
    """:mod:`piezonav.nav.quadrotor`'s rigid body (default: the F450 of :func:`~piezonav.nav.quadrotor.f450_params`)
    behind the acceleration set-point. The controller keeps the nominal airframe while the plant flies this
    episode's randomised one (``dr_*`` params); the battery pays the motors' electrical energy less the harvest,
    as a share of :data:`PACK_J`; patch i harvests Σ_j P_ij(rpm_j) (``harvest_frame_w``). It reads
    ``params.quadrotor`` (and the shared groups), never ``params.point_mass``: its motor speeds come from the
    airframe."""

    name = "quadrotor"

    def __init__(self, airframe: quad.QuadParams | None = None):
        self.airframe = quad.f450_params() if airframe is None else airframe
        quad.check_params(self.airframe)

    def static_key(self) -> tuple:
        return tuple(np.asarray(x).tobytes() for x in jax.tree.leaves(self.airframe))

    def default_overrides(self) -> dict[str, Any]:
        """The harvest table on its motors' speeds (:data:`QUAD_TABLE_RPM`), four instrumented arms, its climb speed."""
        return {**default_table_overrides(*QUAD_TABLE_RPM), "harvest_arms": QUAD_HARVEST_ARMS,
                "climb_rpm": self.climb_rpm(), "stop_reaction_s": QUAD_STOP_REACTION_S}

    def climb_rpm(self) -> float:
        """The climb speed [RPM]: the mean motor speed whose thrust accelerates the airframe upward at the point
        mass's climb threshold (its 7,100 RPM, ‖a‖ = 1.73 m/s²), so that "climb share" means the same command on
        both: ω_hover·√(1 + a/g), 5,337 RPM on the F450 (hover 4,920)."""
        pm = {k: paper_default(k) for k in ("climb_rpm", "rpm_hover", "rpm_max", "full_throttle_accel_mps2")}
        a = (pm["climb_rpm"] - pm["rpm_hover"]) / (pm["rpm_max"] - pm["rpm_hover"]) * pm["full_throttle_accel_mps2"]
        hover = float(quad.hover_omega(self.airframe)) * quad.RPM_PER_RAD_S
        return hover * math.sqrt(1.0 + a / quad.G)

    def init(self, pos: jax.Array, params: EnvParams, key: jax.Array | None) -> QuadrotorState:
        """At rest at ``pos``; with a ``key``, this episode's airframe multipliers U(1 − f, 1 + f) for the ``dr_*``
        fractions f (exactly 1 where f = 0) and its gust: peak U(0, dr_gust_mps2) in a uniformly random horizontal
        direction, starting at U(0, episode − GUST_S)."""
        frac = jnp.stack([leaf(params, f) for f in DR_FIELDS])
        u = jnp.zeros(len(DR_FIELDS)) if key is None else jax.random.uniform(key, (len(DR_FIELDS),), minval=-1.0)
        scale = (1.0 + frac * u).astype(jnp.float32)
        g = jnp.zeros(3) if key is None else jax.random.uniform(jax.random.fold_in(key, 1), (3,))
        heading, start = 2.0 * math.pi * g[0], g[2] * jnp.maximum(params.world.max_steps * params.world.dt_s - GUST_S, 0.0)
        peak = params.quadrotor.dr_gust_mps2 * g[1] * jnp.stack([jnp.cos(heading), jnp.sin(heading), 0.0])
        return QuadrotorState(quad.rest_state(pos, quad.randomised(self.airframe, scale)), jnp.zeros(4, jnp.float32),
                              jnp.float32(0.0), scale, jnp.concatenate([peak, start[None]]).astype(jnp.float32))

    def initial_power_w(self, state: QuadrotorState, params: EnvParams) -> jax.Array:
        """The rotors at this episode's hover speed (:func:`~piezonav.nav.quadrotor.rest_state`) through the frame
        table, as :meth:`step` harvests from the motor speeds."""
        return jnp.sum(arm_power_w(state.body.omega * quad.RPM_PER_RAD_S, params))

    def step(self, state: QuadrotorState, pos: jax.Array, vel: jax.Array, accel_cmd: jax.Array, wind_mps2: jax.Array,
             time: jax.Array, params: EnvParams) -> tuple[QuadrotorState, Flight]:
        qp = quad.randomised(self.airframe, state.scale)         # what flies; the controller keeps the nominal airframe
        phase = (time * params.world.dt_s - state.gust[3]) / GUST_S
        gust = jnp.where((phase >= 0) & (phase <= 1), 0.5 * (1.0 - jnp.cos(2.0 * math.pi * phase)), 0.0)
        wind = wind_mps2 + gust * state.gust[:3]
        body, energy_j, omega = quad.agent_step(state.body, accel_cmd, qp.mass_kg * wind, params.world.dt_s, qp,
                                                p_ctrl=self.airframe)
        motor_rpm = omega * quad.RPM_PER_RAD_S
        arm_w = arm_power_w(motor_rpm, params)
        p_w = jnp.sum(arm_w)
        drain = 100.0 * (energy_j - p_w * params.world.dt_s) / PACK_J      # the harvest credit, in joules
        new = QuadrotorState(body, state.arm_harvested_j + arm_w * params.world.dt_s, state.energy_used_j + energy_j,
                             state.scale, state.gust)
        return new, Flight(body.pos, body.vel, jnp.mean(motor_rpm), motor_rpm, arm_w, p_w, drain)

    def max_power_w(self, params: EnvParams) -> jax.Array:
        """Every motor at one speed: the frame table's largest total."""
        on = (jnp.arange(4) < params.common.harvest_arms)[:, None, None]
        return jnp.max(jnp.sum(params.quadrotor.harvest_frame_w * on, axis=(0, 1)))

    def rotation(self, state: QuadrotorState) -> jax.Array:
        return quad.rotation(state.body.quat)

    def episode_info(self, state: QuadrotorState, flight: Flight) -> dict[str, jax.Array]:
        return {"motor_rpm": flight.motor_rpm, "arm_harvested_energy_j": state.arm_harvested_j,
                "energy_used_j": state.energy_used_j}


#: The vehicles by name (the CLI's ``--dynamics``).
DYNAMICS = {"point-mass": PointMass, "quadrotor": Quadrotor}


def make_dynamics(name: str, quad_params: quad.QuadParams | None = None) -> Dynamics:
    """The vehicle ``name`` (a key of :data:`DYNAMICS`); ``quad_params`` only with the quadrotor."""
    if name not in DYNAMICS:
        raise ValueError(f"dynamics = {name!r} is invalid; allowed: {', '.join(DYNAMICS)}")
    if quad_params is not None and name != Quadrotor.name:
        raise ValueError(f"quad_params are for dynamics 'quadrotor', not {name!r}")
    return Quadrotor(quad_params) if name == Quadrotor.name else DYNAMICS[name]()
