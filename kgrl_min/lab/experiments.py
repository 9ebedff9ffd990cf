"""The paper's experiments as data: tasks, methods, seeds, frames and evaluations.

Every experiment of Sec. 5 and Apps. B, C, F is a :class:`kgrl_min.lab.grid.Experiment`;
``cells()`` expands it into one :class:`~kgrl_min.lab.grid.Cell` per (task, method,
seed): one training run plus the evaluations that reuse its agent. ``kgrl_min.sweep``
runs cells; ``kgrl_min.lab.report`` compares them with the paper's numbers
(:mod:`kgrl_min.lab.paper`: ``TABLE1``, ``TABLE2``, and the statements of Figs. 3-5 and
App. F, ``FIGURE_CLAIMS``).

Where a run lives: ``<results>/<home>/<task>/<method>/seed_<s>/``. Every intra-task
training run (Sec. 5.1: one task, the initial knowledge set fixed) has
``home = "fig3"``, because the paper evaluates Tables 1-2 and draws Fig. 5 "with the
same policies": ``sweep run table1`` trains (or reuses) ``fig3/DoorKey-5x5/kian/seed_0``
and adds its zero-shot evaluations there.

Choices where Apps. B-C are ambiguous (each is also said where it is used):
* Table 2 "DoorKey-5x5 -> Empty-Random": the test grid is Empty-Random-5x5.
* Table 1 Fetch "5x" / "10x" goal range: the source does not define it, and its one
  literal reading, the env's ``target_range`` times 5 and 10, cannot be what the paper
  ran: it puts 85% (5x) and 96% (10x) of Push goals off the table
  (``scripts/fetch_goal_ranges.py``, ``results/fetch_goal_ranges.json``), where no push
  reaches them, while the paper reports 0.93 and 0.70 success for KIAN. So those
  evaluations stay ``blocked`` (listed, not run) until the paper's range is known.
* Table 2 Fetch "-> Reach": Reach's observation has another size than the training
  task's, and the source does not say how the agents read it: ``blocked``.
* Fig. 4 Setup 6 "??": DoorKey-8x8's ``open_the_door`` key initialises KeyCorridor's
  ``open_the_locked_door`` (the door the key opens, as in DoorKey).
* Fig. 4 Fetch pairs are not named in the source; App. C gives M2 learning rates for
  Push and PickAndPlace, so we take PickAndPlace -> Push and Push -> PickAndPlace.
* App. F speaks of "random or irrelevant policies" without saying which it used, so
  both are run: real programs written for other tasks (``Unlock-2+2``, ``Unlock-2+4``;
  none can fire in Unlock, which has no ball, goal or lava, so they always say "no
  opinion") and fixed random rules (``Unlock-2+2random``, ``Unlock-2+4random``; one
  confident action per view, the harder kind).
* Evaluations sample actions (not argmax), 100 episodes, env seed
  ``grid.EVAL_SEED_OFFSET + seed``, so no evaluation episode shares a seed with
  training.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from .grid import Cell, Eval, Experiment, Task
from .paper import (FETCH_FRAMES, FETCH_IDS, FETCH_METHODS, LEGACY_MULTIROOM,
                    MINIGRID_FRAMES, MINIGRID_METHODS, TABLE1, TABLE2,
                    TABLE_FETCH_METHODS, TABLE_MINIGRID_METHODS, mg)

REACH_BLOCK = ("FetchReach's observation (10 + goal) is not Push's (25 + goal): "
               "kgrl_min.evaluate refuses the transfer, and the paper does not say how "
               "its agents read Reach")
GOAL_RANGE_BLOCK = ("the paper does not define its 5x / 10x goal range, and "
                    "target_range x5 / x10 puts most goals off the table "
                    "(results/fetch_goal_ranges.json) where the paper reports high "
                    "success: no reading that matches the paper is known")


def _intra_task(label: str, evals: tuple[Eval, ...] = ()) -> Task:
    """A Sec. 5.1 training run (home fig3), with the evaluations an experiment adds."""
    if label in MINIGRID_FRAMES:
        return Task(label, mg(label), MINIGRID_FRAMES[label], evals=evals, home="fig3",
                    methods=None)
    return Task(label, FETCH_IDS[label], FETCH_FRAMES[label], ("--preset", "paper"),
                evals, methods=FETCH_METHODS, home="fig3")


def _mg_evals(*targets: str) -> tuple[Eval, ...]:
    return tuple(Eval(t, mg(t)) for t in targets)


def _table_tasks(table: dict) -> tuple[Task, ...]:
    """One training task per train column, with an evaluation per test column."""
    by_train: dict[str, list[Eval]] = {}
    for train, test in table:
        if train in FETCH_FRAMES:
            if test.endswith("x"):  # a goal-range variant of the training task
                ev = Eval(test, FETCH_IDS[train], blocked=GOAL_RANGE_BLOCK)
            elif test == "Reach":
                ev = Eval(test, FETCH_IDS[test], blocked=REACH_BLOCK)
            else:
                ev = Eval(test, FETCH_IDS[test])
        else:
            ev = Eval(test, mg(test))
        by_train.setdefault(train, []).append(ev)
    tasks = []
    for train, evals in by_train.items():
        t = _intra_task(train, tuple(evals))
        fetch = train in FETCH_FRAMES
        methods = TABLE_FETCH_METHODS if fetch else TABLE_MINIGRID_METHODS
        tasks.append(replace(t, methods=methods))
    return tuple(tasks)


# --- Fig. 4: inter-task setups (App. C) ---------------------------------------------
FIG4_BLOCK = ("needs kgrl_min.train options to start a SAC-family agent from an M1 "
              "run (App. C, Fetch: critic and query reused, M1's inner policy added to "
              "the knowledge set)")
#: where a fig4 KIAN run finds its M1 agent: the fig3 KIAN run of M1 with the same seed
#: (``{results}`` and ``{seed}`` are filled in by Cell.train_argv)
M1_RUN = "{results}/fig3/{m1}/kian/seed_{seed}"


@dataclass(frozen=True)
class Setup:
    name: str
    m1: str
    m2: str
    #: KIAN's M2 key name -> M1 key it is initialised from (kept frozen in M2)
    reuse: dict
    note: str = ""


FIG4_SETUPS = (
    Setup("S1", "Dynamic-Obstacles-16x16", "LavaCrossingS9N2",
          {"go_to_the_goal": "go_to_the_goal", "do_not_hit_lava": "do_not_hit_balls"}),
    Setup("S2", "Unlock", "DoorKey-8x8",
          {"pick_up_the_key": "pick_up_the_key", "open_the_door": "open_the_door"}),
    Setup("S3", "Dynamic-Obstacles-16x16", "MultiRoom-N4-S5",
          {"go_to_the_goal": "go_to_the_goal"}),
    Setup("S4", "Unlock", "MultiRoom-N4-S5",
          {"open_the_unlocked_door": "open_the_door"}),
    Setup("S5", "Dynamic-Obstacles-16x16", "KeyCorridorS3R2",
          {"pick_up_the_ball": "go_to_the_goal"}),
    Setup("S6", "DoorKey-8x8", "KeyCorridorS3R2",
          {"pick_up_the_key": "pick_up_the_key",
           "open_the_locked_door": "open_the_door",
           "pick_up_the_ball": "go_to_the_goal"},
          note="App. C writes '??' for the target of 'open the door'; we chose "
               "open_the_locked_door"),
    # Fetch: App. C names no pairs; M2 gets 0.4M steps, lr 7.5e-4 (Push) / 1e-3
    # (PickAndPlace)
    Setup("F1", "PickAndPlace", "Push", {},
          note="pair chosen by us; M2 lr 7.5e-4, 0.4M steps"),
    Setup("F2", "Push", "PickAndPlace", {},
          note="pair chosen by us; M2 lr 1e-3, 0.4M steps"),
)


def _fig4_tasks() -> tuple[Task, ...]:
    """MiniGrid (App. C): RL, KoGuN and A2T learn M2 from scratch, which is exactly the
    fig3 run of M2 (shared); KIAN starts its external keys from M1's (mapped by name,
    fixed) and learns the rest from scratch: its own run per setup, under fig4/."""
    tasks, scratch = [], []
    for s in FIG4_SETUPS:
        label = f"{s.name}-{s.m1}-to-{s.m2}"
        if s.m2 in MINIGRID_FRAMES:
            if s.m2 not in scratch:
                scratch.append(s.m2)
                tasks.append(Task(s.m2, mg(s.m2), MINIGRID_FRAMES[s.m2], home="fig3",
                                  methods=("ppo", "kogun", "a2t")))
            key_map = ",".join(f"{new}={old}" for new, old in s.reuse.items())
            tasks.append(Task(label, mg(s.m2), MINIGRID_FRAMES[s.m2],
                              ("--init-keys", M1_RUN.replace("{m1}", s.m1),
                               "--key-map", key_map), methods=("kian",)))
        else:
            lr = "7.5e-4" if s.m2 == "Push" else "1e-3"
            tasks.append(Task(label, FETCH_IDS[s.m2], 400_000,
                              ("--preset", "paper", "--sac-lr", lr),
                              methods=("sac", "kogun", "a2t", "kian"),
                              blocked=FIG4_BLOCK))
    return tuple(tasks)


def _multiroom_v0_tasks() -> tuple[Task, ...]:
    """The MultiRoom runs made on the 6-room legacy id before the mix-up was found: the
    fig3 cells and fig4's S3/S4 KIAN, unchanged but for the env and the label."""
    tasks = [Task("MultiRoom-N4-S5-v0", LEGACY_MULTIROOM,
                  MINIGRID_FRAMES["MultiRoom-N4-S5"])]
    for t in _fig4_tasks():
        if t.env == mg("MultiRoom-N4-S5") and t.home is None:
            tasks.append(replace(t, label=f"{t.label}-v0", env=LEGACY_MULTIROOM))
    return tuple(tasks)


