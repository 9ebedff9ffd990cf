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
# # 8. Bring your own knowledge
#
# **Overview.** The point of knowledge keys is that *anyone* can add a policy. This chapter writes a
# new MiniGrid program from scratch, shows the checks that catch a broken one before it can poison
# training, plugs the new program into KIAN, both from the start and into an agent that has already
# trained without it, and watches how much attention it earns.
#
# Libraries: NumPy for the program, `kgrl_min.knowledge` for the interface and validation,
# `kgrl_min.ppo` for training, Matplotlib for the plots.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # scripts/install.sh installs kgrl_min

import copy
import textwrap
import time

from kgrl_min.budget import current_budget, seed, seed_offset

T0 = time.perf_counter()
BUDGET = current_budget()

import matplotlib.pyplot as plt
import numpy as np
import torch
from minigrid.core.constants import OBJECT_TO_IDX

from kgrl_min.envs import make_env
from kgrl_min.knowledge import (
    KnowledgeError,
    KnowledgePolicy,
    KnowledgeSet,
    knowledge_for,
    knowledge_policy,
)
from kgrl_min.plotting import book_style, show, width
from kgrl_min.ppo import train

book_style()

torch.set_num_threads(1)
print("budget:", BUDGET, "| seed offset:", seed_offset())

# %% [markdown]
# ## The contract
#
# A discrete knowledge policy maps a **batch** of observations to a batch of distributions:
# `(B, 7, 7, 3)` uint8 views in, `(B, d_a)` rows of the probability simplex out. That is the
# whole interface (Sec. 3: $\pi_g: \mathcal{S} \to \Delta^{d_a}$). Write a function and wrap it with
# the `knowledge_policy` decorator, or subclass `KnowledgePolicy` and give it a `name`.
#
# Chapter 1 showed where DoorKey's three rules are silent: when none of key, door or goal is in
# view, all three return the uniform distribution, and the agent stumbles about. A natural fourth
# rule: **look around**. If nothing the task cares about is in view, turn (left, say) to scan the
# room; otherwise have no opinion.

# %%
LEFT = 0
INTERESTING = [OBJECT_TO_IDX[o] for o in ("key", "door", "goal")]


@knowledge_policy(name="look_around")
def look_around(obs: np.ndarray) -> np.ndarray:
    """Turn left when no key, door or goal is in view; no opinion (uniform)
    otherwise."""
    seen = np.isin(obs[..., 0], INTERESTING).any(axis=(1, 2))  # (B,)
    out = np.full((len(obs), 7), 1 / 7, np.float32)
    out[~seen] = 0.0
    out[~seen, LEFT] = 1.0
    return out


assert isinstance(look_around, KnowledgePolicy) and look_around.name == "look_around"
blank = np.zeros((2, 7, 7, 3), np.uint8)
blank[..., 0] = OBJECT_TO_IDX["empty"]
blank[1, 3, 2, 0] = OBJECT_TO_IDX["goal"]  # the second view has the goal ahead
print(look_around(blank).round(3))
assert look_around(blank)[0, LEFT] == 1.0 and np.allclose(look_around(blank)[1], 1 / 7)

# %% [markdown]
# ## Validation catches broken programs
#
# Knowledge comes from people, and people make mistakes. A `KnowledgeSet` checks every output of
# every policy on every call and raises `KnowledgeError` naming the policy and what is wrong, so a
# bad rule fails loudly at the first step instead of quietly skewing the fused distribution. Here
# are four typical mistakes.


# %%
@knowledge_policy(name="multi_hot")
def multi_hot(obs):  # suggestions as 0/1 flags, not a distribution
    out = np.zeros((len(obs), 7), np.float32)
    out[:, [0, 2]] = 1.0
    return out


@knowledge_policy(name="one_at_a_time")
def one_at_a_time(obs):  # written for a single view, not a batch
    return np.full(7, 1 / 7)


@knowledge_policy(name="negative")
def negative(obs):  # "discourage forward" by a negative probability
    out = np.full((len(obs), 7), 1 / 6, np.float32)
    out[:, 2] = -1 / 6
    out[:, 3] = 2 / 6
    return out


@knowledge_policy(name="nan_when_empty")
def nan_when_empty(obs):  # 0/0 when nothing is suggested
    flags = (obs[..., 0] == OBJECT_TO_IDX["key"]).any(axis=(1, 2)).astype(np.float32)[
        :, None
    ] * np.ones(7, np.float32)
    with np.errstate(invalid="ignore"):
        return flags / flags.sum(1, keepdims=True)


