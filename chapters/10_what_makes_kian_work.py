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
# # 10. What makes KIAN work: a fidelity study
#
# **Overview.** Chapter 9 puts our measurements beside the paper's; how far our KIAN and
# our PPO each are from the paper's rows is computed below the imports, from `results/`.
# Where our KIAN misses the paper's, there are three suspects: the paper's claims, the
# paper's reference code (which may do something the text does not say), or our reading of
# the text. The reference code and the text differ in
# several places (the repository's `docs/reference_code.md` lists them). This chapter turns
# each difference into one option of `kgrl_min`, looks at what it changes on small examples
# you can run in a second, and then reads the `fidelity` sweep from `results/`: each option
# trained beside the default KIAN on the paper's tasks, many seeds each, with intervals and a
# verdict.
#
# Libraries: `kgrl_min.actors` (the options), `kgrl_min.knowledge` (the programs under both
# readings), `kgrl_min.lab.fidelity` (scores, rliable's probability of improvement with a
# stratified bootstrap, verdicts), Matplotlib.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # scripts/install.sh installs kgrl_min

import time

from kgrl_min.budget import current_budget, seed, seed_offset

T0 = time.perf_counter()
BUDGET = current_budget()

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import Markdown, display
from minigrid.core.actions import Actions
from minigrid.core.constants import OBJECT_TO_IDX

from kgrl_min.lab import fidelity, findings, report, stats
from kgrl_min.lab.runs import by_method, load_runs
from kgrl_min.actors import make_actor
from kgrl_min.actors.kian import fuse_discrete
from kgrl_min.claims import Claims
from kgrl_min.envs import make_vec_env
from kgrl_min.knowledge import knowledge_for
from kgrl_min.knowledge.sets import minigrid_knowledge
from kgrl_min.plotting import book_style, show, width

book_style()
torch.set_num_threads(1)
RESULTS = Path(kgrl_min.__file__).resolve().parents[1] / "results"
claims = Claims()
print("budget:", BUDGET, "(this page trains nothing: it reads results/);",
      "seed offset:", seed_offset())


def bullets(sentences) -> str:
    """The lab's findings (kgrl_min.lab.findings: sentences) as a Markdown list."""
    return "\n".join(f"* {s}" for s in sentences)

# %% tags=["remove-input"]
from kgrl_min.lab import tables

# the chapter's starting point, computed: our PPO and KIAN against the paper's rows
display(Markdown("(Generated:) " + tables.summary_text(tables.cells(RESULTS))))

# %% [markdown]
# ## The suspects
#
# Each row is a place where the paper's text (our default) and the reference code differ, or
# a choice the text leaves open; the last column is the option that switches it.
#
# | # | the paper's text (default) | the reference code / the alternative | option |
# |---|---|---|---|
# | 1 | inner key: one learned vector | a state-dependent head on the shared layer | `--inner-key head` |
# | 2 | $\pi_g$ a distribution (rows sum to 1) | multi-hot 0/1 rows into eq. (5) | `--knowledge-encoding multihot` |
# | 3 | initial query scale (rl-starter-files init) | a larger $\beta$ at the start | `--query-gain 4` |
# | 4 | cosine weights, softmax (eq. (6), (2)) | cosines divided by a temperature | `--temperature 0.25` |
# | 5 | "move to the nearest X" | every visible X, any door, beside-cells | `--knowledge-conditions reference` |
# | 6 | entropy bonus on the fused $\pi$ | on $\pi_{in}$; normalised advantages | `--entropy-of inner`, `--norm-adv` |
# | 8 | fused distributions, cosine weights (eqs. (2), (5), (6)) | on its 3-action task: logits weighted by raw dot products | `--fusion-space logits` |
# | 9 | MultiRoom-N4-S5 as the paper's gym-minigrid built it (4 rooms) | minigrid 3's id of that name (6 rooms) | experiment `multiroom_v0` |
# | all | | everything the reference does differently | `--preset reference` |
#
# Two more differences need no training. The reference samples from
# `Categorical(logits=log(pi))`, which is the same distribution as our $\pi$, so its
# log-probabilities and entropies are ours (`tests/test_fidelity_options.py` checks it). And
# for the 3-action Dynamic-Obstacles task the reference fuses *logits* with raw dot
# products instead of eq. (5); that task is not in this study's protocol, so it is listed,
# not tested.
#
# Rows 1, 2 and 5 are what the reference code does (`--preset reference` bundles them);
# rows 3, 4 and 6 are choices that the text leaves open, tried because they change how much
# the knowledge counts early on. Plus the evaluation protocol: the reference evaluates the
# first 100 episodes to *finish* in 16 parallel envs, which favours short (successful)
# episodes; `kgrl_min.evaluate --protocol first-finished` and `--greedy` measure how much
# that moves the numbers.

# %% [markdown]
# ## Suspect 2 up close: what eq. (5) does with two allowed actions
#
# A "move to X" program that allows `left` and `forward` returns, in our reading, the row
# $(\tfrac12, 0, \tfrac12, 0, \dots)$; the reference returns $(1, 0, 1, 0, \dots)$. Eq. (5) feeds
# either to $\operatorname{softmax}(\beta\,\pi_g)$. The normalised row needs twice the
# $\beta$ to become as sharp: at the same $\beta$ its allowed actions get less mass.

# %%
A = 7
row = torch.zeros(A)
row[[Actions.left, Actions.forward]] = 0.5  # our reading: a distribution
betas = torch.linspace(0.0, 8.0, 81)


def allowed_mass(pi_g: torch.Tensor, beta: torch.Tensor) -> torch.Tensor:
    """Mass that softmax(beta * pi_g) puts on the actions pi_g allows."""
    p = torch.softmax(beta[:, None] * pi_g[None], -1)
    return p[:, pi_g > 0].sum(-1)


probs_mass = allowed_mass(row, betas)
multihot_mass = allowed_mass((row > 0).float(), betas)
# the same numbers through kgrl_min's fusion with all weight on the program
w_hat = torch.tensor([[0.0, 1.0]]).expand(len(betas), 2)
ours = fuse_discrete(torch.full((len(betas), A), 1 / A), row.expand(len(betas), 1, A),
                     w_hat, betas[:, None])