# --- App. F: Unlock with irrelevant policies ----------------------------------------
APPF_RELEVANT = ("pick_up_the_key", "open_the_door")
#: real programs written for other tasks; none can fire in Unlock (no ball, no goal, no
#: lava)
APPF_IRRELEVANT = ("pick_up_the_ball", "go_to_the_goal", "do_not_hit_lava",
                   "do_not_hit_balls")
#: the paper's "random" policies (App. F names both kinds, not which it used): fixed
#: random rules, one confident action per view (kgrl_min.knowledge.minigrid.RandomRule)
APPF_RANDOM = tuple(f"random_rule_{i}" for i in range(4))


def _appf_tasks() -> tuple[Task, ...]:
    base = _intra_task("Unlock")
    tasks = [replace(base, label="Unlock")]  # 2 relevant: the fig3 runs themselves
    for kind, extra in (("", APPF_IRRELEVANT), ("random", APPF_RANDOM)):
        for n in (2, 4):
            names = ",".join(APPF_RELEVANT + extra[:n])
            # PPO never reads G, so App. F's one PPO curve is fig3's Unlock PPO: a PPO
            # run per knowledge set gives the same weights and metrics (checked: only
            # the stored --knowledge argument differs)
            tasks.append(Task(f"Unlock-2+{n}{kind}", mg("Unlock"),
                              MINIGRID_FRAMES["Unlock"], ("--knowledge", names),
                              methods=("kian",), home="appF"))
    return tuple(tasks)


