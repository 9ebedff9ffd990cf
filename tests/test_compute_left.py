"""kgrl_min.lab.cost.compute_left on hand-made run folders: the rate comes from runs on
the same env, method and preset, a run shared by experiments is counted once, partial
progress and finished trainings need fewer frames."""

from __future__ import annotations

import json

from kgrl_min.lab import cost
from kgrl_min.lab import experiments as E
from kgrl_min.lab import report as R

RATE = 2048.0  # frames/s of the one stored MiniGrid run


def finished(root, rel, env, fps, train_args=()):
    """A finished training (no evaluations) with the provenance a sweep writes; the
    method is the folder's (``home/task/method/seed_N``)."""
    d = root / rel
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"interrupted": False}))
    (d / "metrics.csv").write_text("update,frames,return_mean\n1,2048,0.5\n")
    prov = {"cell": {"env": env, "method": d.parent.name,
                     "train_args": list(train_args)},
            "train": {"frames_per_s": fps}}
    (d / "provenance.json").write_text(json.dumps(prov))


def minigrid(cell):
    return cell.env.startswith("MiniGrid-")


def first_cells(name, first=1):
    exp = E.get(name)
    return [c for c in E.cells(exp, seeds=tuple(exp.seeds)[:first]) if not c.blocked]


def test_rates_follow_env_and_preset(tmp_path):
    finished(tmp_path, "fig3/DoorKey-5x5/ppo/seed_0", "MiniGrid-DoorKey-5x5-v0", RATE)
    # a Fetch run at the tutorial preset must not price the paper preset's runs
    finished(tmp_path, "fidelity_fetch/FetchPush/kian/seed_0", "FetchPush-v4", 37.0,
             ("--preset", "tutorial"))
    assert cost.measured_fps(tmp_path) == {("MiniGrid-DoorKey-5x5-v0", "ppo", None): RATE,
                                        ("FetchPush-v4", "kian", "tutorial"): 37.0}
    left = cost.compute_left(tmp_path, first=1)
    cells = first_cells("fig5")
    mg = [c for c in cells if minigrid(c)]
    # no fig5 cell is done: every MiniGrid one at the one rate there is (the fallback)
    assert left["fig5"]["runs"] == len(cells)
    assert left["fig5"]["frames"] == sum(c.frames for c in cells)
    assert abs(left["fig5"]["hours"] - sum(c.frames for c in mg) / RATE / 3600) < 1e-9
    assert left["fig5"]["unmeasured"] == len(cells) - len(mg) > 0


def test_shared_runs_count_once_and_progress_counts(tmp_path):
    empty = cost.compute_left(tmp_path, first=1)
    fig3, fig5 = first_cells("fig3"), first_cells("fig5")
    # fig5's kian cells are fig3's runs: the total counts each folder once
    distinct = {c.rel_dir: c for n in E.EXPERIMENTS if n != "smoke"
                for c in first_cells(n)}
    assert empty["all"]["runs"] == len(distinct)
    assert empty["all"]["frames"] == sum(c.frames for c in distinct.values())
    assert empty["all"]["runs"] < sum(v["runs"] for k, v in empty.items() if k != "all")
    assert {c.rel_dir for c in fig5} & {c.rel_dir for c in fig3}
    # a run killed after 100K frames needs the rest; a finished training needs none
    naive = next(c for c in fig5 if c.method == "kian_naive" and c.task == "Unlock")
    part = tmp_path / naive.rel_dir / "_train"
    part.mkdir(parents=True)
    (part / "metrics.csv").write_text("update,frames,return_mean\n1,100000,0.1\n")
    cell = next(c for c in first_cells("table1") if c.task == "DoorKey-5x5")
    finished(tmp_path, cell.rel_dir, cell.env, RATE)  # trained, evaluations missing
    left = cost.compute_left(tmp_path, first=1)
    assert left["fig5"]["frames"] == empty["fig5"]["frames"] - 100000
    assert left["fig5"]["runs"] == empty["fig5"]["runs"]
    assert left["table1"]["runs"] == empty["table1"]["runs"] - 1
    assert left["table1"]["frames"] == empty["table1"]["frames"] - cell.frames


def test_readme_shows_the_table(tmp_path):
    finished(tmp_path, "fig3/DoorKey-5x5/ppo/seed_0", "MiniGrid-DoorKey-5x5-v0", RATE)
    text = R.write_readme(tmp_path).read_text()
    assert "## Compute still needed" in text
    assert "| all (each run once) |" in text and "runs unmeasured" in text


