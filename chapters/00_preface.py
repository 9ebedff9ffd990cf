# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Preface
#
# This book rebuilds one paper from the ground up: *Knowledge-Grounded Reinforcement Learning*
# and its actor, the **Knowledge-Inclusive Attention Network (KIAN)**, from Chiu, Tuan, Wang and
# Yip, [*Flexible Attention-Based Multi-Policy Fusion for Efficient Deep Reinforcement
# Learning*](https://arxiv.org/abs/2210.03729) (NeurIPS 2023). Every chapter is a notebook you
# can run. Each one derives a piece of the method
# from the paper's equations, builds it in a few lines of NumPy or PyTorch, checks it with
# `assert`s, and then checks that it is *the same thing* as the small library `kgrl_min` that the
# later chapters stand on. Nothing in the plots is typed in by hand: every number is computed by
# the notebook that shows it.
#
# ## What KGRL is, in one paragraph
#
# In ordinary reinforcement learning (RL) an agent starts from nothing and learns from reward
# alone. People rarely learn that way: we are told rules of thumb ("pick up the key, then open
# the door") that are useful but not complete. **Knowledge-grounded RL** gives the agent a set
# $\mathcal{G} = \{\pi_{g_1}, \dots, \pi_{g_n}\}$ of such *knowledge policies*, each a map from
# states to actions that may be poor on its own, and asks for an agent that
#
# * learns its own *inner* policy $\pi_{in}$ where the knowledge falls short (knowledge-acquirable),
# * needs fewer samples than plain RL (sample-efficient),
# * transfers to similar tasks (generalizable),
# * can reuse policies learned on other tasks (compositional), and
# * copes with policies being added or removed while it learns (incremental).
#
# KIAN meets these by giving every policy, inner or external, a learned *key* vector and letting a
# state-dependent *query* attend over the keys; the attention weights mix the policies' action
# distributions. How the mixing is done matters: Chapter 4 shows, with numbers, why the obvious
# weighted average makes a maximum-entropy learner ignore its knowledge, and how the paper fixes it.
#
# ## Who this is for
#
# Readers who know Python and NumPy, have met PyTorch, and know what a Markov decision process
# and a policy gradient are. Chapter 2 rebuilds PPO, so you need not have implemented it before.
#
# ## The chapters
#
# | | chapter | what you build |
# |---|---|---|
# | 1 | [The KGRL problem](01_kgrl_problem.md) | the KGMDP, MiniGrid, the eight knowledge programs, and how far they get alone |
# | 2 | [PPO from scratch](02_ppo_from_scratch.md) | GAE and the clipped objective, checked against `kgrl_min.ppo` |
# | 3 | [Knowledge keys and the query](03_keys_and_query.md) | embedding-based attention (eqs. 1-2) and its properties |
# | 4 | [Fusing discrete policies](04_fusing_discrete.md) | entropy imbalance, the modified fusion, KIAN's discrete actor |
# | 5 | [Training KIAN on MiniGrid](05_kian_minigrid.md) | KIAN against PPO, PPO+BC, KoGuN, A2T and BC; what it attends to |
# | 6 | [Fusing continuous policies](06_continuous_fusion.md) | Gaussian mixtures, Props. 4.2-4.5, the Gumbel choice, eq. (8) |
# | 7 | [SAC, HER and KIAN on Fetch](07_sac_her_fetch.md) | soft actor-critic with hindsight replay; KIAN on a robot arm |
# | 8 | [Bring your own knowledge](08_your_own_knowledge.md) | a new program, validated, plugged in, watched |
# | 9 | [Results](09_results.md) | every claim of the paper's experiments beside our measurement |
# | 10 | [What makes KIAN work](10_what_makes_kian_work.md) | the paper's text against its reference code, one option per difference, read from stored runs |
#
# The appendix holds the [proof notebooks](../proofs/appendix.md): each proposition of the paper
# checked symbolically with SymPy, with a verdict. The [notation page](../notation.md) lists every
# symbol with its name in the code, the key equations and Algorithm 1 in pseudocode; the chapters
# link their equation numbers there.
#
# ## Which library does what
#
# * [Gymnasium](https://gymnasium.farama.org) runs environments and batches copies of them
#   (`gymnasium.vector.SyncVectorEnv`), so that every policy sees a batch of observations.
# * [MiniGrid](https://minigrid.farama.org) provides the grid worlds; its `ImgObsWrapper` keeps the
#   agent's 7 x 7 egocentric view.
# * [PyTorch](https://pytorch.org) holds the networks; [NumPy](https://numpy.org) runs the
#   knowledge programs over a whole batch at once.
# * [Matplotlib](https://matplotlib.org) draws every figure; [tqdm](https://tqdm.github.io) shows
#   training progress.
# * [Jupytext](https://jupytext.readthedocs.io) lets the chapters live as plain `.py` files;
#   [nbmake](https://github.com/treebeardtech/nbmake) runs them as tests;
#   [mdBook](https://rust-lang.github.io/mdBook/) renders this book, and
#   [KaTeX](https://katex.org) typesets its math when the book is built, so it reads offline.
#
# ## How to run a chapter
#
# The chapters are Jupytext "percent" notebooks: ordinary Python files whose cells start with
# `# %%`. Any of these works, from the repository root after the set-up in the README:
#
# * **Jupyter**: `pip install jupyterlab` (it is not in `requirements.txt`), start `jupyter lab`,
#   then open `chapters/01_kgrl_problem.py` *as a notebook* (right-click, "Open With",
#   "Notebook"; Jupytext, which is installed, adds that option).
# * **VS Code**: open the file; the `# %%` markers become runnable cells ("Run Cell").
# * **Plain Python**: `python chapters/01_kgrl_problem.py` runs it top to bottom (figures are
#   drawn but not shown).
#
# Each chapter finds `kgrl_min` by itself when run from anywhere inside the checkout.
#
# ## Budgets
#
# One switch sets how much compute a chapter spends, the environment variable `KGRL_BUDGET`:
#
# | `KGRL_BUDGET` | meant for | time per chapter |
# |---|---|---|
# | `smoke` | CI: every cell runs, learning is not expected | seconds |
# | `tutorial` (default) | reading on a laptop CPU: learning visibly happens | a minute or a few |
# | `paper` | the paper's frame counts and seeds | hours to days on a CPU |
#
# For example `KGRL_BUDGET=smoke python chapters/05_kian_minigrid.py`. A budget changes sizes
# (frames, seeds, episodes), never which checks run. Every chapter ends by printing how long it
# took, and the last page of the book lists the times of the build you are reading.
#
# ## What a chapter asserts
#
# No chapter bets on one run. A training run is a long chain of floating-point sums, and the
# same seed on another CPU, or the next seed on the same one, can give another curve; what one
# run happened to do is shown and printed, and the text around it is generated from the
# printed numbers, but it is not asserted. What the chapters do assert:
#
# * what is deterministic: a piece built from scratch equals the library's, a loss equals its
#   formula, shapes, a program's output, exact mathematics;
# * sampling and training outcomes only where they are robust: across several seeds, with a
#   margin that was checked at other seeds too, or read from the multi-seed runs stored in
#   `results/` (Chapters 5, 7, 9 and 10). A claim that needs more evidence than a build has
#   (seeds, frames) says it was *not tested at this size* instead of passing silently
#   (`kgrl_min.claims`).
#
# Every seed a chapter uses is written as `seed(base)` (`kgrl_min.budget`): the base plus the
# environment variable `KGRL_SEED_OFFSET` (default 0). Building the book with
# `KGRL_SEED_OFFSET=1`, `2`, ... runs every chapter on other seeds, and every check must still
# pass. Seeds that *select* stored runs in `results/` are data, not draws, and stay as they are.
# And `import kgrl_min` comes first in every notebook: it pins NumPy's and PyTorch's kernels to
# their AVX2 versions (`kgrl_min.numerics`), so that one seed gives the same bits on every
# x86-64 CPU.
#
# The chapters' own runs are small. The paper-scale runs (the paper's frames and seeds) are made
# by the sweep runner (`python -m kgrl_min.sweep`), stored with their provenance in the
# repository's `results/` folder, and drawn beside the live runs where a chapter shows one of
# the paper's experiments; the [Results](09_results.md) page compares them with the paper.
#
# The cell below records the machine this copy of the book was executed on.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # scripts/install.sh installs kgrl_min