caught = {}
for bad in (multi_hot, one_at_a_time, negative, nan_when_empty):
    try:
        KnowledgeSet([bad])(blank, 7)
    except KnowledgeError as err:
        caught[bad.name] = str(err)
        print(textwrap.fill(f"{bad.name} -> KnowledgeError: {err}", width=88,
                            subsequent_indent="    ") + "\n")
assert set(caught) == {"multi_hot", "one_at_a_time", "negative", "nan_when_empty"}
# every message names the culprit
assert all(name in msg for name, msg in caught.items())

# %% [markdown]
# A knowledge set also refuses two policies with the same name (keys are stored by name) and
# mixing discrete with Gaussian policies.

# %%
for bad_set in (
    [look_around, look_around],
    [look_around, knowledge_policy("g", kind="gaussian")(lambda o: o)],
):
    try:
        KnowledgeSet(bad_set)
        raise AssertionError("should have been refused")
    except KnowledgeError as err:
        message = f"KnowledgeError: {err}"
        print(textwrap.fill(message, width=88, subsequent_indent="    "))

# %% [markdown]
# ## Plugging it into KIAN from the start
#
# DoorKey's set plus the new rule: `KnowledgeSet.add` returns a new, still name-ordered set, and
# `kgrl_min.ppo.train` accepts a set in place of names. We train KIAN with and without it, on the
# same seed, and keep the weights `kgrl_min` logs per update (`w_look_around` is the mean weight the
# new rule received over each rollout).

# %%
ENV = "MiniGrid-DoorKey-5x5-v0"
base = knowledge_for(ENV)
plus = base.add(look_around)
print(base, "->")
print(plus)
FRAMES = {"smoke": 2048, "tutorial": 30_720, "paper": 75_000}[BUDGET]
SEEDS = [seed(s) for s in {"smoke": [0], "tutorial": [0], "paper": [0, 1, 2]}[BUDGET]]

runs = {}
for label, kset in (("DoorKey set", base), ("DoorKey set + look_around", plus)):
    for s in SEEDS:
        t = time.perf_counter()
        actor, hist, _ = train(
            ENV, "kian", FRAMES, seed=s, knowledge=kset, progress=False
        )
        runs[(label, s)] = (actor, hist)
        print(
            f"{label:26} seed {s}: {hist[-1]['frames']} frames in "
            f"{time.perf_counter() - t:.0f} s, "
            f"last running mean return {hist[-1]['return_mean']:.3f}"
        )

# %%
fig, axes = plt.subplots(2, 1, figsize=(width(), 6.4), sharex=True)
for (label, s), (_, hist) in runs.items():
    f = [r["frames"] for r in hist]
    axes[0].plot(
        f,
        [r["return_mean"] for r in hist],
        label=f"{label}, seed {s}",
        marker="." if len(f) < 10 else None,
    )
for s in SEEDS:
    hist = runs[("DoorKey set + look_around", s)][1]
    f = [r["frames"] for r in hist]
    for name in ["inner", *plus.names]:
        axes[1].plot(
            f,
            [r[f"w_{name}"] for r in hist],
            label=name if s == SEEDS[0] else None,
            lw=2.5 if name == "look_around" else 1,
            marker="." if len(f) < 10 else None,
        )
axes[0].set_ylabel("running mean return")
axes[1].set_ylabel("mean weight in the rollout")
axes[1].set_title("KIAN with the new rule")
axes[1].set_xlabel("frames")
for ax in axes:
    ax.legend()
show(
    fig,
    f"KIAN on {ENV} with and without `look_around`, {FRAMES:,} frames, seed(s) "
    f"{SEEDS} ({BUDGET} budget): running mean return (top) and the mean weight of "
    "every policy in each rollout of the run with the new rule (bottom).",
)

hist = runs[("DoorKey set + look_around", SEEDS[0])][1]
assert "w_look_around" in hist[-1]
assert abs(sum(hist[-1][f"w_{n}"] for n in ["inner", *plus.names]) - 1) < 1e-4
print(
    "new rule's mean weight: first update {:.3f}, last update {:.3f}".format(
        hist[0]["w_look_around"], hist[-1]["w_look_around"]
    )
)