# --- the fidelity study (why our KIAN trails the paper's) ------------------------------
#: hypothesis label -> (the trainer's method, its flags); each changes one thing from the
#: default KIAN (the paper's text as we read it), except ``kian_reference``, which is all
#: that the reference code does differently at once (``--preset reference``)
#: App. B.2's settings, which no run had used, for every method: each alone, then all
#: together (label suffix -> flags)
APPENDIX_B_SETTINGS = {
    "view5": ("--view-size", "5"),
    "six_actions": ("--actions", "six"),
    "ent0": ("--ent-coef", "0"),  # the search's other value (0.01: the default)
    "paper_text": ("--preset", "paper-text"),  # 5x5, six actions, 0.01
    "paper_text_ent0": ("--preset", "paper-text", "--ent-coef", "0"),
}
FIDELITY_VARIANTS = {
    "kian_key_head": ("kian", ("--inner-key", "head")),
    "kian_multihot": ("kian", ("--knowledge-encoding", "multihot")),
    "kian_ref_programs": ("kian", ("--knowledge-conditions", "reference")),
    "kian_query_gain4": ("kian", ("--query-gain", "4")),
    "kian_query_gain8": ("kian", ("--query-gain", "8")),
    "kian_temp0.25": ("kian", ("--temperature", "0.25")),
    "kian_inner_entropy": ("kian", ("--entropy-of", "inner")),
    "kian_norm_adv": ("kian", ("--norm-adv",)),
    "kian_reference": ("kian", ("--preset", "reference")),
    # the two options that helped alone, together: do their effects add up?
    "kian_gain4_norm_adv": ("kian", ("--query-gain", "4", "--norm-adv")),
    # Dynamic-Obstacles only: the option that helped there most, with normalisation
    "kian_temp0.25_norm_adv": ("kian", ("--temperature", "0.25", "--norm-adv")),
    # what the reference code does on its one 3-action task (Dynamic-Obstacles), tried
    # on every task of the study
    "kian_logit_fusion": ("kian", ("--fusion-space", "logits")),
    # MultiRoom and KeyCorridor only: eq. 3 (whose fresh agent explores with the
    # programs) without the entropy bonus on the fused policy that pulls the weights
    # onto silent programs
    "kian_naive_inner_entropy": ("kian_naive", ("--entropy-of", "inner")),
    **{f"kian_{k}": ("kian", v) for k, v in APPENDIX_B_SETTINGS.items()},
}
#: a baseline given a KIAN variant's PPO change (advantage normalisation is PPO tuning,
#: not KIAN): is the comparison with Fig. 3's baselines fair? Not a KIAN hypothesis, so
#: not a row of the study; a column beside the baselines (kgrl_min.lab.fidelity)
FIDELITY_BASELINE_VARIANTS = {"a2t_norm_adv": ("a2t", ("--norm-adv",))}
#: App. B.2's settings apply to every method: PPO with each, and A2T (the baseline
#: closest to KIAN) with the paper's text at both entropy coefficients, so that a change
#: in KIAN's rows can be read against the same change on the other side. Each is read
#: against its own method under the default settings (ppo_view5 vs ppo), not against
#: KIAN: neither a row of the study nor a column of its baseline table
FIDELITY_SETTING_BASELINES = {
    **{f"ppo_{k}": ("ppo", v) for k, v in APPENDIX_B_SETTINGS.items()},
    **{f"a2t_{k}": ("a2t", APPENDIX_B_SETTINGS[k])
       for k in ("paper_text", "paper_text_ent0")},
}
#: the setting baselines that also train on Unlock, the task of the paper's RL row
#: (PPO 0.92 there): PPO's, which are what that row is about
FIDELITY_UNLOCK_BASELINES = tuple(f"ppo_{k}" for k in APPENDIX_B_SETTINGS)
#: what each variant tests: the hypotheses of the fidelity study (chapter 10)
FIDELITY_HYPOTHESES = {
    "kian_key_head": "1. inner key: a state-dependent head (reference), not a vector",
    "kian_multihot": "2. knowledge encoding: multi-hot 0/1 rows into eq. 5",
    "kian_ref_programs": "5. programs: the reference's conditions (all targets, any "
                         "door, beside-cells)",
    "kian_query_gain4": "3. initial beta: query init x4 (beta about 4x larger)",
    "kian_query_gain8": "3. initial beta: query init x8 (the dose-response of 3)",
    "kian_temp0.25": "4. cosine cap: temperature 0.25 lifts the inner weight's cap",
    "kian_inner_entropy": "6. PPO: entropy bonus on pi_in, not the fused pi",
    "kian_norm_adv": "6. PPO: per-minibatch advantage normalisation",
    "kian_reference": "all reference-code choices at once (--preset reference)",
    "kian_gain4_norm_adv": "3 + 6: query init x4 and advantage normalisation together",
    "kian_temp0.25_norm_adv": "4 + 6: temperature 0.25 and advantage normalisation "
                              "(Dynamic-Obstacles only)",
    "kian_logit_fusion": "8. fusion: logits weighted by raw dot products (the "
                         "reference's KIAN on its 3-action task)",
    "kian_naive_inner_entropy": "5 + 6: eq. 3 with the entropy bonus on pi_in "
                                "(MultiRoom, KeyCorridor only)",
    "kian_naive": "Fig. 5: eq. 3 instead of eq. 5 (the ablation)",
    "a2t_norm_adv": "fairness: A2T with the advantage normalisation a KIAN variant "
                    "gets (a baseline, not a KIAN option)",
    "kian_view5": "9. App. B.2.1: a 5x5 agent view (--view-size 5), not MiniGrid's 7x7",
    "kian_six_actions": "10. App. B.2.1: six actions, no done (--actions six)",
    "kian_ent0": "11. App. B.2.4: entropy coefficient 0, the search's other value",
    "kian_paper_text": "9 + 10: --preset paper-text (5x5 view, six actions, "
                       "entropy 0.01)",
    "kian_paper_text_ent0": "9 + 10 + 11: --preset paper-text --ent-coef 0",
    **{f"{m}_{k}": f"{name} with App. B.2.1's {what} (a baseline, not a KIAN option)"
       for m, name in (("ppo", "PPO"), ("a2t", "A2T"))
       for k, what in (("view5", "5x5 view"), ("six_actions", "six actions"),
                       ("ent0", "entropy coefficient 0"),
                       ("paper_text", "settings (--preset paper-text)"),
                       ("paper_text_ent0", "settings at entropy coefficient 0"))
       if f"{m}_{k}" in FIDELITY_SETTING_BASELINES},
}
#: App. B.2.4: "The coefficient of the entropy term alpha is searched to be 0 or 0.01,
#: the default value." How the better of the two was chosen, the paper does not say.
ENT_COEF_SELECTION = (
    "The paper states no criterion for its entropy search (no score, no validation "
    "split, no per-task values). Ours, per training task and method: the coefficient "
    "whose runs have the higher mean training AUC over the seeds (the efficiency "
    "score of the fidelity table: the mean running return over the task's budget); a "
    "tie keeps 0.01, the paper's default. Only training curves choose: the zero-shot "
    "cells of a training task take the agents of the coefficient chosen there, so "
    "that no test score picks its own winner.")