assert torch.allclose(ours[:, row > 0].sum(-1), probs_mass, atol=1e-6)
# multi-hot at beta equals the normalised row at 2 * beta
assert torch.allclose(allowed_mass((row > 0).float(), betas[:41]),
                      probs_mass[::2], atol=1e-6)
fig, ax = plt.subplots(figsize=(width(0.8), 3.0))
ax.plot(betas, probs_mass, label="normalised row (ours)")
ax.plot(betas, multihot_mass, label="multi-hot row (reference)")
ax.axhline(2 / A, color="0.5", lw=1, ls=":", label="uniform (2/7)")
ax.set_xlabel(r"$\beta$")
ax.set_ylabel("mass on the 2 allowed actions")
ax.legend()
show(fig, "softmax(beta * pi_g) of eq. (5) for a program that allows two of seven "
          "actions: the multi-hot row reaches any given sharpness at half the beta. "
          f"Computed in this cell, no training (the same at every budget; this build: "
          f"{BUDGET}).")

# %% [markdown]
# ## Suspect 3: how large is $\beta$ at the start?
#
# $\beta = \lVert\Phi(\mathbf s)\rVert\,\lVert\mathbf k_g\rVert$ (eq. (7)). With the
# rl-starter-files init (unit-norm weight rows, zero bias) and $\mathcal N(0, 1)$ keys in
# $d_k = 8$, a fresh agent's $\beta$ is small, so by the cell above its programs enter almost
# flat until the query grows. Measured on real DoorKey-5x5 views:

# %%
envs = make_vec_env("MiniGrid-DoorKey-5x5-v0", 64, seed=seed(0))
obs, _ = envs.reset(seed=seed(0))
envs.close()
obs_t = torch.from_numpy(obs)
names = knowledge_for("MiniGrid-DoorKey-5x5-v0").names
median_beta = {}
for gain in (1.0, 4.0):
    torch.manual_seed(seed(0))
    actor = make_actor("kian", A, names, query_gain=gain)
    with torch.no_grad():
        hidden = actor.inner_hidden(actor.encoder(obs_t))
        _, _, beta = actor.attention(hidden)
    median_beta[gain] = float(beta.median())
    mass = float(allowed_mass(row, beta.median()[None]))
    print(f"query gain {gain:g}: median beta {median_beta[gain]:.2f}, "
          f"mass on 2 allowed actions {mass:.2f} (uniform: {2 / A:.2f})")
assert math.isclose(median_beta[4.0], 4 * median_beta[1.0], rel_tol=1e-4)

# %% [markdown]
# ## Suspect 4: the cap on the inner weight
#
# Cosines lie in $[-1, 1]$, so with $K$ programs the inner weight of eq. (2) is at most
# $e^{2}/(e^{2}+K)$: the agent can never fully ignore its knowledge. A temperature $c$
# ($\hat{\mathbf w}=\operatorname{softmax}(\mathbf w / c)$) moves the cap to
# $e^{2/c}/(e^{2/c}+K)$. Below, a query aligned with the inner key and opposite to every
# program key reaches the cap exactly:

# %%
K = 3
for c in (1.0, 0.5, 0.25):
    torch.manual_seed(seed(0))
    actor = make_actor("kian", A, names, temperature=c)
    with torch.no_grad():
        k_in = actor.knowledge_keys["inner"]
        for n in names:
            actor.knowledge_keys[n].copy_(-k_in)  # cosine -1 with the query below
        actor.query.weight.zero_()
        actor.query.bias.copy_(k_in)  # Phi(s) = k_in for every state: cosine 1
        _, w_hat, _ = actor.attention(torch.zeros(1, 64))
    cap = math.exp(2 / c) / (math.exp(2 / c) + K)
    assert math.isclose(float(w_hat[0, 0]), cap, rel_tol=1e-5)
    print(f"temperature {c:g}: largest inner weight {cap:.3f}")

# %% [markdown]
# ## Suspect 5: what the programs say
#
# A view with a key ahead-left (near) and another ahead-right (far), and one with an open door
# in front. Our reading of App. B.2 heads for the nearest key; the reference code sets every
# direction toward any key at once, and its "open the door" toggles an open door shut.

# %%
empty = np.zeros((7, 7, 3), np.uint8)
empty[..., 0] = OBJECT_TO_IDX["empty"]
two_keys = empty.copy()
two_keys[2, 5, 0] = two_keys[6, 1, 0] = OBJECT_TO_IDX["key"]
open_door = empty.copy()
open_door[3, 5] = (OBJECT_TO_IDX["door"], 0, 0)  # state 0: open
ACTION_NAMES = [a.name for a in Actions]
outputs = {}
for conditions in ("paper", "reference"):
    ks = minigrid_knowledge(["open_the_door", "pick_up_the_key"], A, conditions)
    out = ks(np.stack([two_keys, open_door]), A)  # (K, views, A)
    outputs[conditions] = out
    key_row, door_row = out[1, 0], out[0, 1]
    said = [f"{ACTION_NAMES[a]} {key_row[a]:.2f}" for a in np.flatnonzero(key_row)]
    print(f"{conditions:9s} key: " + ", ".join(said)
          + " | open door in front: "
          + ("no opinion" if np.allclose(door_row, 1 / A)
             else ACTION_NAMES[int(door_row.argmax())]))
right = Actions.right
assert outputs["paper"][1, 0, right] == 0 < outputs["reference"][1, 0, right]
assert outputs["reference"][0, 1, Actions.toggle] == 1.0

# %% [markdown]
# ## The measurements
#
# The `fidelity` experiment (`kgrl_min/lab/experiments.py`) trains every option on DoorKey-5x5
# and Empty-Random-5x5 (75K frames each, the paper's budget) and on Unlock (300K), a few
# of them also on Dynamic-Obstacles-16x16 (below), and evaluates each agent
# zero-shot on the bigger grids of Table 1 with sampled actions; plain PPO, the default KIAN
# and `kian_naive` are the `fig3` runs themselves. PPO and the default KIAN keep the `fig3`
# runs' 100-episode evaluations; every option (and `kian_naive`) is evaluated on 32
# episodes per cell, because 100 episodes of up to 2,560 steps cost minutes per run here:
# an unbiased but noisier estimate, which makes the comparison conservative. Scores per run: the area under the
# learning curve (sample efficiency) and the zero-shot returns. The effect of an option is
# the probability that one of its runs beats one of the default KIAN's, averaged over the
# scores of a group (rliable's probability of improvement), with a 95% stratified-bootstrap
# interval; "better" / "worse" when the interval excludes 1/2. "Gap to paper" is the mean
# distance to the paper's KIAN over the five zero-shot cells. Rules: `kgrl_min.lab.fidelity`.

