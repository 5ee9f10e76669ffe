"""DRL agents in JAX: DQN, PPO and SAC with the whole training loop jitted and vmapped over runs.

One readable file per algorithm (:mod:`~piezonav.agents.dqn`, :mod:`~piezonav.agents.ppo`,
:mod:`~piezonav.agents.sac`; hyperparameters in one frozen dataclass at the top, paper defaults) and
shared pieces: :mod:`~piezonav.agents.networks` (MLPs, squashed Gaussian), :mod:`~piezonav.agents.replay`
(functional replay buffer), :mod:`~piezonav.agents.registry` (the algorithms, the ``Algorithm`` protocol, configs),
:mod:`~piezonav.agents.runner` (chunked jitted training over seeds and env params) with
:mod:`~piezonav.agents.batch`, :mod:`~piezonav.agents.checkpoint` and :mod:`~piezonav.agents.parallel` (worker
processes), :mod:`~piezonav.agents.evaluation`, :mod:`~piezonav.agents.rundir` (run directories),
:mod:`~piezonav.agents.policy` (save/load, ONNX export, latency) and
:mod:`~piezonav.agents.reference_envs` (JAX Pendulum and CartPole on the same env protocol).

The agents know only the functional env protocol (``reset(key, params)``,
``step(key, state, action, params)`` with auto-reset and ``info["final_obs"]``/``info["done"]``), never
the navigation env itself.

Quick start (JAX's XLA flags first, as the ``piezonav`` command does; importing the package sets nothing)::

    from piezonav.xla import configure_xla_cpu
    configure_xla_cpu()
    from piezonav.agents import evaluation, runner
    from piezonav.nav.env import DroneNavEnv
    from piezonav.nav.params import make_params
    res = runner.train("sac", DroneNavEnv(), make_params(), seeds=[42, 123], total_steps=200_000)
    stats = evaluation.evaluate("sac", res.config, DroneNavEnv(), res.policy_params(), make_params(), res.seeds)
"""