#: the search's pairs: the cell at 0.01 -> its cell at 0
ENT_COEF_PAIRS = {"kian": "kian_ent0", "ppo": "ppo_ent0",
                  **{f"{m}_paper_text": f"{m}_paper_text_ent0"
                     for m in ("kian", "ppo", "a2t")}}


def better_ent_coef(auc_at_001, auc_at_0) -> float:
    """The entropy coefficient ENT_COEF_SELECTION keeps (0.01 or 0.0), given the
    training AUCs of the runs at each (one per seed); 0.01 while either has no run."""
    if len(auc_at_001) == 0 or len(auc_at_0) == 0:
        return 0.01
    mean = lambda xs: sum(map(float, xs)) / len(xs)  # noqa: E731
    return 0.0 if mean(auc_at_0) > mean(auc_at_001) else 0.01


FIDELITY_BASE = ("ppo", "kian", "kian_naive")
#: the evaluation protocol (hypothesis 5b): greedy actions and the reference's
#: first-finished episodes, for the default KIAN on two zero-shot cells with large gaps
#: (not DoorKey-16x16: 100 episodes of up to 2,560 steps each cost minutes per run), on
#: every seed of the fig3 runs: their weights are committed (Table 1-2's agents, retrained
#: for them under the numeric pins; kgrl_min.lab.weights)
_PROTOCOL_EVALS = ("kian",)
_PROTOCOL_SEEDS = tuple(range(10))


