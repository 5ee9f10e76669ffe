"""A trained policy ready to fly: from a run directory (the JAX actor) or its ONNX export (onnxruntime), with the
env it was trained on (the observation's scales, the action's meaning)."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass

import jax
import numpy as np

from piezonav.agents import rundir
from piezonav.agents.policy import ONNX_METADATA_KEY, load_policy, onnx_session
from piezonav.agents.registry import get_algorithm
from piezonav.nav.env import DroneNavEnv, env_from_settings, spec_settings
from piezonav.nav.params import EnvParams


@dataclass
class FlightPolicy:
    """``act(obs) → action`` (the deterministic one: a (3,) float array in [−1, 1], or an int index for DQN), the
    env it was trained on, and where it came from."""

    act: Callable[[np.ndarray], np.ndarray]
    env: DroneNavEnv
    params: EnvParams
    algo: str
    source: str
    seed: int | None = None      # the training seed of a run's policy

    def __post_init__(self):
        self._observe = jax.jit(self.env.observation)
        self._accel = jax.jit(self.env.accel_from_action)

    def observe(self, goal, pos, vel, battery_pct, sensors, power_w) -> np.ndarray:
        """The env's observation from its physical parts (:meth:`DroneNavEnv.observation`)."""
        return np.asarray(self._observe(np.asarray(goal, np.float32), np.asarray(pos, np.float32),
                                        np.asarray(vel, np.float32), np.float32(battery_pct),
                                        np.asarray(sensors, np.float32), np.float32(power_w), self.params))

    def accel_enu(self, action) -> np.ndarray:
        """The acceleration set-point [m/s², env frame] an action asks for (the env's own scaling)."""
        return np.asarray(self._accel(action, self.params), float)


def run_env_spec(run_dir: str, conf: dict | None = None) -> tuple[str, dict]:
    """``(algo, env spec)`` of a navigation run directory (``conf``: its config, if already read)."""
    conf = rundir.read_config(run_dir) if conf is None else conf
    if conf["env"].get("name") != "nav":
        raise ValueError(f"run {run_dir!r} trained on env {conf['env'].get('name')!r}; only nav policies fly")
    return conf["algo"], conf["env"]


def _env_of(algo: str, env_spec: dict) -> tuple[DroneNavEnv, EnvParams]:
    """The env a policy of ``algo`` was trained on, from its recorded spec (the action space is the algorithm's)."""
    return env_from_settings(spec_settings(env_spec), discrete=get_algorithm(algo).DISCRETE)


def load_flight_policy(path: str, seed: int | None = None) -> FlightPolicy:
    """The policy of ``path``: a run directory (its ``seed``'s policy, default the first seed) or an ``.onnx`` file
    written by ``piezonav export`` (its metadata names the env)."""
    if os.path.isdir(path):
        conf = rundir.read_config(path)
        algo, env_spec = run_env_spec(path, conf)
        seed = rundir.run_seed(conf, seed)
        policy = load_policy(rundir.policy_path(path, seed))
        env, params = _env_of(algo, env_spec)
        return FlightPolicy(policy.act, env, params, algo, f"{path} (seed {seed}, JAX)", seed)
    if not path.endswith(".onnx") or not os.path.isfile(path):
        raise ValueError(f"policy = {path!r} is invalid; allowed: a run directory or an .onnx file from `piezonav export`")
    session = onnx_session(path)
    props = session.get_modelmeta().custom_metadata_map
    if ONNX_METADATA_KEY not in props:
        raise ValueError(f"policy = {path!r} has no piezonav metadata (export it with `piezonav export RUN_DIR`)")
    meta = json.loads(props[ONNX_METADATA_KEY])
    env, params = _env_of(meta["algo"], meta["env"])

    def act(obs):
        out = session.run(None, {"obs": np.asarray(obs, np.float32).reshape(1, -1)})[0]
        return out[0]

    return FlightPolicy(act, env, params, meta["algo"], f"{path} (onnxruntime)", meta.get("seed"))