# %% tags=["remove-input"]
rows = fidelity.study(RESULTS)
table = fidelity.markdown(RESULTS)
display(Markdown(table))
for r in rows:
    for g, e in r["effects"].items():
        if e is not None:
            assert 0.0 <= e[1] <= e[0] <= e[2] <= 1.0, (r["method"], g, e)
    assert r["verdict"] in ("reference", "not yet run", "helps", "hurts", "mixed",
                            "no clear effect"), r["verdict"]
n_compared = sum(r["verdict"] not in ("reference", "not yet run") for r in rows)
print(f"{n_compared} of {len(rows) - 2} options compared with the default KIAN")

# %%
if n_compared:
    fig, ax = plt.subplots(figsize=(width(), 0.42 * n_compared + 1.6),
                           layout="constrained")
    fidelity.figure(RESULTS, ax=ax)
    used = [r for r in rows if r["verdict"] not in ("reference", "not yet run")]
    src = stats.curve_source(
        [run for m in fidelity.load(RESULTS).values() for t in m.values() for run in t])
    show(fig, "Effect of each option: P(a run with the option beats a default-KIAN "
              "run), 95% stratified-bootstrap interval, per score group; right of the "
              f"dashed line is better. Source: results/ ({src}).")
else:
    display(Markdown("No option has enough stored runs yet (at least "
                     f"{fidelity.MIN_SEEDS} seeds on both sides): run "
                     "`python -m kgrl_min.sweep run fidelity --out results`."))

# %% [markdown]
# ### Do the options that help add up?
#
# An option that helps alone need not help beside another: two changes can both raise
# the early weight of the knowledge, and then the second adds nothing. The variant
# `kian_gain4_norm_adv` has both changes that helped on their own (query gain 4 and
# advantage normalisation). Compared with each part alone, by the same probability of
# improvement, it says which set of changes is the smallest that does what it does:

# %% tags=["remove-input"]
display(Markdown(fidelity.minimal_set_markdown(RESULTS)))
for r in fidelity.minimal_set(RESULTS):
    for g, (e, _) in r["effects"].items():
        assert e is None or 0.0 <= e[1] <= e[0] <= e[2] <= 1.0, (r["part"], g, e)

# %% [markdown]
# ### The settings the paper's appendix states
#
# Appendix B states three settings that differ from MiniGrid's defaults and apply to every
# method: a 5x5 first-person view (`--view-size 5`), six actions without `done`
# (`--actions six`), and an entropy coefficient searched over 0 and 0.01 (`--ent-coef 0`);
# `--preset paper-text` sets the first two. A fair comparison changes both sides, so each
# setting is read against the same method under the default settings, KIAN's and PPO's
# (and A2T's for the preset), by the same probability of improvement on matched seeds.
# Which entropy coefficient the search keeps is decided by the training curves only:

# %% tags=["remove-input"]
display(Markdown(fidelity.settings_markdown(RESULTS)))
for r in fidelity.settings_rows(RESULTS):
    for g, (e, _) in r["effects"].items():
        assert e is None or 0.0 <= e[1] <= e[0] <= e[2] <= 1.0, (r["label"], g, e)
reading_b = fidelity.settings_reading(RESULTS)
assert reading_b and all(isinstance(p, str) and p for p in reading_b)
display(Markdown("\n\n".join(reading_b)))

# %% [markdown]
# ### Against the baselines of Fig. 3
#
# Fig. 3's headline is a ranking: KIAN learns faster than PPO, PPO+BC, KoGuN and A2T.
# The same probability of improvement, now between a KIAN variant and each baseline's
# `fig3` runs (same tasks, same seeds), says whether the changes above turn our ranking
# into the paper's. The baselines keep the default PPO (no advantage normalisation), and
# a change that is pure PPO tuning may help them too: `a2t_norm_adv`, A2T trained with
# the same normalisation, is the fair column for a variant that has it.

# %% tags=["remove-input"]
display(Markdown(fidelity.versus_baselines_markdown(RESULTS)))
vs = fidelity.versus_baselines(RESULTS)
for r in vs:
    assert r["effect"] is None or 0.0 <= r["effect"][1] <= r["effect"][2] <= 1.0, r
display(Markdown(bullets(findings.baselines_reading(vs))
                 or "No baseline runs stored yet."))

# %% [markdown]
# ### Seeds that fail: Empty-Random-5x5 -> Empty-16x16
#
# Zero-shot returns on the biggest empty room vary widely over seeds (printed below):
# an agent trained on Empty-Random-5x5 may walk to the goal in most episodes or hardly
# ever, and the mean over seeds hides which (the paper's value for this cell is printed
# below). What separates the agents that transfer from those that do not? On the 5x5
# room the goal is nearly always in view; where it is not, it is behind the agent, and
# the best move is to turn. On the 16x16
# room the goal is out of view for most of an episode, and an agent that only turns
# spins in place. The candidate is what an agent does **where the goal is not in view
# and the cell in front is free**: its probability of `forward` there, $p_{fwd}$.
#
# The experiment `transfer_seeds` trains the default KIAN and the study's best variant
# (`kian_gain4_norm_adv`) on seeds that no other run uses and keeps their weights. The
# probe below (`kgrl_min.lab.transfer.probe`) plays each agent on its *training* room,
# with its programs, and measures $p_{fwd}$ of the fused policy, of the inner policy
# alone, and the inner weight $\hat w_{in}$ on those views. The 5x5 room, though, never
# shows more than two free cells ahead: the big room's open floor is a view the network
# never saw. So the probe also hands each agent a set of such views, built by hand
# (`transfer.open_views`: open floor, or a wall three to five cells ahead, with or
# without a wall at one side), and measures $p_{fwd}$ there, from the trained weights
# alone. Whichever explains transfer should predict each agent's stored Empty-16x16
# return, on seeds it was not looked at on. Two tests per probe: the rank correlation
# on the held-out upper half of the seeds (nothing is fitted there; it is "ordered" at a
# two-sided p below 0.05), and a cut on $p_{fwd}$ fitted on the lower half, scored on
# the upper half against the majority guess. The training run's final return is read
# the same way, as the baseline a probe must beat.