import os
import platform
import time

from kgrl_min.budget import current_budget, seed_offset

T0 = time.perf_counter()
BUDGET = current_budget()


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


import gymnasium
import matplotlib
import minigrid
import numpy
import torch

from kgrl_min import numerics

print(f"budget        {BUDGET}, seed offset {seed_offset()}")
print(f"machine       {cpu_name()}, {os.cpu_count()} core(s) visible")
system = f"{platform.system()} {platform.release()}"
print(f"system        {system}, Python {platform.python_version()}")
for mod in (kgrl_min, torch, numpy, gymnasium, minigrid, matplotlib):
    print(f"{mod.__name__:13} {mod.__version__}")
pins = numerics.state()  # what kgrl_min.numerics put in force
print(f"numerics      {pins.get('mode')}, torch kernels "
      f"{pins.get('torch_cpu_capability')}, portable {pins.get('portable')}")

# %% [markdown]
# ## One habit: one torch thread
#
# The networks in this book are tiny (a three-layer convolution over a 7 x 7 image). On a small
# CPU, PyTorch's default of one thread per core *slows them down*: the threads spend more time
# synchronising than computing. The next cell measures it on your machine, with the same
# convolution the MiniGrid chapters use, so you can see the effect rather than take it on trust.
# `kgrl_min` sets one thread while it trains (its `PPOConfig.threads`).