# %% [markdown]
# The curves answer the question the weights were built for: *does the agent find the rule
# useful?* What this build's runs say, generated from them:

# %%
from IPython.display import Markdown, display

from kgrl_min.claims import finite_mean

w_first, w_last = hist[0]["w_look_around"], hist[-1]["w_look_around"]
end = {
    label: finite_mean(r["return_mean"] for r in runs[(label, SEEDS[0])][1][-3:])
    for label in ("DoorKey set", "DoorKey set + look_around")
}
fair = 1 / (1 + len(plus))
display(
    Markdown(
        f"Seed {SEEDS[0]}, {FRAMES:,} frames: `look_around`'s mean weight went from "
        f"{w_first:.2f} in the first update to {w_last:.2f} in the last (an equal "
        "share would "
        f"be {fair:.2f}); the running mean return over the last three updates was "
        f"{end['DoorKey set']:.2f} without the rule and "
        f"{end['DoorKey set + look_around']:.2f} with it. "
        + (
            "The agent gave the rule less weight as it trained (one reading: turning "
            "left when nothing is in view is something the inner policy can learn by "
            "itself). "
            if w_last < w_first
            else "The agent gave the rule more weight as it trained. "
        )
        + "A rule that earns weight is one that says something the agent cannot easily "
        "learn; exercise 1 tries another."
    )
)

# %% [markdown]
# ## Plugging it into a trained agent
#
# The *incremental* property (Def. 3.5): the knowledge set changes while the agent learns. Take the
# agent trained without the rule, give it a key for `look_around` (`add_knowledge`: one new
# $\mathcal{N}(0, I)$ key, every other parameter untouched), and continue training with the larger
# set. Nothing else about the actor changes; A2T or KoGuN would need new layers.

# %%
trained, hist_before = runs[("DoorKey set", SEEDS[0])]
grown = copy.deepcopy(trained)
grown.add_knowledge("look_around")
same = all(
    torch.equal(grown.state_dict()[k], v) for k, v in trained.state_dict().items()
)
assert same and set(grown.state_dict()) - set(trained.state_dict()) == {
    "knowledge_keys.look_around"
}
print("after add_knowledge: every old parameter identical; one new key")

_, hist_after, _ = train(
    ENV,
    "kian",
    FRAMES,
    seed=SEEDS[0] + 100,
    knowledge=plus,
    actor=grown,
    progress=False,
)
offset = hist_before[-1]["frames"]
fig, axes = plt.subplots(2, 1, figsize=(width(), 6.4), sharex=True)
f_all = [r["frames"] for r in hist_before] + [offset + r["frames"] for r in hist_after]
axes[0].plot(
    f_all, [r["return_mean"] for r in hist_before + hist_after], color="tab:red"
)
for name in ["inner", *plus.names]:
    f = ([r["frames"] for r in hist_before] if name != "look_around" else []) + [
        offset + r["frames"] for r in hist_after
    ]
    w = ([r[f"w_{name}"] for r in hist_before] if name != "look_around" else []) + [
        r[f"w_{name}"] for r in hist_after
    ]
    axes[1].plot(
        f,
        w,
        label=name,
        lw=2.5 if name == "look_around" else 1,
        marker="." if len(f) < 10 else None,
    )
for ax in axes:
    ax.axvline(offset, color="k", ls="--", lw=1)
axes[1].set_xlabel("frames (dashed: look_around added)")
axes[0].set_ylabel("running mean return")
axes[1].set_ylabel("mean weight in the rollout")
axes[1].legend()
show(
    fig,
    f"The agent trained without `look_around` ({FRAMES:,} frames), then with the "
    f"rule added as one new key for {FRAMES:,} more ({BUDGET} budget): running mean "
    "return (top) and weights (bottom).",
)
print(
    "look_around's mean weight after it was added: "
    "first update {:.3f}, last update {:.3f}".format(
        hist_after[0]["w_look_around"], hist_after[-1]["w_look_around"]
    )
)
assert all(0 < r["w_look_around"] < 1 for r in hist_after)

# %%
before = finite_mean(r["return_mean"] for r in hist_before[-3:])
after = finite_mean(r["return_mean"] for r in hist_after[-3:])
display(
    Markdown(
        "Across the change, the running mean return went from "
        f"{before:.2f} (last three "
        f"updates before) to {after:.2f} (last three after), and the new key found its "
        "place: `look_around` started at "
        f"{hist_after[0]['w_look_around']:.2f} of the weight and ended at "
        f"{hist_after[-1]['w_look_around']:.2f} after {FRAMES:,} more frames, "
        f"against {w_last:.2f} when it was present from the start. Nothing had to be "
        "retrained from scratch to find that out."
    )
)