# %%
from kgrl_min.checkpoint import load_actor
from kgrl_min.lab import transfer

t_agents = transfer.agents(RESULTS)
# every stored agent with its test score has its weights (results/ commits them)
t_runs = [r for r in transfer.runs(RESULTS) if transfer.TEST in r["evals"]]
assert t_runs and len(t_agents) == len(t_runs), (len(t_agents), len(t_runs))
probe_steps = 40 if BUDGET == "smoke" else 300  # locksteps of 16 envs per agent
t_rows = []
print(f"{'method':19s} seed 16x16 | room: p_fwd inner  w_in | open: p_fwd")
for a in t_agents:
    t_rows.append({**a, **transfer.probe(a["path"], steps=probe_steps)})
    r = t_rows[-1]
    assert r["views"] > 0 and 0.0 <= r["p_forward"] <= 1.0, r
    assert 0.0 <= r["p_forward_open"] <= 1.0, r
    print(f"{r['method']:19s} {r['seed']:4d} {r['test_return']:5.2f} | "
          f"{r['p_forward']:11.2f} {r['p_forward_inner']:5.2f} {r['w_in']:5.2f} | "
          f"{r['p_forward_open']:11.2f}")

# %% tags=["remove-input"]
display(Markdown(transfer.reading(t_rows)))

# %%
if len(t_rows) >= 2:
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(width(), 4.2), layout="constrained")
    for m, color in zip(sorted({r["method"] for r in t_rows}), ("C0", "C1")):
        mine = [r for r in t_rows if r["method"] == m]
        ret = [r["test_return"] for r in mine]
        ax.scatter([r["p_forward"] for r in mine], ret, marker="o", facecolors="none",
                   edgecolors=color, label=f"{m}, room")
        ax.scatter([r["p_forward_open"] for r in mine], ret, marker="s", color=color,
                   label=f"{m}, open floor")
    ax.axhline(transfer.TRANSFERS, color="0.6", lw=1, ls=":")
    ax.set_xlabel("$p_{fwd}$ (goal unseen, way ahead free)")
    ax.set_ylabel("Empty-16x16 return (100 episodes)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=1)
    # one episode on the big room of the worst and the best agent: where each walks
    big = "MiniGrid-Empty-16x16-v0"
    goal = (14, 14)  # Empty-16x16's goal: the corner opposite the start
    for r, color in ((min(t_rows, key=lambda r: r["test_return"]), "C3"),
                     (max(t_rows, key=lambda r: r["test_return"]), "C2")):
        agent, _ = load_actor(r["path"])
        env = make_vec_env(big, 1, seed=seed(300))
        obs, _ = env.reset(seed=seed(300))
        big_set = knowledge_for(big, n_actions=int(env.single_action_space.n))
        gen = torch.Generator().manual_seed(seed(300))
        path = [tuple(env.envs[0].unwrapped.agent_pos)]
        with torch.no_grad():
            for _ in range(env.envs[0].unwrapped.max_steps):
                rows_np = big_set(obs, int(env.single_action_space.n))
                probs, _, _ = agent(torch.from_numpy(obs),
                                    torch.from_numpy(rows_np).transpose(0, 1))
                act = torch.multinomial(probs, 1, generator=gen).squeeze(1).numpy()
                obs, rew, term, trunc, _ = env.step(act)
                if term[0] or trunc[0]:  # the env has already reset: end on the goal
                    path += [goal] if rew[0] > 0 else []
                    break
                path.append(tuple(env.envs[0].unwrapped.agent_pos))
        env.close()
        xy = np.array(path, float) + np.random.default_rng(0).normal(0, 0.08,
                                                                   (len(path), 2))
        ax2.plot(xy[:, 0], xy[:, 1], color=color, lw=0.8,
                 label=f"{r['method']} seed {r['seed']} ({r['test_return']:.2f}): "
                       f"{len(path)} steps" + (", goal" if rew[0] > 0 else ""))
    ax2.plot(*goal, "g*", ms=10)
    ax2.set_xlim(0, 15)
    ax2.set_ylim(15, 0)
    ax2.set_aspect("equal")
    ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.02))
    ax2.set_xticks([])
    ax2.set_yticks([])
    src = stats.curve_source(transfer.runs(RESULTS))
    show(fig, "Left: each transfer_seeds agent's probability of forward where the goal "
              "is unseen and the way ahead free, on its own 5x5 room (circles) and on "
              "hand-built open-floor views (squares), against its stored zero-shot "
              "return on Empty-16x16. Right: one sampled episode on "
              "Empty-16x16 (goal: star) of the least and the most transferring agent "
              f"(positions jittered to show revisits). Source: results/ ({src}).")

# %% [markdown]
# ### Dynamic-Obstacles-16x16
#
# Dynamic-Obstacles-16x16 (300K frames, three actions, an episode ends at the first
# collision with a moving ball), the `fig3` runs ranked by final return (generated):

# %% tags=["remove-input"]
do_runs = by_method(load_runs(RESULTS, "fig3", "Dynamic-Obstacles-16x16"))
do_rank = sorted(((np.mean([stats.final_return(r) for r in rs]), m, len(rs))
                  for m, rs in do_runs.items()), reverse=True)
learn_word = {True: "learns", False: "does not learn"}
display(Markdown("; ".join(f"{m} {v:.2f} ({n} seeds, "
                           f"{learn_word[stats.learns(do_runs[m])]})"
                           for v, m, n in do_rank)
                 + f" (learns: running return {stats.LEARNED} in half the seeds)."
                 if do_rank else "No fig3 runs on Dynamic-Obstacles-16x16 stored."))

# %% [markdown]
# Its knowledge is two programs, `go_to_the_goal` and
# `do_not_hit_balls`. How often do they have an opinion at all (a row that is not
# uniform)? On the views of random play:

