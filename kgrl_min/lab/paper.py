"""What the paper says, as data: its tables' rows and numbers (Tables 1-2, with the
stds of Tables 3-5), its tasks and their budgets (App. B), and the statements of
Figs. 3-5 and App. F, which print no numbers.

Written once, here: the method lists of the lab are the paper's rows
(:data:`PAPER_ROWS`), in its order; each is an actor of :mod:`kgrl_min.actors`
(tests/test_sweep.py checks it). The experiments built on these are
:mod:`kgrl_min.lab.experiments`.
"""
from __future__ import annotations

#: the paper's row names (Tables 1-2) -> our method per action space
PAPER_ROWS = {
    "RL": ("ppo", "sac"),
    "RL+BC": ("ppo_bc", "sac_bc"),
    "KoGuN": ("kogun", "kogun"),
    "A2T": ("a2t", "a2t"),
    "KIAN": ("kian", "kian"),
}
#: our method -> the paper's row name (both families)
PAPER_NAME = {m: row for row, ms in PAPER_ROWS.items() for m in ms}
#: the methods that the tables report, in the paper's row order (BC has no row there)
TABLE_MINIGRID_METHODS = tuple(ms[0] for ms in PAPER_ROWS.values())
TABLE_FETCH_METHODS = tuple(ms[1] for ms in PAPER_ROWS.values())
#: the paper's baselines per family: every table row but KIAN
BASELINES = {"minigrid": TABLE_MINIGRID_METHODS[:-1], "fetch": TABLE_FETCH_METHODS[:-1]}
#: Fig. 3's methods: the tables' rows and BC (the knowledge programs alone)
MINIGRID_METHODS = (*TABLE_MINIGRID_METHODS, "bc")
FETCH_METHODS = (*TABLE_FETCH_METHODS, "bc")


#: Tasks whose MiniGrid ``-v0`` id is not the paper's task. The paper ran gym-minigrid
#: 1.0.2, where MultiRoom-N4-S5 is 4 rooms of at most 5x5 and 80 steps; minigrid 3 keeps
#: the v0 id for a 6-room, 120-step grid (a registration slip it keeps for backwards
#: compatibility, Farama-Foundation/Minigrid issue #471) and names the 4-room task v1.
MINIGRID_VERSION = {"MultiRoom-N4-S5": "v1"}
#: the 6-room grid our MultiRoom runs used before this was found (experiment
#: ``multiroom_v0``)
LEGACY_MULTIROOM = "MiniGrid-MultiRoom-N4-S5-v0"


def mg(name: str) -> str:
    """The paper's task ``name`` as a minigrid 3 id."""
    return f"MiniGrid-{name}-{MINIGRID_VERSION.get(name, 'v0')}"


#: App. B: the eight MiniGrid tasks and their training frames; lr 1e-3 and batch 256 are
#: the
#: train CLI's defaults (rl-starter-files)
MINIGRID_FRAMES = {
    "Empty-Random-5x5": 75_000,
    "Unlock": 300_000,
    "DoorKey-5x5": 75_000,
    "DoorKey-8x8": 3_000_000,
    "Dynamic-Obstacles-16x16": 300_000,
    "LavaCrossingS9N2": 5_000_000,
    "MultiRoom-N4-S5": 500_000,
    "KeyCorridorS3R2": 1_000_000,
}
#: App. B: Fetch env steps; the paper's SAC settings are ``--preset paper`` (lr per task
#: there)
FETCH_FRAMES = {"Push": 1_000_000, "Slide": 1_200_000, "PickAndPlace": 1_000_000}
FETCH_IDS = {"Push": "FetchPush-v4", "Slide": "FetchSlide-v4",
             "PickAndPlace": "FetchPickAndPlace-v4", "Reach": "FetchReach-v4"}


def family(task: str) -> str:
    """``"fetch"`` or ``"minigrid"``: the action space of a task label."""
    return "fetch" if task in FETCH_FRAMES else "minigrid"


# --- Table 1 (zero-shot S2C) and Table 2 (C2S) --------------------------------------
#: (train task, test task) -> paper row -> (mean, std); the stds are those of the
#: appendix's Tables 3-5
def _row(*mean_std) -> dict:
    """Paper row name -> (mean, std), in the tables' row order."""
    return dict(zip(PAPER_ROWS, mean_std))


