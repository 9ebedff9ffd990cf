"""kgrl_min: a small library for Knowledge-Grounded RL with KIAN (NeurIPS 2023).

Modules, one concern each: ``envs`` (MiniGrid and Fetch through Gymnasium), ``knowledge``
(the knowledge-policy interface and the paper's programs), ``nets`` (encoder, MLPs),
``actors`` (KIAN and baselines), ``ppo`` (training), ``checkpoint`` (safe save/load),
``train`` / ``evaluate`` (the command line).

Importing the package pins the numeric libraries to their AVX2 kernels first
(``numerics``), so that a seed gives the same bits on every x86-64 CPU.
"""
from . import numerics

numerics.pin()

__version__ = "0.1.0"