# %%
do_id = "MiniGrid-Dynamic-Obstacles-16x16-v0"
do_envs = make_vec_env(do_id, 64, seed=seed(0))
A_do = int(do_envs.single_action_space.n)
do_set = knowledge_for(do_id, n_actions=A_do)
play = np.random.default_rng(seed(0))
do_obs, _ = do_envs.reset(seed=seed(0))
do_rows = []
for _ in range(50):
    do_rows.append(do_set(do_obs, A_do))  # (K, 64, A)
    do_obs, *_ = do_envs.step(play.integers(0, A_do, 64))
do_envs.close()
do_rows = np.concatenate(do_rows, axis=1)
opinion = np.abs(do_rows - 1 / A_do).max(-1) > 1e-6  # (K, views)
for name, share in zip(do_set.names, opinion.mean(1)):
    print(f"{name}: an opinion in {share:.1%} of {do_rows.shape[1]:,} views")
K_do = len(do_set.names)
cap = math.e / (math.e + K_do / math.e)  # suspect 4's cap with c = 1
print(f"inner weight cap e / (e + {K_do}/e) = {cap:.2f}")
# the prose below reads this: the programs are silent in most views
assert opinion.any(0).mean() < 0.5

# %% [markdown]
# So the programs are silent in most views, and that leaves two suspects. Where they
# speak, a one-hot suggestion enters eq. (5) as $\operatorname{softmax}(\beta\,\pi_g)$,
# close to uniform for a fresh agent's small $\beta$ (suspect 3), while A2T mixes the
# one-hot row itself (eq. 3). Where they are silent, a uniform row stays uniform whatever
# $\beta$ is, and the cosine cap of suspect 4 keeps at least `1 - cap` of KIAN's fused
# policy on it, however much the agent learns; A2T's attention logits come from a linear
# layer, not cosines, and have no such floor; nor has the reference code's KIAN on this
# task alone, which sums the policies' logits weighted by raw dot products (no cosine, no
# softmax over the policies). The runs below test both: `kian_temp0.25`
# (the cap lifted), `kian_query_gain4` (a larger initial $\beta$), advantage
# normalisation alone and with the gain, A2T with the same normalisation, the cap lifted
# with normalisation (run here only), and the reference's own 3-action KIAN (suspect 8,
# `kian_logit_fusion`, trained on every task of the study), in whose logit sum a silent
# program only shifts every logit by the same amount and so changes nothing. Seeds 0-4. The
# effect on this task's AUC is the third group of the table above; against the
# baselines:

# %% tags=["remove-input"]
display(Markdown(fidelity.versus_baselines_markdown(
    RESULTS, fidelity.OBSTACLE_VARIANTS, "obstacles")))
vs_do = fidelity.versus_baselines(RESULTS, fidelity.OBSTACLE_VARIANTS, "obstacles")
for r in vs_do:
    assert r["effect"] is None or 0.0 <= r["effect"][1] <= r["effect"][2] <= 1.0, r
    assert r["scores"] in ([], [g[0] for g in fidelity.GROUPS["obstacles"]]), r
display(Markdown(bullets(findings.obstacles_reading(vs_do, rows))
                 or "No Dynamic-Obstacles runs stored yet."))

# %% [markdown]
# What do the *trained* agents do there? The fig3 KIAN agents of this task are stored
# with their weights. Each plays episodes of the task with its knowledge; at every step
# we record whether a program speaks, the inner policy's weight $\hat w_{in}$, and, where
# a program speaks, the probability the fused policy and the inner policy each give to
# the action it suggests:

# %%
from kgrl_min.checkpoint import load_actor

do_paths = sorted((RESULTS / "fig3" / "Dynamic-Obstacles-16x16" / "kian")
                  .glob("seed_*/model.safetensors"))
do_steps = 100 if BUDGET == "smoke" else 400  # lockstep steps of 16 envs per agent
trace = {}
for path in do_paths:
    agent, _ = load_actor(path)
    envs = make_vec_env(do_id, 16, seed=seed(200))
    obs, _ = envs.reset(seed=seed(200))
    rec = {"speak": [], "w_in": [], "fused": [], "inner": [], "ends": 0, "wins": 0}
    with torch.no_grad():
        for _ in range(do_steps):
            rows_np = do_set(obs, A_do)  # (K, B, A)
            probs, _, ex = agent(torch.from_numpy(obs),
                                 torch.from_numpy(rows_np).transpose(0, 1))
            speaks = np.abs(rows_np - 1 / A_do).max(-1) > 1e-6  # (K, B)
            any_speaks = speaks.any(0)
            # the action of the first program that speaks, where one does
            k = speaks.argmax(0)
            said = rows_np[k, np.arange(len(obs))].argmax(-1)
            rec["speak"] += any_speaks.tolist()
            rec["w_in"] += ex["w_hat"][:, 0].tolist()
            pick = np.arange(len(obs))[any_speaks]
            rec["fused"] += probs[pick, said[pick]].tolist()
            rec["inner"] += ex["inner_probs"][pick, said[pick]].tolist()
            a = torch.multinomial(probs, 1).squeeze(1).numpy()
            obs, r, term, trunc, _ = envs.step(a)
            rec["ends"] += int((term | trunc).sum())
            rec["wins"] += int((r > 0).sum())
    envs.close()
    trace[path.parent.name] = {k: np.asarray(v) if isinstance(v, list) else v
                               for k, v in rec.items()}
for name, t in trace.items():
    silent = ~t["speak"]
    print(f"{name}: programs speak in {t['speak'].mean():.0%} of steps")
    print(f"    w_in {t['w_in'][silent].mean():.2f} where silent, "
          f"{t['w_in'][t['speak']].mean():.2f} where one speaks (cap {cap:.2f})")
    print(f"    the suggested action: fused {t['fused'].mean():.2f}, inner alone "
          f"{t['inner'].mean():.2f}; goal in {t['wins']} of {t['ends']} episodes")
for t in trace.values():  # the cap of suspect 4 bounds every weight the agents give
    assert t["w_in"].max() <= cap + 1e-6

# %% tags=["remove-input"]
if trace:
    silent_w = np.mean([t["w_in"][~t["speak"]].mean() for t in trace.values()])
    gain = np.mean([t["fused"].mean() - t["inner"].mean() for t in trace.values()])
    display(Markdown(
        f"Over the {len(trace)} stored agents, the inner policy holds "
        f"{silent_w:.2f} of the weight where the programs are silent, against a cap "
        f"of {cap:.2f}: the rest of the fused policy sits on uniform rows. Where a "
        "program speaks, fusing moves the probability of its action by "
        f"{gain:+.2f} on average from what the inner policy alone gives it."))
