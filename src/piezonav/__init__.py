"""piezonav: energy-autonomous multirotor UAV research.

Layers (data flows one way, top to bottom):

- :mod:`piezonav.harvest` — coupled electromechanical FE model of a quadcopter arm with PZT patches.
- :mod:`piezonav.nav` — energy-aware navigation environment (JAX core, Gymnasium wrapper), A*+PID baseline.
- :mod:`piezonav.agents` — DQN, PPO and SAC in JAX, whole training loop jitted.
- :mod:`piezonav.experiments` — the paper's experiment matrix, statistics, figures and report.
"""

__version__ = "0.1.0"