def test_a_fast_method_does_not_price_the_slow_ones(tmp_path):
    # BC is the only method run on DoorKey-8x8 and is 10x faster than PPO: the PPO-based
    # cells there take their own method's rate from another env, not BC's
    finished(tmp_path, "fig3/DoorKey-5x5/ppo/seed_0", "MiniGrid-DoorKey-5x5-v0", RATE)
    finished(tmp_path, "fig3/DoorKey-5x5/kian/seed_0", "MiniGrid-DoorKey-5x5-v0",
             RATE / 2)
    finished(tmp_path, "fig3/DoorKey-8x8/bc/seed_0", "MiniGrid-DoorKey-8x8-v0",
             10 * RATE)
    fps = cost.measured_fps(tmp_path)
    assert cost.rate(fps, "MiniGrid-DoorKey-8x8-v0", "bc", None) == 10 * RATE
    assert cost.rate(fps, "MiniGrid-DoorKey-8x8-v0", "ppo", None) == RATE
    assert cost.rate(fps, "MiniGrid-DoorKey-8x8-v0", "kian", None) == RATE / 2
    # a method not run on MiniGrid at all: the median of every MiniGrid rate
    assert cost.rate(fps, "MiniGrid-DoorKey-8x8-v0", "a2t", None) == RATE
    # Fetch: the env and preset's runs of any method, never a MiniGrid rate
    assert cost.rate(fps, "FetchPush-v4", "kian", "paper") is None
    left = cost.compute_left(tmp_path, first=1)
    done = "fig3/DoorKey-5x5/kian/seed_0"  # fig5 asks no evaluation of it: done
    mg = [c for c in first_cells("fig5") if minigrid(c) and c.rel_dir != done]
    assert {"kian", "kian_naive"} == {c.method for c in mg}
    # fig5 on MiniGrid: kian at its own rate, kian_naive (never run) at the median
    want = sum(c.frames / (RATE / 2 if c.method == "kian" else RATE) for c in mg)
    assert abs(left["fig5"]["hours"] - want / 3600) < 1e-9


def test_a_variant_never_run_takes_its_base_methods_rate(tmp_path):
    # kian runs at a quarter to half of PPO's speed; a fidelity variant of kian (trainer
    # --method kian) not run anywhere costs what kian costs, not the median of all rates
    runs = {"fig3/DoorKey-5x5/ppo/seed_0": ("MiniGrid-DoorKey-5x5-v0", RATE),
            "fig3/DoorKey-5x5/a2t/seed_0": ("MiniGrid-DoorKey-5x5-v0", RATE),
            "fig3/Unlock/kian/seed_0": ("MiniGrid-Unlock-v0", RATE / 2),
            "fig3/DoorKey-5x5/kian/seed_0": ("MiniGrid-DoorKey-5x5-v0", RATE / 4)}
    for rel, (env, fps) in runs.items():
        finished(tmp_path, rel, env, fps)
    fps = cost.measured_fps(tmp_path)
    dk5, empty = "MiniGrid-DoorKey-5x5-v0", "MiniGrid-Empty-Random-5x5-v0"
    # on an env where kian ran: kian's rate there; elsewhere kian's MiniGrid median
    assert cost.rate(fps, dk5, "kian_t0.5", None, "kian") == RATE / 4
    assert cost.rate(fps, empty, "kian_t0.5", None, "kian") == 3 * RATE / 8
    assert cost.rate(fps, empty, "kian_t0.5", None) == 3 * RATE / 4  # all four's median
    # compute_left passes each cell's trainer method: fidelity's hours are its cells'
    # frames at the base-aware rates, which differ from the variant-blind ones
    exp = E.get("fidelity")
    cells = [c for c in E.cells(exp, seeds=tuple(exp.seeds)[:1])
             if not c.blocked and c.rel_dir not in runs]
    assert any(c.cli_method == "kian" and c.method != "kian" for c in cells)

    def hours(with_base):
        total = 0.0
        for c in cells:
            base = c.cli_method if with_base else None
            rate = cost.rate(fps, c.env, c.method, cost.preset(c.train_args), base)
            total += c.frames / rate if rate else 0.0
        return total / 3600

    left = cost.compute_left(tmp_path, first=1)["fidelity"]["hours"]
    assert abs(left - hours(True)) < 1e-9
    assert abs(hours(True) - hours(False)) > 0.01 * hours(True)
