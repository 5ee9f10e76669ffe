"""Deployable policies: save/load the actor, deterministic action, ONNX export, latency.

A saved policy is one ``.npz`` holding the actor's weights (keys ``params/Dense_i/kernel`` …) and a
``meta`` JSON record (algorithm, its config, observation/action sizes). The deterministic action is
the one used in evaluation: SAC tanh(mean), PPO clip(tanh-mean), DQN argmax Q.

The ONNX graph is built directly from the weights with the ``onnx`` helper API
(Gemm/Relu layers plus the head the algorithm's ``ACTOR_HEAD`` names, :data:`ONNX_HEADS`), so it has no
dependency on any exporter; input ``obs`` (float32 ``[N, observation_size]``), output ``action`` (float32
``[N, action_size]``, or int64 ``[N]`` for an argmax head: DQN).
"""

from __future__ import annotations

import dataclasses
import json
import statistics
import time
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from piezonav.agents.common import config_from_dict, read_npz_record
from piezonav.agents.networks import mlp_layers
from piezonav.agents.registry import config_to_dict, get_algorithm
from piezonav.files import atomic_write_bytes, jsonable

POLICY_FORMAT = "piezonav-policy/1"
#: The ONNX ``metadata_props`` key of an exported policy's training record (algorithm, env spec).
ONNX_METADATA_KEY = "piezonav"


@dataclass(frozen=True)
class EnvSpec:
    """The env sizes a policy needs (stands in for the env object)."""

    observation_size: int
    action_size: int
    num_actions: int
    discrete: bool

    @classmethod
    def of(cls, env) -> EnvSpec:
        return cls(int(env.observation_size), int(env.action_size), int(getattr(env, "num_actions", 0)),
                   bool(env.discrete))


@dataclass
class Policy:
    algo: str
    config: Any
    spec: EnvSpec
    params: Any

    def __post_init__(self):
        # The weights are float32 whatever products training used (``matmul_dtype``); a deployed policy
        # computes in float32, as its ONNX graph does.
        mod = get_algorithm(self.algo)
        cfg = dataclasses.replace(self.config, matmul_dtype="float32")
        self._act = jax.jit(lambda p, o: mod.deterministic_action(cfg, self.spec, p, o))

    def act(self, obs) -> np.ndarray:
        """Deterministic action for one observation ``(obs_size,)`` or a batch ``(N, obs_size)``."""
        return np.asarray(self._act(self.params, jnp.asarray(obs, jnp.float32)))


def _flatten(tree: dict, prefix: str = "") -> dict:
    """Nested dict of arrays → ``{"a/b/c": array}``."""
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}/"))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _unflatten(flat: dict) -> dict:
    """Inverse of :func:`_flatten`."""
    tree: dict = {}
    for path, v in flat.items():
        *parents, leaf = path.split("/")
        node = tree
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = v
    return tree


def save_policy(path: str, policy: Policy) -> None:
    flat = _flatten(jax.device_get(policy.params))
    meta = {"format": POLICY_FORMAT, "algo": policy.algo, "config": config_to_dict(policy.config),
            "spec": policy.spec.__dict__}
    arrays = {k: np.asarray(v) for k, v in flat.items()}
    arrays["meta"] = np.frombuffer(json.dumps(jsonable(meta)).encode(), dtype=np.uint8)
    atomic_write_bytes(path, lambda f: np.savez(f, **arrays))


def load_policy(path: str) -> Policy:
    files, meta = read_npz_record(path, "policy file", POLICY_FORMAT)
    params = _unflatten({k: jnp.asarray(v) for k, v in files.items()})
    return Policy(meta["algo"], config_from_dict(get_algorithm(meta["algo"]).Config, meta["config"]),
                  EnvSpec(**meta["spec"]), params)


# ── ONNX ────────────────────────────────────────────────────────────────────────────────────────

def _tanh_head(x: str, n_act: int):
    """The action is tanh of the whole output (PPO's mean)."""
    from onnx import TensorProto, helper

    return [], [helper.make_node("Tanh", [x], ["action"])], helper.make_tensor_value_info(
        "action", TensorProto.FLOAT, ["N", n_act])