#: zero-shot episodes per evaluation of a variant (and of kian_naive). PPO and the default
#: KIAN keep the fig3 runs' own 100-episode evaluations; a variant's is cut to 32 because 100 episodes of up to
#: 2,560 steps (DoorKey-16x16) cost minutes per run on 2 cores. Both are unbiased
#: estimates of a run's mean return; the variants' are noisier, which widens their
#: spread over seeds and makes the comparison conservative, not biased.
FIDELITY_VARIANT_EPISODES = 32


def _fidelity_evals(tests: tuple[str, ...], protocol_tests: tuple[str, ...]):
    full = ("ppo", "kian")  # the fig3 runs' own 100-episode evaluations
    variants = tuple(m for m in _FIDELITY_ALL if m not in full)
    evals = [Eval(t, mg(t), methods=full) for t in tests]
    evals += [Eval(t, mg(t), episodes=FIDELITY_VARIANT_EPISODES, methods=variants)
              for t in tests]
    for t in protocol_tests:
        evals.append(Eval(f"{t}-greedy", mg(t), greedy=True, methods=_PROTOCOL_EVALS,
                          seeds=_PROTOCOL_SEEDS))
        evals.append(Eval(f"{t}-first", mg(t), protocol="first-finished",
                          methods=_PROTOCOL_EVALS, seeds=_PROTOCOL_SEEDS))
    return tuple(evals)


#: Dynamic-Obstacles-16x16 is where our KIAN fails outright in fig3 (its policy stays
#: near uniform while A2T learns the task). Its two programs have no opinion (a uniform
#: row) in most views: the cosine cap keeps at least e/(e + 2/e) = 21% of KIAN's weight
#: on those rows (temperature 0.25 lifts the cap), and where they speak eq. 5 softens a
#: one-hot row for a small beta (query gain 4). Beside them advantage normalisation,
#: alone and with the gain or the cap lifted, the reference's logit fusion, and A2T with
#: the same PPO change. Seeds 0-4, the seeds of fig3's baselines there
FIDELITY_OBSTACLE_VARIANTS = ("kian_temp0.25", "kian_query_gain4", "kian_norm_adv",
                              "kian_gain4_norm_adv", "kian_temp0.25_norm_adv",
                              "kian_logit_fusion", "a2t_norm_adv")
#: MultiRoom-N4-S5 (the paper's 4 rooms): no method learns it in 500K frames, and in
#: chapter 10's probe a fresh default KIAN never reaches the goal where the programs'
#: mean, A2T and kian_naive sometimes do: eq. 5 with a fresh agent's small beta flattens
#: the programs' rows towards uniform. The first two candidates: a larger initial beta
#: (query gain 8; its fresh agent reaches the goal at times) and the reference's logit
#: fusion (silent programs neutral; its fresh agent does not). In the stored runs
#: of A2T and kian_naive, whose fresh agents do reach the goal, the weights move onto
#: the silent programs and the entropy to its maximum: the entropy bonus on the fused
#: policy, not rewards, steers them; so the bonus on pi_in alone, with eq. 5 and with
#: eq. 3. Seeds 0-4
FIDELITY_MULTIROOM_VARIANTS = ("kian_query_gain8", "kian_logit_fusion",
                               "kian_inner_entropy", "kian_naive_inner_entropy")
#: variants trained on the two sparse tasks only (MultiRoom and KeyCorridor)
FIDELITY_SPARSE_ONLY = ("kian_naive_inner_entropy",)
#: KeyCorridorS3R2 (1M frames): our default KIAN ends at 0 return there too, and its
#: fresh agent reaches the goal far less often than A2T's (chapter 10's probe on
#: MultiRoom, the same mechanism): the option that let KIAN learn MultiRoom, seeds 0-4;
#: and, since fig5's kian_naive (eq. 3, fused bonus) learns KeyCorridor where KIAN does
#: not, eq. 3 with the bonus on pi_in: the other corner of fusion x bonus placement
FIDELITY_KEYCORRIDOR_VARIANTS = ("kian_inner_entropy", "kian_naive_inner_entropy")
#: variants trained on Dynamic-Obstacles only (a follow-up of what it measured there)
FIDELITY_OBSTACLE_ONLY = ("kian_temp0.25_norm_adv",)
_FIDELITY_ALL = tuple(m for m in (*FIDELITY_BASE, *FIDELITY_VARIANTS,
                                  *FIDELITY_BASELINE_VARIANTS,
                                  *FIDELITY_SETTING_BASELINES)
                      if m not in (*FIDELITY_OBSTACLE_ONLY, *FIDELITY_SPARSE_ONLY))