else:
    display(Markdown("No fig3 KIAN weights on Dynamic-Obstacles-16x16 are stored."))

# %% [markdown]
# ### MultiRoom-N4-S5: is the environment the paper's?
#
# Every method, ours and the baselines, ended every MultiRoom-N4-S5 episode of our first
# runs at the step limit. The task's name says 4 rooms of at most 5x5. The paper ran
# gym-minigrid 1.0.2, where that is what the name builds; minigrid 3 kept the id
# `MiniGrid-MultiRoom-N4-S5-v0` for a grid with 6 rooms (a registration slip it keeps for
# old results, Farama-Foundation/Minigrid issue #471) and calls the 4-room task v1. The
# same id, two tasks. How much harder is the legacy one for the knowledge? The programs'
# mean (`open_the_unlocked_door`, `go_to_the_goal`, `do_not_hit_walls`) played as a
# policy, on both:

# %%
from kgrl_min.lab import paper

mr_ids = {"v0": paper.LEGACY_MULTIROOM, "v1": paper.mg("MultiRoom-N4-S5")}
mr_episodes = 64 if BUDGET == "smoke" else 256
mr_success = {}
mr_rng = np.random.default_rng(seed(1))
for label, env_id in mr_ids.items():
    envs = make_vec_env(env_id, 64, seed=seed(1))
    mr_set = knowledge_for(env_id)
    obs, _ = envs.reset(seed=seed(1))
    first = envs.envs[0].unwrapped  # a SyncVectorEnv keeps its copies at hand
    rooms, limit = len(first.rooms), first.max_steps
    # the id's grid: gym-minigrid 1.0.2's 4 rooms in 80 steps, or the legacy 6 in 120
    assert (rooms, limit) == {"v0": (6, 120), "v1": (4, 80)}[label], env_id
    wins = ends = 0
    while ends < mr_episodes:
        mix = mr_set(obs, int(envs.single_action_space.n)).mean(0)  # (64, A)
        a = (mix.cumsum(-1) > mr_rng.random((64, 1))).argmax(-1)  # a draw per row
        obs, r, term, trunc, _ = envs.step(a)
        wins, ends = wins + int((r > 0).sum()), ends + int((term | trunc).sum())
    envs.close()
    mr_success[label] = wins / ends
    print(f"{label} ({rooms} rooms, {limit} steps): the programs' mean wins {wins} of "
          f"{ends} episodes ({wins / ends:.1%})")

# %% [markdown]
# PPO learns only from rewards it has seen, so on a task this sparse the first reward has
# to come from the untrained policy. How often does a *fresh* agent of each kind reach the
# goal of the 4-room task? (Two seeds each, three for the two fusions compared below; the
# KIAN rows are the default, a larger initial $\beta$ and the reference's logit fusion.)

# %%
from kgrl_min.actors import make_actor

FRESH = {"ppo": ("ppo", {}), "a2t": ("a2t", {}), "kian": ("kian", {}),
         "kian_naive": ("kian_naive", {}),
         "kian, query gain 8": ("kian", {"query_gain": 8.0}),
         "kian, logit fusion": ("kian", {"fusion_space": "logits"})}
fresh_episodes = 64 if BUDGET == "smoke" else 256  # per seed
COMPARED = ("kian", "kian_naive")  # the claim below: three seeds, the others two
fresh_success, fresh_ends = {}, {}
for label, (method, options) in FRESH.items():
    wins = ends = 0
    for s in [seed(0), seed(1), seed(2)][: 3 if label in COMPARED else 2]:
        torch.manual_seed(s)
        envs = make_vec_env(mr_ids["v1"], 64, seed=100 + s)
        A_mr = int(envs.single_action_space.n)
        mr_set = knowledge_for(mr_ids["v1"], n_actions=A_mr)
        agent = make_actor(method, A_mr, mr_set.names, **options)
        obs, _ = envs.reset(seed=100 + s)
        seen = 0
        with torch.no_grad():
            while seen < fresh_episodes:
                know = torch.from_numpy(mr_set(obs, A_mr)).transpose(0, 1)  # (B, K, A)
                probs = agent(torch.from_numpy(obs), know)[0]
                a = torch.multinomial(probs, 1).squeeze(1).numpy()
                obs, r, term, trunc, _ = envs.step(a)
                wins, seen = wins + int((r > 0).sum()), seen + int((term | trunc).sum())
        envs.close()
        ends += seen
    fresh_success[label], fresh_ends[label] = wins / ends, ends
    print(f"{label:20s} reaches the goal in {wins:3d} of {ends} episodes "
          f"({wins / ends:.1%})")
# The prose below reads this: the unsoftened mixture explores where eq. (5) does not.
# A fresh kian_naive wins about 1.5% of its episodes (seed offsets 0-2: 1.4-1.8% of
# 768), a fresh kian at most one in 768: with 768 episodes the chance that kian_naive
# wins none is about 1e-5, so the claim needs that many.
claims.check(
    "a fresh kian_naive (eq. 3) reaches the goal more often than a fresh kian (eq. 5)",
    lambda: fresh_success["kian_naive"] > fresh_success["kian"],
    have=min(fresh_ends["kian_naive"], fresh_ends["kian"]),
    need=768,
    unit="episodes per agent",
    detail=f"{fresh_success['kian_naive']:.1%} against {fresh_success['kian']:.1%}",
)

# %% [markdown]
# A fresh KIAN's $\beta$ is small (suspect 3), and eq. (5) turns each program's one-hot
# row into $\operatorname{softmax}(\beta\,\pi_g)$, close to uniform: the agent starts
# as a random walker, which in four rooms and 80 steps almost never finds the goal. The
# naive mixture of eq. (3) and A2T put the rows in unsoftened, so the programs can lead a
# fresh agent through some doors. Eq. (5) is the paper's fix for entropy imbalance
# (Fig. 5); on a task whose first reward depends on the programs it also removes the
# exploration the programs would give. (Generated:)

