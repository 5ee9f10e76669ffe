"""The proximity sensors' layouts: which 8 rays the observation's indices 8–15 read.

A layout is static (it changes the compiled program), like the vehicle. Two are defined:

``paper`` (the paper's §3.1 "8-direction obstacle sensing", the reproduction's): six rays fixed in the *world*
(``+x, −x, +y, −y, +z, −z``), then one along the unit goal direction and one along the velocity (the goal
direction while ‖v‖ < 1 mm/s). The last two steer with the goal and the motion: no range sensor can, so a real
frame cannot carry this layout (it would need a map lookup), and the fixed six do not tilt with the attitude.

``body`` (what a real frame carries): eight VL53L1X time-of-flight sensors fixed to the *body*, every one a
standard MAVLink sensor orientation (:mod:`piezonav.deploy.frames`): the six faces — forward, backward, left,
right, up, down — and the two forward diagonals in the horizontal plane, forward-left and forward-right at ±45°.
On the quadrotor the rays turn with its attitude (body → world rotation of
:meth:`~piezonav.nav.dynamics.Dynamics.rotation`, up to the controller's tilt limit); the point mass has no
attitude and holds the env's heading (body x along the world's +x), so there its rays are world-fixed. Mounting:
the F450's centre plates give four faces at the plate edges, one on top and one below (the downward one doubles
as the altimeter a real vehicle flies with), and the two diagonals between the front arms (the arms sit at ±45°
in the X configuration, so the diagonal sensors are mounted on the plate edge between them, looking past the
front propellers: an assumption about the mount, at the VL53L1X's 27° field of view). Why these eight: the arena is
3-D (obstacles above and below the flight level), so the ring keeps the paper's up and down rays; the two rays
that replace the steered ones go where the frame has room for them, between the front arms. The vehicle holds a
fixed heading while its goals lie in every direction, so no horizontal pair is favoured a priori; other layouts
(e.g. a horizontal ring of eight at 45°, without vertical sensing) were not trained. What the layout costs against the paper's:
``benchmarks/reproduce/sensor_layouts.py`` (``benchmarks/reproduce/README.md``, "Sensor layouts").
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

#: The sensors of every layout (the observation's indices 8–15).
NUM_SENSORS = 8

_D = 1.0 / math.sqrt(2.0)
#: The six axis rays: ``+x, −x, +y, −y, +z, −z`` (the paper's world-fixed ones; the body's faces in FLU).
AXIS_RAYS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float32)
#: The body layout's rays in the body frame (x forward, y left, z up): the six faces, forward-left, forward-right.
BODY_RAYS = np.concatenate([AXIS_RAYS, np.array([[_D, _D, 0.0], [_D, -_D, 0.0]], np.float32)])

#: The layouts by name (the CLI's ``--sensors``): name → one line for the help and the report.
SENSOR_LAYOUTS = {
    "paper": "the paper's: 6 world-fixed rays + the goal and velocity directions (no real sensor can steer)",
    "body": "8 body-fixed VL53L1X: the 6 faces + forward-left/right at 45°, turning with the attitude",
}


def check_layout(name: str) -> str:
    """``name`` if it is a layout (a key of :data:`SENSOR_LAYOUTS`), else a ValueError naming the allowed ones."""
    if name not in SENSOR_LAYOUTS:
        raise ValueError(f"sensors = {name!r} is invalid; allowed: {', '.join(SENSOR_LAYOUTS)}")
    return name


def _unit(v: jax.Array, fallback: jax.Array, eps: float) -> jax.Array:
    n = jnp.linalg.norm(v)
    return jnp.where(n > eps, v / jnp.maximum(n, eps), fallback)


def ray_directions(layout: str, pos: jax.Array, vel: jax.Array, goal: jax.Array, rotation: jax.Array | None) -> jax.Array:
    """The layout's 8 unit rays (8, 3) in the world frame, for a vehicle at ``pos`` (m) moving at ``vel`` (m/s)
    toward ``goal`` (m) with body → world ``rotation`` (3, 3; None: the point mass, no attitude)."""
    if layout == "paper":
        goal_dir = _unit(goal - pos, jnp.array([1.0, 0.0, 0.0]), 1e-6)
        vel_dir = _unit(vel, goal_dir, 1e-3)
        return jnp.concatenate([jnp.asarray(AXIS_RAYS), goal_dir[None], vel_dir[None]], axis=0)
    rays = jnp.asarray(BODY_RAYS)
    return rays if rotation is None else rays @ rotation.T
