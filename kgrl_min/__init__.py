"""kgrl_min: a small library for Knowledge-Grounded RL with KIAN (NeurIPS 2023).

Three parts, lower never importing higher. The library: ``envs`` / ``fetch_envs`` / ``vec``
(MiniGrid and Fetch through Gymnasium), ``knowledge`` (the knowledge-policy interface and
the paper's programs; numpy only, no env module), ``nets``, ``actors`` (KIAN and the
baselines), ``configs`` (both trainers' settings), ``checkpoint``, ``ppo`` / ``sac`` /
``her`` (the algorithms), ``evaluation``. The command line: ``cli`` (``python -m kgrl_min.train``
and ``kgrl_min.evaluate`` are its entry points). The lab: ``lab`` (the paper's
experiments, the sweep and its report; ``python -m kgrl_min.sweep``).

Importing the package pins the numeric libraries to their AVX2 kernels first
(``numerics``), so that a seed gives the same bits on every x86-64 CPU.
"""
from . import numerics

numerics.pin()

__version__ = "0.1.0"