# %% [markdown]
# ## From the shell: your program on the command line
#
# Everything above ran inside this notebook. The command-line tools take your programs
# too: put the program in a module of its own and name it by its import path,
# `package.module:NAME`, beside the built-in names. `NAME` may be one program, a list of
# them, or a factory (called with no arguments) returning either. Here the module is
# written to a scratch folder, and that folder is put on `PYTHONPATH` for the commands.

# %%
import json
import os
import shlex
import subprocess
import sys
import textwrap
from pathlib import Path

import kgrl_min

ROOT = Path(kgrl_min.__file__).resolve().parents[1]
WORK = ROOT / "build" / "ch08_cli"
WORK.mkdir(parents=True, exist_ok=True)
(WORK / "my_rules.py").write_text('''"""My knowledge programs for kgrl_min."""
import numpy as np
from minigrid.core.constants import OBJECT_TO_IDX

from kgrl_min.knowledge import knowledge_policy

LEFT = 0
INTERESTING = [OBJECT_TO_IDX[o] for o in ("key", "door", "goal")]


@knowledge_policy(name="look_around")
def look_around(obs):
    """Turn left when no key, door or goal is in view; else no opinion (uniform)."""
    seen = np.isin(obs[..., 0], INTERESTING).any(axis=(1, 2))
    out = np.full((len(obs), 7), 1 / 7, np.float32)
    out[~seen] = 0.0
    out[~seen, LEFT] = 1.0
    return out
''')
SHELL_ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join(
        [str(WORK), str(ROOT), os.environ.get("PYTHONPATH", "")]
    ),
}


def shell(module, *args):
    """Run ``python -m module args`` as from a shell; print the command, wrapped."""
    cmd = [sys.executable, "-m", module, *map(str, args)]
    words, lines = ["$ python -m", module], []
    for a in args:  # "--flag value" stays on one line
        if str(a).startswith("--") or not words:
            words.append(shlex.quote(str(a)))
        else:
            words[-1] += " " + shlex.quote(str(a))
    for w in words:
        if lines and len(lines[-1]) + 1 + len(w) <= 86:
            lines[-1] += " " + w
        else:
            lines.append(w if not lines else "    " + w)
    print(" \\\n".join(lines))
    r = subprocess.run(cmd, capture_output=True, text=True, env=SHELL_ENV, cwd=WORK)
    for line in r.stderr.strip().splitlines():
        if "error" in line:
            print(textwrap.fill(line, 88, subsequent_indent="    "))
    return r


KNOWLEDGE = ",".join([*base.names, "my_rules:look_around"])
RUN = WORK / "kian_look_around"  # the commands run in WORK: they say kian_look_around
CLI_FRAMES = {"smoke": 2048, "tutorial": 8192, "paper": 30_720}[BUDGET]
r = shell(
    "kgrl_min.train",
    "--env",
    ENV,
    "--method",
    "kian",
    "--frames",
    CLI_FRAMES,
    "--seed",
    seed(0),
    "--out",
    RUN.name,
    "--knowledge",
    KNOWLEDGE,
    "--no-progress",
    "--overwrite",
)
assert r.returncode == 0, r.stderr
trained = json.loads(r.stdout.strip().splitlines()[-1])
config = json.loads((RUN / "config.json").read_text())
print("frames:", trained["frames"])
for name, source in config["knowledge_sources"].items():
    print(f"  {name:16} from {source or 'kgrl_min (built in)'}")
assert config["knowledge_sources"]["look_around"] == "my_rules:look_around"
assert config["complete"] and not (RUN / "resume.safetensors").exists()

# %% [markdown]
# The run folder records each policy's name and import path, but a checkpoint never
# makes `kgrl_min` import code: someone else's run folder could name any module. So
# evaluate asks for the knowledge again (and tells you the exact flag), then checks that
# it names the same policies as the checkpoint. `--resume` of such a run follows the
# same rule.