def _fidelity_tasks() -> tuple[Task, ...]:
    empty = _intra_task("Empty-Random-5x5", _fidelity_evals(
        ("Empty-Random-6x6", "Empty-8x8", "Empty-16x16"), ("Empty-16x16",)))
    doorkey = _intra_task("DoorKey-5x5", _fidelity_evals(
        ("DoorKey-8x8", "DoorKey-16x16"), ("DoorKey-8x8",)))
    # the baseline variants train on the two 75K tasks (a fairness check beside the
    # baselines' fig3 runs, not a grid of its own: Unlock at 300K costs 4x more per run)
    # and on Dynamic-Obstacles, where A2T is the one method that learns
    doorkey, empty = (replace(t, methods=_FIDELITY_ALL) for t in (doorkey, empty))
    unlock = replace(_intra_task("Unlock"),
                     methods=tuple(m for m in _FIDELITY_ALL
                                   if m not in (*FIDELITY_BASELINE_VARIANTS,
                                                *FIDELITY_SETTING_BASELINES)
                                   or m in FIDELITY_UNLOCK_BASELINES))
    obstacles = replace(_intra_task("Dynamic-Obstacles-16x16"),
                        methods=(*FIDELITY_BASE, *FIDELITY_OBSTACLE_VARIANTS))
    multiroom = replace(_intra_task("MultiRoom-N4-S5"),
                        methods=(*FIDELITY_BASE, *FIDELITY_MULTIROOM_VARIANTS))
    keycorridor = replace(_intra_task("KeyCorridorS3R2"),
                          methods=(*FIDELITY_BASE, *FIDELITY_KEYCORRIDOR_VARIANTS))
    return (doorkey, empty, unlock, obstacles, multiroom, keycorridor)


#: hypothesis 7 (continuous): continuous KIAN's weights collapse onto the inner policy
#: within ~100 updates on FetchPush. A short diagnostic run (the tutorial preset, 3,000
#: steps: 2,000 updates after SAC's 1,000 random steps) shows whether an option keeps the
#: knowledge weights alive; it is far from the paper's 1M steps and says nothing about
#: final success.
FIDELITY_FETCH_VARIANTS = {
    "kian_alpha0.1": ("kian", ("--sac-init-alpha", "0.1")),
    "kian_c4": ("kian", ("--temperature", "4")),
    "kian_alpha0.1_c4": ("kian", ("--sac-init-alpha", "0.1", "--temperature", "4")),
    "kian_alpha0.01": ("kian", ("--sac-init-alpha", "0.01")),
    "kian_expected_q": ("kian", ("--sac-choice-gradient", "expected")),
    "kian_detached_inner": ("kian", ("--sac-choice-gradient", "detached-inner")),
    "kian_cosine": ("kian", ("--sac-weight-logits", "cosine")),
}
FIDELITY_FETCH_HYPOTHESES = {
    "kian": "default: alpha starts at 1, raw dot products (c = 1)",
    "kian_alpha0.1": "7a. SAC's entropy weight alpha starts at 0.1, not 1",
    "kian_c4": "7b. weight logits divided by c = 4 (less softmax saturation)",
    "kian_alpha0.1_c4": "7a + 7b together",
    "kian_alpha0.01": "7a': alpha starts at 0.01 (the entropy term nearly off)",
    "kian_expected_q": "7c. the choice's gradient: sum_e w_e Q(s, a_e) over the "
                       "candidates, not the straight-through estimate",
    "kian_naive": "eq. 9 (the exact mixture density) instead of eq. 8",
    "kian_detached_inner": "7d. the inner action a constant in the choice's Q, the "
                           "inner policy trained by its own SAC loss",
    "kian_cosine": "7e. bounded weight logits: cosines, as in the discrete KIAN (c = 1)",
}

# --- the CPU budget of SAC + HER (Fetch) ---------------------------------------------
#: what --preset cpu is measured by: FetchPush success within 300K env steps, one core
FETCH_CPU_FRAMES = 300_000
#: each lever of --preset cpu taken away (or changed) alone, against the preset itself
FETCH_CPU_VARIANTS = {
    "sac_no_norm": ("sac", ("--no-sac-normalize",)),
    "sac_ratio0.2": ("sac", ("--sac-gradient-steps", "1")),
    "sac_ratio1": ("sac", ("--sac-gradient-steps", "1", "--sac-train-every", "1")),
    "sac_2envs": ("sac", ("--sac-n-envs", "2")),
    "sac_random_eps0.3": ("sac", ("--sac-random-eps", "0.3")),
}
FETCH_CPU_LEVERS = {
    "sac": "--preset cpu: 3x256 nets, batch 256, input normalisation, 0.4 updates "
           "per env step",
    "sac_no_norm": "the same without input normalisation",
    "sac_ratio0.2": "0.2 updates per env step (1 per 5)",
    "sac_ratio1": "1 update per env step (the tutorial preset's ratio)",
    "sac_2envs": "2 envs stepped together (the same 0.4 updates per env step)",
    "sac_random_eps0.3": "a uniform random action in 30% of training steps (the HER "
                         "work's random_eps)",
}


