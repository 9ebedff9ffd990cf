"""The command line: flags, their checks, the run folder and resume.

``python -m kgrl_min.train`` and ``python -m kgrl_min.evaluate`` are thin entry points
into :mod:`kgrl_min.cli.train` and :mod:`kgrl_min.cli.evaluate`. The library below
(envs, knowledge, actors, ppo, sac, evaluation) keeps no argparse code; the lab drives
training only through this command line, in its own processes.
"""