# %%
import torch.nn as nn


def time_conv(threads: int, reps: int) -> float:
    torch.set_num_threads(threads)
    net = nn.Sequential(
        nn.Conv2d(3, 16, 2),
        nn.ReLU(),
        nn.MaxPool2d(2),
        nn.Conv2d(16, 32, 2),
        nn.ReLU(),
        nn.Conv2d(32, 64, 2),
        nn.ReLU(),
    )
    x = torch.rand(16, 3, 7, 7)
    with torch.no_grad():
        net(x)
        t = time.perf_counter()
        for _ in range(reps):
            net(x)
    return (time.perf_counter() - t) / reps * 1e3


reps = 20 if BUDGET == "smoke" else 200
ms = {n: time_conv(n, reps) for n in sorted({1, min(2, os.cpu_count() or 1)})}
for n, t in ms.items():
    print(f"{n} thread(s): {t:.3f} ms per forward pass of a batch of 16")
torch.set_num_threads(1)
assert torch.get_num_threads() == 1

# %% [markdown]
# ## Conventions
#
# * Equation numbers are those of the paper, as LaTeX numbers its source: (1)-(2) attention,
#   (3) the weighted mixture, (4) the two-Gaussian mixture of Prop. 4.2, (5)-(7) the modified
#   discrete fusion, (8)-(9) the modified and the exact continuous probability. Propositions
#   keep the paper's names (Prop. 4.1 ... 4.5).
# * Where the paper is ambiguous, or its public code does something else, the chapter says so and
#   says which choice `kgrl_min` makes.
# * Shapes are written (B, ...) for a batch of B states, K for the number of knowledge policies,
#   $d_a$ for the number of actions and $d_k$ for the key size.
#
# ## Summary
#
# * KGRL = RL plus a set of imperfect knowledge policies; KIAN = attention over one learned key per
#   policy, driven by a state-dependent query.
# * Chapters are runnable `.py` notebooks; `KGRL_BUDGET` trades time for learning.
#
# ## Exercises
#
# 1. Run this chapter with `KGRL_BUDGET=smoke` and with the default; compare the times printed
#    below.
# 2. Raise the thread count in `time_conv` to the number of cores of your machine. At what batch
#    size does more than one thread start to pay off?

# %%
elapsed = time.perf_counter() - T0
print(f"This chapter ran in {elapsed:.1f} s at budget {BUDGET!r} on {cpu_name()}.")