TABLE1 = {
    ("Empty-Random-5x5", "Empty-Random-6x6"):
        _row((0.88, 0.06), (0.87, 0.03), (0.94, 0.01), (0.92, 0.01), (0.96, 0.02)),
    ("Empty-Random-5x5", "Empty-8x8"):
        _row((0.71, 0.20), (0.60, 0.14), (0.83, 0.03), (0.78, 0.11), (0.91, 0.01)),
    ("Empty-Random-5x5", "Empty-16x16"):
        _row((0.45, 0.35), (0.24, 0.17), (0.53, 0.11), (0.51, 0.30), (0.93, 0.02)),
    ("DoorKey-5x5", "DoorKey-8x8"):
        _row((0.29, 0.16), (0.40, 0.01), (0.77, 0.09), (0.53, 0.09), (0.76, 0.01)),
    ("DoorKey-5x5", "DoorKey-16x16"):
        _row((0.08, 0.10), (0.09, 0.08), (0.35, 0.08), (0.11, 0.03), (0.42, 0.08)),
    ("Push", "Push-5x"):
        _row((0.87, 0.05), (0.89, 0.02), (0.63, 0.49), (0.03, 0.00), (0.93, 0.05)),
    ("Push", "Push-10x"):
        _row((0.52, 0.11), (0.60, 0.09), (0.43, 0.32), (0.05, 0.00), (0.70, 0.02)),
    ("Slide", "Slide-5x"):
        _row((0.45, 0.07), (0.44, 0.10), (0.55, 0.07), (0.00, 0.00), (0.42, 0.10)),
    ("Slide", "Slide-10x"):
        _row((0.17, 0.05), (0.16, 0.02), (0.18, 0.04), (0.01, 0.00), (0.15, 0.04)),
    ("PickAndPlace", "PickAndPlace-5x"):
        _row((0.34, 0.54), (0.34, 0.55), (0.32, 0.52), (0.01, 0.00), (0.92, 0.00)),
    ("PickAndPlace", "PickAndPlace-10x"):
        _row((0.27, 0.44), (0.30, 0.50), (0.24, 0.38), (0.06, 0.00), (0.72, 0.03)),
}
TABLE2 = {
    ("DoorKey-5x5", "Empty-Random-5x5"):
        _row((0.83, 0.07), (0.85, 0.05), (0.90, 0.02), (0.84, 0.04), (0.91, 0.01)),
    ("DoorKey-8x8", "Unlock"):
        _row((0.92, 0.01), (0.87, 0.03), (0.91, 0.01), (0.92, 0.01), (0.94, 0.01)),
    ("DoorKey-8x8", "DoorKey-5x5"):
        _row((0.93, 0.01), (0.93, 0.01), (0.93, 0.01), (0.93, 0.00), (0.95, 0.00)),
    ("PickAndPlace", "Reach"):
        _row((0.80, 0.45), (0.80, 0.45), (0.45, 0.37), (0.01, 0.00), (1.00, 0.00)),
    ("PickAndPlace", "Push"):
        _row((0.31, 0.19), (0.31, 0.19), (0.05, 0.02), (0.05, 0.00), (0.30, 0.04)),
    ("Push", "Reach"):
        _row((0.16, 0.10), (0.16, 0.10), (0.20, 0.07), (0.20, 0.45), (0.24, 0.06)),
    ("Slide", "Push"):
        _row((0.09, 0.04), (0.09, 0.04), (0.07, 0.02), (0.05, 0.00), (0.13, 0.02)),
}


# --- what Figs. 3-5 and App. F claim (their curves are not in the source) -----------
FIGURE_CLAIMS = {
    "fig3": "Given a knowledge set that cannot complete a task (as shown by BC), KIAN "
            "exhibits better sample efficiency across all tasks (Fig. 3).",
    "fig3/bc": "The external knowledge policies are sub-optimal for all environments.",
    "fig5": "Without eqs. 5 / 8 (the naive fusion), KIAN fails to fully capitalise on "
            "the external policies; the harm grows with task complexity (Fig. 5).",
    "fig4": "Given the same updated knowledge set, KIAN needs fewer samples to solve "
            "M2 than RL, KoGuN and A2T in all experiments (Fig. 4).",
    "incremental": "KIAN's keys are independent, so a policy can be added or removed "
                   "while the agent learns one task (Def. 3.5 (1), Sec. 4.1): claimed, "
                   "not shown in the paper",
    "appF": "More irrelevant policies lead to a marginal decline in performance, but "
            "agents still reach high rewards with small variance (App. F, Unlock).",
}