# %%
TEST_ENV = "MiniGrid-DoorKey-6x6-v0"
r = shell("kgrl_min.evaluate", RUN.name, "--env", TEST_ENV, "--episodes", 20)
assert r.returncode == 2 and "--knowledge" in r.stderr
assert "my_rules:look_around" in r.stderr  # the message names the exact flag to pass
r = shell(
    "kgrl_min.evaluate",
    RUN.name,
    "--env",
    TEST_ENV,
    "--episodes",
    20,
    "--seed",
    seed(0),
    "--knowledge",
    KNOWLEDGE,
)
assert r.returncode == 0, r.stderr
result = json.loads(r.stdout.strip().splitlines()[-1])
print(
    f"zero-shot on {result['env']}: success {result['success_rate']:.2f} "
    f"({result['episodes']} episodes, budget {BUDGET!r})"
)
assert result["knowledge"] == sorted(KNOWLEDGE.replace("my_rules:", "").split(","))

# %% [markdown]
# ## Within one run: a knowledge schedule
#
# Def. 3.5 names two abilities of an incremental agent. The second, solving a sequence of
# tasks with different knowledge sets, is what the previous sections did: train, stop,
# change the set, train again. The first is stronger: the set changes *while* the agent
# learns one task, $\mathcal{G}_1, \ldots, \mathcal{G}_T$, and nothing stops. The paper
# claims KIAN can do it, because a weight depends only on the query and that policy's own
# key (eq. 1), and never shows it. `kgrl_min` does it with a *schedule*: which set holds
# from which frame count on, asked before every rollout.
#
# ```text
# for each PPO update u = 0, 1, ...:
#     G_u <- schedule(frames so far, metrics so far)
#     if G_u != G_(u-1):
#         KIAN:       drop the keys of policies that left; k_g ~ N(0, I) per newcomer
#         A2T, KoGuN: draw the set-dependent networks afresh (as App. C does)
#         Adam:       every parameter still there keeps its moments and step count
#     collect a rollout with G_u, then update as always
# ```
#
# A change takes effect at an update boundary, never inside an update, and what it
# draws afresh comes from a generator seeded by the run's seed and the update: a
# resumed run draws the same key, and the rest of the run's random stream does not move.
# On the command line the same schedule is a string,
# `--knowledge-schedule "0:pick_up_the_key,open_the_door;40000:+go_to_the_goal"`
# (`+X` adds, `-X` removes, plain names give the whole set); in a notebook it is a
# `KnowledgeSchedule` over a *pool*, the set of every policy that may ever be present.

# %%
from kgrl_min.actors import change_knowledge, make_actor
from kgrl_min.actors.kian import D_K
from kgrl_min.knowledge.schedule import KnowledgeSchedule, change_seed, subset
from kgrl_min.ppo import PPO, PPOConfig

SCHED_FRAMES = {"smoke": 4096, "tutorial": 30_720, "paper": 75_000}[BUDGET]
CHANGE = SCHED_FRAMES // 2
schedule = KnowledgeSchedule(plus, [(0, base.names), (CHANGE, plus.names)])
print(textwrap.fill(schedule.describe(), 88, subsequent_indent="    "))
for f in (0, CHANGE - 1, CHANGE):
    print(f"  frames {f:>6,}: {', '.join(schedule.names_at(f))}")

# %% [markdown]
# What a change does to KIAN, built by hand and checked against the library: one update
# with the DoorKey set (so Adam has state), then `look_around` arrives. By hand, the new
# key is one draw of $\mathcal{N}(0, I_{d_k})$ from a generator seeded with
# `change_seed(seed, update)`; every other tensor, and Adam's state for it, must not move
# by a single bit.

# %%
torch.manual_seed(SEEDS[0])
agent = make_actor("kian", 7, base.names)
algo = PPO(ENV, agent, base, PPOConfig(n_envs=2, n_steps=16, batch_size=16, epochs=1),
           seed=SEEDS[0])
algo.update(*algo.collect())
params_before = {n: p.detach().clone() for n, p in agent.named_parameters()}
adam_before = {n: {k: v.clone() for k, v in algo.optimizer.state[p].items()}
               for n, p in agent.named_parameters()}

with torch.random.fork_rng(devices=[]):  # by hand
    torch.manual_seed(change_seed(SEEDS[0], 1))
    key_by_hand = torch.randn(D_K)
change_knowledge(agent, plus.names, change_seed(SEEDS[0], 1))  # the library
algo.set_knowledge(plus)
algo.close()