# --- incremental learning within one run (Def. 3.5 (1)) -------------------------------
#: DoorKey-8x8 frames of the two schedule cells: where KIAN with the full set learns the
#: task in most seeds (fig3: 0.8 mean return at 425K-1M frames, A2T and KoGuN by 420K)
INCREMENTAL_FRAMES = 1_000_000
#: the frame count at which each schedule changes the set: before any method of fig3
#: reaches 0.8 on DoorKey-8x8 (the earliest, A2T, at 241K)
INCREMENTAL_CHANGE = 200_000
#: the wrong rule of cell (b): a fixed random rule, one confident action per view
INCREMENTAL_WRONG = "random_rule_0"
INCREMENTAL_SCHEDULES = {
    # (a) the goal rule arrives late
    "DoorKey-8x8-goal-late":
        f"0:open_the_door,pick_up_the_key;{INCREMENTAL_CHANGE}:+go_to_the_goal",
    # (b) a wrong rule is present at first, then removed
    "DoorKey-8x8-wrong-first":
        f"0:go_to_the_goal,open_the_door,pick_up_the_key,{INCREMENTAL_WRONG};"
        f"{INCREMENTAL_CHANGE}:-{INCREMENTAL_WRONG}",
}
INCREMENTAL_METHODS = ("kian", "a2t", "kogun")


def _incremental_tasks() -> tuple[Task, ...]:
    # (c) the full set from the start and (d) no knowledge are fig3's DoorKey-8x8 runs
    # (the same training: their first 1M frames are what these cells are compared with)
    tasks = [replace(_intra_task("DoorKey-8x8"),
                     methods=(*INCREMENTAL_METHODS, "ppo"))]
    for label, schedule in INCREMENTAL_SCHEDULES.items():
        tasks.append(Task(label, mg("DoorKey-8x8"), INCREMENTAL_FRAMES,
                          ("--knowledge-schedule", schedule)))
    return tuple(tasks)


SMOKE_TRAIN_ARGS = ("--n-envs", "4", "--n-steps", "64")

EXPERIMENTS: dict[str, Experiment] = {}


def _add(exp: Experiment) -> None:
    EXPERIMENTS[exp.name] = exp


_add(Experiment(
    "fig3", "Sample efficiency (Fig. 3): intra-task curves, 8 MiniGrid + 3 Fetch tasks",
    tuple(_intra_task(t) for t in (*MINIGRID_FRAMES, *FETCH_FRAMES)), MINIGRID_METHODS))
_add(Experiment(
    "fig5", "Entropy imbalance (Fig. 5): kian (eq. 5 / 8) vs kian_naive (eq. 3 / 9)",
    tuple(replace(_intra_task(t), methods=None)
          for t in (*MINIGRID_FRAMES, *FETCH_FRAMES)),
    ("kian", "kian_naive")))
_add(Experiment("table1", "Zero-shot simple-to-complex (Table 1), the fig3 agents",
                _table_tasks(TABLE1), TABLE_MINIGRID_METHODS))
_add(Experiment("table2", "Zero-shot complex-to-simple (Table 2), the fig3 agents",
                _table_tasks(TABLE2), TABLE_MINIGRID_METHODS))
_add(Experiment("fig4", "Compositional and incremental learning (Fig. 4, App. C)",
                _fig4_tasks(), ("ppo", "kogun", "a2t", "kian"),
                notes=tuple(f"{s.name}: {s.note}" for s in FIG4_SETUPS if s.note)))
_add(Experiment("appF", "Irrelevant policies (App. F): Unlock with 2, 2+2, 2+4 programs "
                "(other tasks' programs, or random rules)",
                _appf_tasks(), ("ppo", "kian")))
_add(Experiment(
    "fidelity", "Why our KIAN trails the paper's: one option per hypothesis, 10 seeds",
    _fidelity_tasks(),
    (*FIDELITY_BASE, *FIDELITY_VARIANTS, *FIDELITY_BASELINE_VARIANTS),
    # the setting baselines are cells of the tasks but not the study's methods (rows)
    variants={**FIDELITY_VARIANTS, **FIDELITY_BASELINE_VARIANTS,
              **FIDELITY_SETTING_BASELINES},
    notes=("Plain ppo, kian and kian_naive are the fig3 runs (shared); each variant "
           "lives in fidelity/<task>/<variant>/.",)))
_add(Experiment(
    "fidelity_fetch", "Continuous KIAN's weight collapse on FetchPush (hypothesis 7)",
    (Task("FetchPush", FETCH_IDS["Push"], 3_000, ("--preset", "tutorial")),),
    ("kian", "kian_naive", *FIDELITY_FETCH_VARIANTS), seeds=(0, 1, 2, 3, 4),
    variants=FIDELITY_FETCH_VARIANTS))