# %% tags=["remove-input"]
fresh_zero = [f"`{k}`" for k, v in fresh_success.items() if v == 0]
fresh_some = [f"`{k}` ({v:.1%})" for k, v in fresh_success.items() if v > 0]
display(Markdown(
    ("* Reach the goal at least once when fresh: " + ", ".join(fresh_some) + ".\n"
     if fresh_some else "* No fresh agent reaches the goal.\n")
    + ("* Never reach it when fresh: " + ", ".join(fresh_zero) + "." if fresh_zero
       else "* Every fresh agent reaches it at least once.")))

# %% [markdown]
# What do A2T and the naive mixture, the two that put the programs' rows in unsoftened,
# learn from the rewards they find? Their stored `fig3` runs log each policy's weight
# (`w_*` in `metrics.csv`) and the
# fused policy's entropy; below, the share of `open_the_unlocked_door` (the one program
# that leads through the rooms) and the fused policy's entropy over its maximum
# $\ln |A|$, mean over seeds, beside the fidelity runs that put the entropy bonus on
# $\pi_{in}$ alone (`--entropy-of inner`, suspect 6; they log $\pi_{in}$'s entropy,
# the one their bonus acts on, so only their weights are drawn):

# %%
DOOR = "w_open_the_unlocked_door"
mr_logs = {"a2t": ("fig3", "a2t"), "kian_naive": ("fig5", "kian_naive"),
           "kian_naive, pi_in bonus": ("fidelity", "kian_naive_inner_entropy"),
           "kian, pi_in bonus": ("fidelity", "kian_inner_entropy")}
mr_trend, mr_final, mr_learned = {}, {}, {}
fig, (ax_w, ax_h) = plt.subplots(1, 2, figsize=(width(), 3.4))
for label, (exp_name, method) in mr_logs.items():
    runs = [r for r in load_runs(RESULTS, exp_name, "MultiRoom-N4-S5", method)
            if DOOR in r["metrics"]]
    if not runs:
        continue
    n = min(len(r["metrics"]["frames"]) for r in runs)
    frames = runs[0]["metrics"]["frames"][:n] / 1e3
    door = np.mean([r["metrics"][DOOR][:n] for r in runs], axis=0)
    line, = ax_w.plot(frames, door, label=label)
    fused = exp_name != "fidelity"  # the logged entropy is of the fused policy
    ent = np.mean([r["metrics"]["entropy"][:n] for r in runs], axis=0) / math.log(7)
    if fused:
        ax_h.plot(frames, ent, label=label, color=line.get_color())
    mr_trend[label] = (door[0], door[-1], ent[-1] if fused else None, len(runs))
    mr_final[label] = [stats.final_return(r) for r in runs]
    mr_learned[label] = stats.learns(runs)
ax_w.set(xlabel="frames (thousands)", ylabel="weight of open_the_unlocked_door")
ax_h.set(xlabel="frames (thousands)", ylabel="fused entropy / ln |A|")
fig.legend(*ax_w.get_legend_handles_labels(), loc="outside lower center", ncol=2,
           fontsize=9)
show(fig, "MultiRoom-N4-S5 (4 rooms), stored runs: the door program's weight and the "
     "fused policy's entropy over training, mean over seeds (results/fig3: the fig3 "
     "and fig5 runs; results/fidelity)")
for label, (w0, w1, h1, k) in mr_trend.items():
    h = "" if h1 is None else f", entropy {h1:.2f} of max"
    print(f"{label:23s} door {w0:.2f} -> {w1:.2f}{h}, final "
          f"{np.mean(mr_final[label]):.2f} ({k} seeds)")

# %% [markdown]
# (Generated:)

# %% tags=["remove-input"]
display(Markdown(bullets(findings.door_reading(mr_trend, mr_final, mr_learned))
                 or "No MultiRoom runs with weight logs stored."))

# %% [markdown]
# Our first runs were on v0; they stay in `results/` as the experiment `multiroom_v0`,
# and `fig3` and `fig4` now run v1 (`kgrl_min.lab.paper.MINIGRID_VERSION`; a test pins
# every task's grid size, step limit and action count to gym-minigrid 1.0.2's). The
# same cells on both (final return, mean [95% interval] over seeds, and the seeds whose
# running return reaches 0.5):

# %% tags=["remove-input"]
mr_table = report.multiroom_table(RESULTS)
display(Markdown("\n".join(mr_table) or "No MultiRoom runs are stored yet."))
display(Markdown(bullets(findings.multiroom_reading(report.multiroom_rows(RESULTS),
                                                   mr_success))))

# %% [markdown]
# ### KeyCorridorS3R2: the other sparse task
#
# KeyCorridorS3R2 (1M frames) also pays only at the goal: find the key in a side room,
# open the locked door, pick up the ball behind it. The same question on both tasks:
# which fusion, and which distribution the entropy bonus acts on, let PPO learn at all?
# Every stored run on the two (fig3's methods; eq. 3, Fig. 5's ablation; the fidelity
# runs with the bonus on $\pi_{in}$), final return and the seeds that reach 0.5:

# %% tags=["remove-input"]
sparse = report.sparse_table(RESULTS)
display(Markdown("\n".join(sparse) or "No runs on the sparse tasks are stored yet."))

# %% [markdown]
# (Generated: eq. 5 against eq. 3, each with the bonus on the fused policy and on
# $\pi_{in}$; P(row > KIAN) is the probability of improvement on the final return.)

# %% tags=["remove-input"]
display(Markdown(bullets(findings.sparse_reading(report.sparse_rows(RESULTS),
                                                 report.SPARSE_TASKS))
                 or "Too few sparse-task runs to compare."))

# %% [markdown]
# ### The evaluation protocol
#
# The same default-KIAN agents evaluated three ways: sampled actions with a fixed share of
# the episodes per parallel env (ours), greedy actions, and the reference's first 100
# episodes to finish. Mean return, 95% interval over seeds (runs):

# %% tags=["remove-input"]
display(Markdown(fidelity.protocol_table(RESULTS)))