def _tanh_first_half_head(x: str, n_act: int):
    """The output is (mean, log σ); the action is tanh(mean), its first ``n_act`` entries (SAC)."""
    from onnx import TensorProto, helper, numpy_helper

    inits = [numpy_helper.from_array(np.array([0], np.int64), "s0"),
             numpy_helper.from_array(np.array([n_act], np.int64), "s1"),
             numpy_helper.from_array(np.array([1], np.int64), "ax")]
    nodes = [helper.make_node("Slice", [x, "s0", "s1", "ax"], ["mean"]), helper.make_node("Tanh", ["mean"], ["action"])]
    return inits, nodes, helper.make_tensor_value_info("action", TensorProto.FLOAT, ["N", n_act])


def _argmax_head(x: str, n_act: int):
    """The output is one value per action; the action is the index of the largest, int64 ``[N]`` (DQN's greedy)."""
    from onnx import TensorProto, helper

    return [], [helper.make_node("ArgMax", [x], ["action"], axis=1, keepdims=0)], helper.make_tensor_value_info(
        "action", TensorProto.INT64, ["N"])


#: The ONNX graph of each actor head (an algorithm's ``ACTOR_HEAD``): ``head(x, action_size)`` → (initialisers,
#: nodes, the ``action`` output) that turn the last layer's output ``x`` into the deterministic action.
ONNX_HEADS = {"tanh": _tanh_head, "tanh_first_half": _tanh_first_half_head, "argmax": _argmax_head}


def to_onnx(policy: Policy, metadata: dict | None = None):
    """The policy's deterministic action as an ``onnx.ModelProto`` (requires the ``onnx`` extra); ``metadata``
    (JSON-able: what the policy was trained on) goes into the model's ``metadata_props`` under ``piezonav``."""
    try:
        import onnx
        from onnx import TensorProto, helper, numpy_helper
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ValueError("ONNX export needs the 'onnx' extra: pip install 'piezonav[onnx]'") from exc

    inits, nodes, x = [], [], "obs"
    layers = mlp_layers(policy.params)
    for i, (w, b) in enumerate(layers):
        inits += [numpy_helper.from_array(w.astype(np.float32), f"W{i}"),
                  numpy_helper.from_array(b.astype(np.float32), f"b{i}")]
        nodes.append(helper.make_node("Gemm", [x, f"W{i}", f"b{i}"], [f"h{i}"]))
        x = f"h{i}"
        if i < len(layers) - 1:
            nodes.append(helper.make_node("Relu", [x], [f"r{i}"]))
            x = f"r{i}"
    head_inits, head_nodes, out = ONNX_HEADS[get_algorithm(policy.algo).ACTOR_HEAD](x, policy.spec.action_size)
    inits += head_inits
    nodes += head_nodes
    inp = helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", policy.spec.observation_size])
    graph = helper.make_graph(nodes, f"piezonav_{policy.algo}_actor", [inp], [out], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)],
                              producer_name="piezonav")
    model.ir_version = min(model.ir_version, 9)
    if metadata is not None:
        helper.set_model_props(model, {ONNX_METADATA_KEY: json.dumps(jsonable(metadata))})
    onnx.checker.check_model(model)
    return model


def export_onnx(policy: Policy, path: str, metadata: dict | None = None) -> None:
    model = to_onnx(policy, metadata)
    atomic_write_bytes(path, model.SerializeToString())


def onnx_session(path_or_model):
    """An onnxruntime CPU session (single-threaded: single-observation inference)."""
    try:
        import onnxruntime as ort
    except ImportError as exc:  # pragma: no cover
        raise ValueError("ONNX inference needs the 'onnx' extra: pip install 'piezonav[onnx]'") from exc
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    src = path_or_model if isinstance(path_or_model, str) else path_or_model.SerializeToString()
    return ort.InferenceSession(src, opts, providers=["CPUExecutionProvider"])


def measure_latency(fn, obs: np.ndarray, repeats: int = 2000, warmup: int = 50) -> dict:
    """Median/p90 wall time of ``fn(obs)`` for a single observation, in milliseconds."""
    for _ in range(warmup):
        fn(obs)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn(obs)
        times.append((time.perf_counter() - t) * 1e3)
    times.sort()
    return {"median_ms": statistics.median(times), "p90_ms": times[int(0.9 * len(times))],
            "repeats": repeats}