_add(Experiment(
    "fetch_cpu", "A CPU budget for SAC + HER (issue 30): FetchPush in 300K env steps "
    "on one core, --preset cpu and each of its levers alone",
    (Task("FetchPush", FETCH_IDS["Push"], FETCH_CPU_FRAMES, ("--preset", "cpu"),
          (Eval("FetchPush", FETCH_IDS["Push"], episodes=100, greedy=True),)),),
    ("sac", *FETCH_CPU_VARIANTS), seeds=(0, 1, 2), variants=FETCH_CPU_VARIANTS,
    notes=("A lever's cell differs from --preset cpu in that lever only; its seeds "
           "are run as the measured cost allows.",)))
_add(Experiment(
    "fetch_reach", "Continuous KIAN on the easiest Fetch task (issue 30): FetchReach at "
    "10K env steps, 10 seeds, KIAN beside SAC, the tutorial preset",
    (Task("FetchReach", FETCH_IDS["Reach"], 10_000, ("--preset", "tutorial"),
          (Eval("FetchReach", FETCH_IDS["Reach"], episodes=100, greedy=True),)),),
    ("kian", "sac"),
    notes=("Success: 100 greedy episodes after training. An earlier measurement "
           "(before the Fetch networks multiplied through numpy's BLAS) had KIAN at "
           "0.6 on seed 5 where SAC reached 1.0.",)))
#: seeds that no other experiment uses: the transfer question is asked of new agents
TRANSFER_SEEDS = tuple(range(10, 20))
_add(Experiment(
    "transfer_seeds", "Seeds that fail (issue 29): Empty-Random-5x5 agents kept with "
    "their weights, on seeds no other run uses, zero-shot on Empty-16x16",
    (Task("Empty-Random-5x5", mg("Empty-Random-5x5"), MINIGRID_FRAMES["Empty-Random-5x5"],
          evals=(Eval("Empty-16x16", mg("Empty-16x16")),)),),
    ("kian", "kian_gain4_norm_adv"), seeds=TRANSFER_SEEDS,
    variants={"kian_gain4_norm_adv": FIDELITY_VARIANTS["kian_gain4_norm_adv"]},
    notes=("The default KIAN and the fidelity study's best variant; their weights are "
           "kept (kgrl_min.lab.weights) so that what they do can be probed.",)))
_add(Experiment(
    "incremental", "Incremental learning within one run (Def. 3.5 (1)): DoorKey-8x8 "
    "with the goal rule arriving late, with a wrong rule removed, with the full set, "
    "without knowledge",
    _incremental_tasks(), INCREMENTAL_METHODS, seeds=tuple(range(5)),
    notes=("The full-set and no-knowledge cells are fig3's DoorKey-8x8 runs (3M "
           "frames), compared over their first 1M frames; A2T and KoGuN rebuild their "
           "set-dependent networks at a change (App. C), KIAN adds or drops one key.",)))
_add(Experiment(
    "multiroom_v0", "MultiRoom-N4-S5 on minigrid's legacy v0 id: 6 rooms and 120 steps, "
    "not the paper's 4 rooms and 80 (kept as the record of the mix-up)",
    _multiroom_v0_tasks(), MINIGRID_METHODS, seeds=tuple(range(5)),
    notes=("These runs were made by fig3 and fig4 (their provenance says so) before "
           "mg() mapped MultiRoom-N4-S5 to v1; they moved here unchanged.",)))
_add(Experiment(
    "smoke", "A tiny grid for tests: seconds per run",
    (Task("Empty-Random-5x5", mg("Empty-Random-5x5"), 512, SMOKE_TRAIN_ARGS,
          (Eval("Empty-Random-6x6", mg("Empty-Random-6x6"), episodes=4),)),),
    ("ppo", "kian"), seeds=(0,)))


def get(name: str) -> Experiment:
    if name not in EXPERIMENTS:
        raise KeyError(f"unknown experiment {name!r}; "
                       f"choose from {', '.join(EXPERIMENTS)}")
    return EXPERIMENTS[name]


def cells(exp: Experiment, seeds=None, methods=None, tasks=None) -> list[Cell]:
    """The (task, method, seed) cells of ``exp``, optionally restricted.

    A restriction that matches nothing in the experiment is an error naming it."""
    labels = [t.label for t in exp.tasks]
    for t in tasks or ():
        if t not in labels:
            raise ValueError(f"task {t!r} is not in {exp.name}; "
                             f"choose from {', '.join(labels)}")
    all_methods = {m for t in exp.tasks for m in (t.methods or exp.methods)}
    for m in methods or ():
        if m not in all_methods:
            raise ValueError(f"method {m!r} is not in {exp.name}; "
                             f"choose from {', '.join(sorted(all_methods))}")
    out = []
    for t in exp.tasks:
        if tasks and t.label not in tasks:
            continue
        for m in t.methods or exp.methods:
            if methods and m not in methods:
                continue
            home = t.home or exp.home or exp.name
            cli, extra = exp.variants.get(m, (None, ()))
            if cli is not None:
                home = exp.name
            for s in seeds if seeds is not None else exp.seeds:
                out.append(Cell(exp.name, home, t.label, t.env, m, s, t.frames,
                                t.train_args + tuple(extra), t.evals, t.blocked, cli))
    return out