# %% [markdown]
# ### Suspect 7: continuous KIAN on FetchPush
#
# On Fetch, KIAN's weights $\hat w = \operatorname{softmax}(\Phi(\mathbf s)\cdot\mathbf k)$
# (raw dot products, $c = 1$) moved onto the inner policy early in training in our runs
# (how early: generated below the table). Two candidates: SAC's entropy weight $\alpha$
# starts at 1, and eq. (8)'s
# log-probability is lower when the inner policy carries the weight (a spread-out
# tanh-Gaussian has a lower density than a program's fixed-std Gaussian at its mean), so
# the entropy term alone pays the agent to leave its knowledge; and raw dot products can
# saturate the softmax. The `fidelity_fetch` experiment trains short diagnostic runs (3,000
# steps, the tutorial preset: far from the paper's 1M steps, so it says nothing about final
# success) with $\alpha_0 = 0.1$ and $0.01$, with $c = 4$, with $\alpha_0 = 0.1$ and
# $c = 4$ together, and with eq. (9), the exact mixture density, instead of eq. (8).
#
# A third candidate is the gradient the choice gets. The Gumbel-softmax is straight-through:
# the actor loss sees $Q$ only at the chosen action, and the weights learn from
# $\nabla_{\mathbf a} Q\cdot\mathbf a_e$, a linearisation at that action that favours
# whichever candidate is larger along $\nabla_{\mathbf a} Q$ (the inner policy's
# $\tanh$-squashed actions are larger than a program's half-steps), whether or not its $Q$
# is higher. With one inner policy and $K$ programs the exact expectation is cheap:
#
# $$L_\pi = \mathbb E\Big[\alpha\log\pi(\mathbf a\mid\mathbf s)
#   - \sum_{e}\hat w_e\,\min_i Q_i(\mathbf s, \mathbf a_e)\Big],$$
#
# every candidate $\mathbf a_e$ (the inner sample and each program's mean) scored by its own
# $Q$ (`--sac-choice-gradient expected`, variant `kian_expected_q`). Two more suspects:
# the inner action is trained on the very critic that judges the choice, so the choice's
# gradient also pulls the inner action toward winning it (`--sac-choice-gradient
# detached-inner`, `kian_detached_inner`: the inner action a constant in the choice's
# $Q$, the inner policy trained by its own SAC loss); and unbounded dot products let the
# softmax saturate (`--sac-weight-logits cosine`, `kian_cosine`: cosines in $[-1, 1]$
# over $c$, as in the discrete KIAN; the knowledge can then never get less than
# $K e^{-1/c} / (e^{1/c} + K e^{-1/c})$, the column "least it can be"):

# %% tags=["remove-input"]
display(Markdown(fidelity.continuous_table(RESULTS)))
# how early the default's weight left the knowledge, per stored seed
took = findings.inner_takeover(
    load_runs(RESULTS, fidelity.FETCH_EXPERIMENT, method=fidelity.DEFAULT))
if took:
    display(Markdown("In the default runs the inner weight first exceeded 0.99 after "
                     + ", ".join(f"{u:,} SAC updates (seed {s})" for s, u in took)
                     + "."))
fetch_text = findings.fetch_reading(fidelity.continuous_rows(RESULTS))
if fetch_text:
    display(Markdown(fetch_text))

# %% [markdown]
# ## What the runs say
#
# (Generated from the table above.)

# %% tags=["remove-input"]
conclusions = findings.study_conclusions(rows, fidelity.minimal_set(RESULTS))
display(Markdown(bullets(conclusions) or "No fidelity runs are stored yet."))

# %% [markdown]
# ## Summary
#
# * Where a paper's text and its code differ, each difference is an option, the text's
#   reading the default, and a sweep with enough seeds decides; the verdict is computed from
#   stored runs, never typed.
# * Multi-hot rows make eq. (5) twice as sharp at the same $\beta$; a fresh agent's $\beta$ is
#   small; the cosine cap keeps some weight on the knowledge whatever the agent learns.
# * Options the runs do not support stay options: the defaults remain the paper's text.
# * Where a task's programs are silent most of the time (Dynamic-Obstacles), how the policies
#   are fused matters most: in a sum of logits a silent program changes nothing, in a
#   mixture of distributions it adds uniform mass. The fusion rule is part of the method,
#   and the reference code switches it by the number of actions.
# * Check the environment before the method: an id is not a task. minigrid 3's
#   MultiRoom-N4-S5-v0 has 6 rooms where the paper's had 4, and every method failed it.
# * Where rewards are rare, the entropy bonus steers: on the fused policy it pulls the
#   weights onto programs that say nothing, on $\pi_{in}$ alone it leaves them to the
#   rewards (the MultiRoom runs above say how far each gets in the paper's budget).
# * Eq. (5) is a fix for entropy imbalance; on a sparse task it also softens the programs
#   that would give a fresh agent its first rewards. Which of eq. (3) and eq. (5), with
#   which entropy bonus, learns MultiRoom and KeyCorridor is in the generated reading of
#   the sparse-task table: a measurement beside Fig. 5's claim, not a reading of it.
#
# ## Exercises
#
# 1. Add a hypothesis of your own: an option in `kgrl_min`, a line in
#    `FIDELITY_VARIANTS`, then `python -m kgrl_min.sweep run fidelity --out results
#    --methods YOUR_LABEL --seeds 0-4` and rebuild this page.
# 2. The multi-hot encoding equals the normalised one at twice the $\beta$ (the plot above).
#    Which query gain makes `kian` behave like `kian_multihot` at the start of training?
#    Check it with the median $\beta$ cell.
# 3. Continuous KIAN's choice is a straight-through hard Gumbel-softmax: the critic's
#    gradient reaches the weights only through the soft relaxation. Add an option that
#    detaches it (the weights then learn only from the log-probability of eq. (8)) and add
#    it to `FIDELITY_FETCH_VARIANTS`. Do the weights stay alive?
# 4. Run `kgrl_min.evaluate` with `--greedy` on a stored agent (train one first: weights are
#    not committed). Why does a greedy KIAN fail on Empty-16x16 where a sampling one does not?
# 5. In the logit fusion, what does a program whose coefficient grows large do to the actions
#    it does not allow? Train `--fusion-space logits` on Dynamic-Obstacles for 100K frames
#    and plot the logged shares (`w_*` in `metrics.csv`): which program takes over, and why
#    that one?
# 6. Build `MultiRoomEnv(minNumRooms=n, maxNumRooms=n, maxRoomSize=5)` for n = 2 to 6 and
#    measure the programs' mean success per n, as in the MultiRoom cell. How fast does the
#    chance of a first reward fall with each room, and what does that mean for a PPO agent
#    that only learns from rewards it has seen?

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