assert torch.equal(agent.knowledge_keys["look_around"].detach(), key_by_hand)
new_params = dict(agent.named_parameters())
assert set(new_params) - set(params_before) == {"knowledge_keys.look_around"}
for n, before in params_before.items():
    assert torch.equal(new_params[n].detach(), before), n
    state = algo.optimizer.state[new_params[n]]
    assert all(torch.equal(state[k], v) for k, v in adam_before[n].items()), n
assert new_params["knowledge_keys.look_around"] not in algo.optimizer.state
print(f"{len(params_before)} tensors and their Adam state unchanged; one new key:")
print(" ", np.round(key_by_hand.numpy(), 2))

# %% [markdown]
# Now a whole run with the schedule: the DoorKey set for the first half, then
# `look_around` joins. `metrics.csv` (here the history's rows) gets a weight column for
# every policy of the pool, empty while a policy is absent, the set in use, and the
# change where it happened.

# %%
t = time.perf_counter()
sched_actor, sched_hist, _ = train(
    ENV, "kian", SCHED_FRAMES, seed=SEEDS[0], schedule=schedule, progress=False
)
at = next(i for i, r in enumerate(sched_hist) if r["knowledge_change"])
assert sched_hist[at]["knowledge_change"] == "+look_around"
# the first update boundary at or past CHANGE frames, and not one earlier
assert sched_hist[at - 1]["frames"] >= CHANGE
assert at < 2 or sched_hist[at - 2]["frames"] < CHANGE
assert all("w_look_around" not in r for r in sched_hist[:at])
assert all(0 < r["w_look_around"] < 1 for r in sched_hist[at:])
assert sched_actor.knowledge_names == plus.names
print(f"{sched_hist[-1]['frames']:,} frames in {time.perf_counter() - t:.0f} s; "
      f"the set changed before update {sched_hist[at]['update']}")

fig, axes = plt.subplots(2, 1, figsize=(width(), 6.4), sharex=True)
f = [r["frames"] for r in sched_hist]
axes[0].plot(f, [r["return_mean"] for r in sched_hist], color="tab:red",
             marker="." if len(f) < 10 else None)
for name in ["inner", *plus.names]:
    pts = [(r["frames"], r[f"w_{name}"]) for r in sched_hist if f"w_{name}" in r]
    axes[1].plot(*zip(*pts), label=name, lw=2.5 if name == "look_around" else 1,
                 marker="." if len(pts) < 10 else None)
for ax in axes:
    ax.axvline(sched_hist[at - 1]["frames"], color="k", ls="--", lw=1)
axes[0].set_ylabel("running mean return")
axes[1].set_ylabel("mean weight in the rollout")
axes[1].set_xlabel("frames (dashed: look_around joins)")
axes[1].legend()
show(
    fig,
    f"One KIAN run on {ENV}, seed {SEEDS[0]}, {SCHED_FRAMES:,} frames ({BUDGET} "
    f"budget), `look_around` added at {CHANGE:,}: running mean return (top), weights "
    "(bottom).",
)
side = 3
w_in_before = np.mean([r["w_inner"] for r in sched_hist[max(0, at - side):at]])
w_in_after = np.mean([r["w_inner"] for r in sched_hist[at:at + side]])
print(f"inner weight, {side} updates before / after the change: "
      f"{w_in_before:.3f} / {w_in_after:.3f}")
print(f"look_around's weight, {side} updates after: "
      f"{np.mean([r['w_look_around'] for r in sched_hist[at:at + side]]):.3f}")

# %% [markdown]
# One run shows what happens on this seed; what holds across seeds is the stored
# experiment below. From the shell, the schedule takes your programs by import path like
# `--knowledge` does. A2T has no keys: its attention network has one output per policy,
# so at the change it draws its inner policy and attention network afresh (App. C does
# the same between tasks) and keeps the encoder and the critic. A resume of such a run
# asks for the schedule again, for the same reason as evaluate above.

# %%
A2T_FRAMES = {"smoke": 4096, "tutorial": 8192, "paper": 30_720}[BUDGET]
SCHEDULE_ARG = (f"0:pick_up_the_key,open_the_door;{A2T_FRAMES // 2}:"
                "+my_rules:look_around")
A2T_RUN = WORK / "a2t_schedule"
r = shell("kgrl_min.train", "--env", ENV, "--method", "a2t", "--frames", A2T_FRAMES,
          "--seed", seed(0), "--out", A2T_RUN.name, "--knowledge-schedule",
          SCHEDULE_ARG, "--no-progress", "--overwrite")
assert r.returncode == 0, r.stderr
import csv

with open(A2T_RUN / "metrics.csv", newline="") as fh:
    a2t_rows = list(csv.DictReader(fh))
marks = [(r["update"], r["frames"], r["knowledge_change"]) for r in a2t_rows
         if r["knowledge_change"]]
print("changes (update, frames, change):", marks)
assert [m[2] for m in marks] == ["+look_around"]
assert a2t_rows[0]["w_look_around"] == "" and a2t_rows[-1]["w_look_around"] != ""
assert a2t_rows[-1]["knowledge"] == "look_around+open_the_door+pick_up_the_key"

# %% [markdown]
# ### The stored experiment
#
# `python -m kgrl_min.sweep run incremental --out results` trains DoorKey-8x8 under two
# schedules, (a) the goal rule arriving late and (b) a wrong rule (a fixed random rule)
# present at first and then removed, for KIAN, A2T and KoGuN, 5 seeds each; (c) the
# full set from the start and (d) no knowledge are fig3's runs over the same frames.
# The table is computed from `results/` (`kgrl_min.lab.incremental.rows`), whatever is
# stored there when the book is built; REPORT.md has the curves and the verdicts.

# %%
from kgrl_min.lab import experiments as E
from kgrl_min.lab.incremental import THRESHOLD, condition_of
from kgrl_min.lab.incremental import rows as incremental_rows

stored = incremental_rows(ROOT / "results")
lines = [f"| condition | method | seeds | return after the change | frames to "
         f"{THRESHOLD} after it | inner weight before -> after |", "|---" * 6 + "|"]
for row in stored:
    w = row["weights"].get("inner")
    w_txt = "-" if w is None else " -> ".join(
        "absent" if np.isnan(v) else f"{v:.2f}" for v in w)
    to = row["to_threshold"]
    lines.append(
        f"| {condition_of(row['condition'], row['method'])} | {row['method']} | "
        f"{len(row['seeds'])} | {row['after'][0]:.2f} | "
        f"{'never' if np.isinf(to) else f'{to:,.0f}'} "
        f"({row['reaching']}/{len(row['seeds'])}) | {w_txt} |")
display(Markdown(
    f"DoorKey-8x8, change at {E.INCREMENTAL_CHANGE:,} of {E.INCREMENTAL_FRAMES:,} "
    "frames; return after the change: the mean running return from the change to the "
    "end, averaged over seeds; frames to the threshold: median over seeds, counted "
    "from the change.\n\n" + ("\n".join(lines) if stored else
                              "No incremental runs are stored yet.")))
for row in stored:
    assert 0 <= row["reaching"] <= len(row["seeds"])

# %% [markdown]
# ## Summary
#
# * A knowledge policy is any function from a batch of views to a batch of distributions; the
#   `knowledge_policy` decorator makes one.
# * `KnowledgeSet` validates every output and names the culprit: shapes, negative values, rows that
#   do not sum to one, NaNs, duplicate names and mixed kinds are all refused.
# * A new rule joins KIAN as one new key, from the start or under an agent that has already
#   trained; its weight in the logs shows whether the agent finds it useful.
# * Within one run, a schedule (`KnowledgeSchedule`, `--knowledge-schedule`) changes the set
#   at update boundaries: KIAN adds or drops one key and nothing else moves; A2T and KoGuN
#   must draw their set-dependent networks afresh.
# * From the shell, `--knowledge package.module:NAME` adds your programs to
#   `kgrl_min.train` and `kgrl_min.evaluate`; a run folder records the import paths but
#   never triggers an import, so evaluating (or resuming) such a run names them again.
#
# ## Exercises
#
# 1. Write `face_the_door`: when a door is in view but not straight ahead, turn toward it. Does
#    KIAN weigh it differently from `open_the_door`, which already turns toward doors?
# 2. Write a deliberately *bad* rule (always `drop`) and add it. How fast does its weight fall?
# 3. Freeze the new key (`grown.freeze_knowledge("look_around")`) before continuing training.
#    What does the weight do now, and why can it still change?
# 4. Write a `KnowledgeCallback` that adds `look_around` only when the running return has
#    not improved for five updates, and one that removes a policy whose weight stays
#    below half an equal share. Which fires first on DoorKey-5x5?

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
