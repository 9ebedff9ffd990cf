"""The one writer of ``REPORT.md``, its figures and the results folder's README.md
(``python -m kgrl_min.sweep report DIR``).

It reads nothing itself that another module owns: the runs through :mod:`.runs`, the
scores through :mod:`.stats`, each claim's verdict from :mod:`.paper_claims` (rules:
:mod:`.verdicts`, stated at the top of the report with their numbers), the sections of
Tables 1-2, the fidelity study and the incremental experiment from :mod:`.tables`,
:mod:`.fidelity` and :mod:`.incremental`, the compute still needed from :mod:`.cost`.
What is here: the order of the report, the rliable sections over tables and tasks, the
learning-curve sections, the MultiRoom and sparse-reward tables, the verdicts the rules
changed (:func:`verdict_changes`) and the results README (:func:`write_readme`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..files import read_json
from . import experiments as E
from . import paper as P
from . import fetch, fidelity, hard_tasks, incremental
from . import tables as T
from . import verdicts as V
from .cost import compute_left_markdown
from .figures import curves_figure, performance_profile
from .paper_claims import claims
from .grid import seed_of
from .runs import STATES, by_method, load_runs, status, training_done
from .stats import (BOOTSTRAP_REPS, LEARNED, THRESHOLDS, auc, ci_text, curve_source,
                    eval_score, final_return, frames_to, mean_ci_text, never_text,
                    rliable_summary, score_matrix, seed_text)

#: every verdict a claim can get
VERDICTS = V.VERDICTS


# --- REPORT.md ------------------------------------------------------------------------
def _table_section(root: Path, name: str, table: dict, figdir: Path) -> list[str]:
    """rliable over the cells of one table (the table itself heads the report)."""
    title = "Table 1 (zero-shot S2C)" if name == "table1" else "Table 2 (zero-shot C2S)"
    lines = [f"## {title}: rliable over its cells", "",
             "Mean return over 100 sampled episodes per run; the cells, paper beside "
             "ours, are at the top of this report.", ""]
    fams = {}
    for train, test in table:
        fams.setdefault(P.family(train), []).append((train, test))
    for fam, keys in fams.items():
        methods = P.TABLE_FETCH_METHODS if fam == "fetch" else P.TABLE_MINIGRID_METHODS
        by_method: dict = {}
        for train, test in keys:
            runs = [r for r in load_runs(root, name, task=train) if test in r["evals"]]
            for m in methods:
                for r in runs:
                    if r["method"] == m:
                        by_method.setdefault(m, {}).setdefault(f"{train}->{test}",
                                                               []).append(r)
        scores = score_matrix(by_method, lambda r, t: eval_score(r, t.split("->")[1]))
        if len(scores) >= 2:
            summ = rliable_summary(scores)
            ntask = next(iter(scores.values())).shape[1]
            seeds = next(iter(scores.values())).shape[0]
            lines += [f"rliable over the {ntask} {fam} cells with runs, {seeds} "
                      f"matched seeds (stratified bootstrap, {BOOTSTRAP_REPS} reps, "
                      "95% CIs):", "",
                      "| method | runs x cells | IQM | mean | P(KIAN > method) |",
                      "|---|---|---|---|---|"]
            lines += rliable_rows(summ, scores)
            fig = performance_profile(scores, figdir / f"{name}_{fam}_profile.png",
                                      f"{title}: performance profile")
            lines += ["", f"![performance profile]({fig.relative_to(root).as_posix()})",
                      ""]
    return lines


def _appf_groups(root: Path) -> list[tuple[str, dict]]:
    """App. F's figures, as the paper draws it: PPO and KIAN with each knowledge set on
    one plot (once with the other tasks' programs, once with random rules)."""
    out = []
    for kind, what in (("", "irrelevant programs"), ("random", "random rules")):
        by_m = {}
        for m, label in (("ppo", "Unlock"), ("kian", "Unlock"),
                         ("kian", f"Unlock-2+2{kind}"), ("kian", f"Unlock-2+4{kind}")):
            runs = load_runs(root, "appF", task=label, method=m)
            if runs:
                by_m["ppo" if m == "ppo" else f"kian, G = {label[7:] or '2'}"] = runs
        if len(by_m) > 2:  # more than the fig3 Unlock runs themselves
            out.append((f"Unlock{'-' + kind if kind else ''} ({what})", by_m))
    return out


def _curves_section(root: Path, exp_name: str, figdir: Path) -> list[str]:
    exp = E.get(exp_name)
    if exp_name == "appF":
        groups = _appf_groups(root)
    else:
        groups = [(t.label, by_method(load_runs(root, exp_name, task=t.label)))
                  for t in exp.tasks]
    lines = []
    for title, by_m in groups:
        if not by_m or (len(by_m) < 2 and exp_name != "fig3"):  # lone: fig3 has it
            continue
        runs = [r for rs in by_m.values() for r in rs]
        name = title.split(" ")[0]
        fig = curves_figure(by_m, figdir / f"{exp_name}_{name}.png",
                            f"{name} ({exp_name})")
        lines += [f"### {exp_name}: {title}", "",
                  f"![curves]({fig.relative_to(root).as_posix()})", "",
                  f"Source: {curve_source(runs)}. Bands: 95% t-interval over "
                  "seeds.", "", *curve_table(by_m)]
        scores = score_matrix({m: {title: rs} for m, rs in by_m.items()},
                              lambda r, _: auc(r))
        if "kian" in scores and len(scores) >= 2:
            summ = rliable_summary(scores)
            lines += ["", "AUC (mean running return over training), rliable IQM and "
                      "P(KIAN > method) with stratified-bootstrap 95% CIs: "
                      + "; ".join(f"{m} IQM {ci_text(s['IQM'])}"
                                  + (f", P {ci_text(summ['poi'][m])}"
                                     if m in summ["poi"] else "")
                                  for m, s in summ["methods"].items())]
        lines.append("")
    return lines


def curve_table(by_m: dict) -> list[str]:
    """Markdown rows: per method, seeds, final return, AUC and frames to each of
    ``THRESHOLDS`` (median over seeds; seeds reaching)."""
    lines = ["| method | seeds | final return | AUC | "
             + " | ".join(f"frames to {th} (median; seeds reaching)"
                          for th in THRESHOLDS) + " |",
             "|---" * (4 + len(THRESHOLDS)) + "|"]
    for m, rs in sorted(by_m.items()):
        cols = []
        for th in THRESHOLDS:
            f = [frames_to(r, th) for r in rs]
            cols.append(f"{never_text(float(np.median(f)))}; "
                        f"{sum(not math.isinf(v) for v in f)}/{len(f)}")
        lines.append(f"| {m} | {seed_text(r['seed'] for r in rs)} | "
                     f"{mean_ci_text([final_return(r) for r in rs])} | "
                     f"{np.mean([auc(r) for r in rs]):.3f} | " + " | ".join(cols) + " |")
    return lines


def _aggregate_section(root: Path, exp_name: str, figdir: Path) -> list[str]:
    """rliable over the tasks of an experiment: AUC per run, tasks every method has."""
    by_method: dict = {}
    for r in load_runs(root, exp_name):
        by_method.setdefault(r["method"], {}).setdefault(r["task"], []).append(r)
    scores = score_matrix(by_method, lambda r, _: auc(r))
    if len(scores) < 2:
        return []
    tasks = sorted(set.intersection(*(set(d) for d in by_method.values())))
    summ = rliable_summary(scores)
    fig = performance_profile(scores, figdir / f"{exp_name}_auc_profile.png",
                              f"{exp_name}: AUC profile", "AUC tau")
    lines = [f"### {exp_name}: all tasks together (rliable)", "",
             f"Score: area under the learning curve (mean running return over the "
             f"budget) on {', '.join(tasks)}; stratified bootstrap over runs within "
             f"tasks, {BOOTSTRAP_REPS} reps, 95% CIs.", "",
             "| method | runs x tasks | IQM | mean | P(KIAN > method) |",
             "|---|---|---|---|---|"]
    lines += rliable_rows(summ, scores)
    return lines + ["", f"![AUC profile]({fig.relative_to(root).as_posix()})", ""]


def _final_and_hits(runs) -> str:
    """One table cell: final return (mean [95% CI] over seeds) and how many seeds reach a
    running return of ``LEARNED``; "not run" without runs."""
    if not runs:
        return "not run"
    hits = sum(math.isfinite(frames_to(r, LEARNED)) for r in runs)
    return f"{mean_ci_text([final_return(r) for r in runs])}, {hits} reach {LEARNED}"


def multiroom_rows(root) -> list[tuple[str, list, list]]:
    """(row label, v0 runs, v1 runs) for MultiRoom-N4-S5: each method's runs on the
    legacy 6-room id (experiment ``multiroom_v0``) beside the same cells on the paper's
    4-room task (fig3, and fig4's S3 / S4 KIAN)."""
    v0, v1 = "multiroom_v0", "MultiRoom-N4-S5"
    rows = [(m, load_runs(root, v0, f"{v1}-v0", m), load_runs(root, "fig3", v1, m))
            for m in P.MINIGRID_METHODS]
    for t in E.get(v0).tasks[1:]:
        label = t.label.removesuffix("-v0")
        rows.append((f"kian, {label.split('-')[0]} (keys from M1)",
                     load_runs(root, v0, t.label, "kian"),
                     load_runs(root, "fig4", label, "kian")))
    return rows


def multiroom_table(root) -> list[str]:
    """Markdown rows of :func:`multiroom_rows`: final return (mean [95% CI] over seeds)
    and how many seeds reach a running return of ``LEARNED``; [] when nothing is
    stored."""
    rows = multiroom_rows(root)
    if not any(a or b for _, a, b in rows):
        return []
    return ["| method | v0: 6 rooms, 120 steps | v1: 4 rooms, 80 steps (the paper's) |",
            "|---|---|---|",
            *(f"| {label} | {_final_and_hits(a)} | {_final_and_hits(b)} |"
              for label, a, b in rows)]


def _multiroom_section(root: Path) -> list[str]:
    table = multiroom_table(root)
    if not table:
        return []
    return ["## MultiRoom-N4-S5: minigrid's v0 id is not the paper's task", "",
            "The paper ran gym-minigrid 1.0.2, where MultiRoom-N4-S5 is 4 rooms and 80 "
            "steps. minigrid 3 keeps the id `MiniGrid-MultiRoom-N4-S5-v0` for a 6-room, "
            "120-step grid (Farama-Foundation/Minigrid issue #471) and calls the "
            "4-room task v1. Our first MultiRoom runs used v0; they are kept, "
            "unchanged, as experiment `multiroom_v0`, and fig3/fig4 now run v1 "
            "(`kgrl_min.lab.experiments.MINIGRID_VERSION`). Final return (mean [95% CI] "
            f"over seeds) and the seeds whose running return reaches {LEARNED}:", "",
            *table, ""]


#: the two tasks whose reward is rare in the paper's budget, and the stored rows that
#: say what learns them: fig3's methods, eq. 3 (fig5's ablation, stored under fig3) and
#: the fidelity runs with the entropy bonus on pi_in (suspect 6)
SPARSE_TASKS = ("MultiRoom-N4-S5", "KeyCorridorS3R2")
SPARSE_ROWS = (*((m, "fig3", m) for m in P.MINIGRID_METHODS),
               ("kian_naive (eq. 3)", "fig5", "kian_naive"),
               ("kian, bonus on pi_in", "fidelity", "kian_inner_entropy"),
               ("kian_naive, bonus on pi_in", "fidelity", "kian_naive_inner_entropy"))


def sparse_rows(root) -> list[tuple[str, dict]]:
    """(row label, task -> runs) for :data:`SPARSE_ROWS` on :data:`SPARSE_TASKS`; rows
    with no stored run on either task are left out."""
    rows = [(label, {t: load_runs(root, exp, t, m) for t in SPARSE_TASKS})
            for label, exp, m in SPARSE_ROWS]
    return [(label, by_task) for label, by_task in rows if any(by_task.values())]


def sparse_table(root) -> list[str]:
    """Markdown rows of :func:`sparse_rows`: final return (mean [95% CI] over seeds)
    and the seeds whose running return reaches ``LEARNED``; [] when nothing is
    stored."""
    rows = sparse_rows(root)
    if not rows:
        return []
    return ["| method | " + " | ".join(SPARSE_TASKS) + " |",
            "|---" * (len(SPARSE_TASKS) + 1) + "|",
            *(f"| {label} | " + " | ".join(_final_and_hits(by[t]) for t in SPARSE_TASKS)
              + " |" for label, by in rows)]


def _sparse_section(root: Path) -> list[str]:
    table = sparse_table(root)
    if not table:
        return []
    return ["## Sparse rewards: MultiRoom-N4-S5 and KeyCorridorS3R2", "",
            "Every stored method on the two tasks whose reward is rare in the paper's "
            "budget: Fig. 3's methods, the naive fusion of eq. 3 (Fig. 5's ablation) "
            "and the fidelity runs that put PPO's entropy bonus on pi_in instead of "
            "the fused policy. Final return (mean [95% CI] over seeds) and the seeds "
            f"whose running return reaches {LEARNED}:", "", *table, ""]


def claims_table(cl: list[dict]) -> list[str]:
    """The claims of :func:`kgrl_min.lab.paper_claims.claims` as Markdown rows: id,
    claim, paper, ours, verdict (REPORT.md's table; chapter 9 shows it per
    experiment)."""
    lines = ["| id | claim | paper | ours | verdict |", "|---|---|---|---|---|"]
    for c in cl:
        ours = (c["ours"] or "").replace("|", "/")
        lines.append(f"| {c['id']} | {c['claim']} | {c['paper']} | {ours} | "
                     f"**{c['verdict']}** |")
    return lines


def shell_lines(cmd: str, width: int = 88) -> list[str]:
    """A shell command as lines of at most ``width`` columns (``&&`` starts a new line,
    long commands continue with a backslash)."""
    out = []
    for part in cmd.split(" && "):
        line = ""
        for word in part.split():
            if line and len(line) + 1 + len(word) > width - 2:
                out.append(line + " \\")
                line = "    " + word
            else:
                line = f"{line} {word}" if line else word
        out.append(line)
    return out


def reproduce_markdown(cl: list[dict]) -> list[str]:
    """The commands that reproduce ``cl`` (one bash block) and the stored runs they
    come from."""
    lines = ["Reproduce ours:", "", "```bash",
             *(ln for cmd in sorted({c["command"] for c in cl})
               for ln in shell_lines(cmd)), "```", ""]
    sources = sorted({c["source"] for c in cl if c["source"]})
    return lines + (["Stored runs: " + "; ".join(sources), ""] if sources else [])


def write_report(results_dir) -> Path:
    """Write ``results_dir/REPORT.md``, ``figures/*.png`` and ``README.md``."""
    root = Path(results_dir)
    root.mkdir(parents=True, exist_ok=True)
    _check_own(root)
    figdir = root / "figures"
    figdir.mkdir(exist_ok=True)
    for old in figdir.glob("*.png"):  # ours only: a figure of runs now gone goes too
        old.unlink()
    cl = claims(root)
    cells = T.cells(root)
    forest = T.forest(cells, figdir / "value_claims_forest.png")
    shaded = {n: T.table_figure(cells, n, path=figdir / f"{n}_cells.png")
              .relative_to(root).as_posix() for n in T.TABLES}
    lines = ["# Reproduction report", "",
             "Written by `python -m kgrl_min.sweep report results` from the runs "
             "stored here; every number below is computed from them. Paper numbers: "
             "`kgrl_min/lab/experiments.py`. Verdict rules: `kgrl_min/lab/verdicts.py`, "
             "stated here:", "", *V.rules_markdown(), "",
             "## Tables 1 and 2: paper / ours", "",
             *T.markdown(root, "table1", cells), *T.markdown(root, "table2", cells),
             "The MiniGrid blocks shaded by verdict (green reproduced, red not "
             "reproduced, yellow inconclusive, violet protocol-dependent):", "",
             *(f"![{n}]({shaded[n]})" for n in T.TABLES), "",
             "Every value claim, paper (x, with the band ± δ) beside ours (mean and "
             "95% t-interval), coloured by verdict:", "",
             f"![value claims]({forest.relative_to(root).as_posix()})", "",
             "## Coverage (`python -m kgrl_min.sweep status results`)", "",
             "| experiment | " + " | ".join(STATES) + " |",
             "|---" * (len(STATES) + 1) + "|"]
    for name, row in status(root).items():
        if name == "smoke":
            continue
        lines.append(f"| {name} | " + " | ".join(str(row["counts"][s]) for s in STATES)
                     + " |")
    n = {v: sum(c["verdict"] == v for c in cl) for v in VERDICTS}
    lines += ["", "## Claims", "",
              ", ".join(f"{n[v]} {v}" for v in VERDICTS) + ".", "",
              *claims_table(cl), ""]
    lines += _table_section(root, "table1", P.TABLE1, figdir)
    lines += _table_section(root, "table2", P.TABLE2, figdir)
    lines += fidelity.section(root, figdir)
    lines += _multiroom_section(root)
    lines += _sparse_section(root)
    lines += hard_tasks.section(root)
    lines += incremental.section(root, figdir)
    lines += fetch.section(root, figdir)
    lines += ["## Learning curves (Fig. 3 / Fig. 5 / App. F)", ""]
    for exp in ("fig3", "fig5", "appF"):
        lines += _curves_section(root, exp, figdir)
        if exp != "appF":
            lines += _aggregate_section(root, exp, figdir)
    lines += changed_section(root, cl)
    lines += ["## Reproduce", "", "Each claim's command is in `claims()` "
              "(`kgrl_min.lab.paper_claims`); the whole of it: "
              "`python -m kgrl_min.sweep run EXPERIMENT --out results` for each "
              "experiment, then `python -m kgrl_min.sweep report results`.", ""]
    path = root / "REPORT.md"
    _write_own(path, "\n".join(lines))
    write_readme(root)
    return path


#: the verdicts under the rules before kgrl_min.lab.verdicts
#: (scripts/verdict_snapshot.py)
VERDICT_HISTORY = "verdict_history.json"


def verdict_changes(root: Path, cl: list[dict] | None = None) -> list[tuple]:
    """(claim id, old verdict, new verdict) against ``VERDICT_HISTORY``; [] without
    it."""
    old = read_json(Path(root) / VERDICT_HISTORY)
    if not old:
        return []
    cl = claims(root) if cl is None else cl
    new = {c["id"]: c["verdict"] for c in cl}
    new.update({f"fidelity/{r['method']}": r["verdict"] for r in fidelity.study(root)})
    return V.changes(old["verdicts"], new)


def changed_section(root: Path, cl: list[dict]) -> list[str]:
    old = read_json(root / VERDICT_HISTORY)
    if not old:
        return []
    ch = verdict_changes(root, cl)
    return ["## Verdicts changed by these rules", "",
            f"Against {old['source']} (`{VERDICT_HISTORY}`, written by "
            f"`{old['command']}`): {len(ch)} verdicts changed (claims, and the "
            "fidelity study's rows as `fidelity/<method>`).", "",
            "| claim | old | new |", "|---|---|---|",
            *(f"| {cid} | {a} | {b} |" for cid, a, b in ch), ""]


#: measurements stored beside the runs (not sweep runs): file -> what it holds
LOOSE_FILES = {
    VERDICT_HISTORY: "each claim's verdict under the rules before `kgrl_min.lab.verdicts` "
                     "(`scripts/verdict_snapshot.py`), for REPORT.md's list of changed "
                     "verdicts",
    "verify_sample.json": "`python -m kgrl_min.sweep verify` on a sample of stored "
                          "runs: each rerun at HEAD against the stored one",
    "fetch_goal_ranges.json": "the share of Fetch goals on the table at 1x, 5x, 10x "
                              "`target_range` (`scripts/fetch_goal_ranges.py`; why "
                              "Table 1's Fetch goal-range cells are blocked)",
}


def _loose_files(root: Path) -> list[str]:
    found = [f"* `{name}`: {what}." for name, what in LOOSE_FILES.items()
             if (root / name).is_file()]
    return ["Other measurements (each file names its commit and command):", "",
            *found, ""] if found else []


def write_readme(results_dir) -> Path:
    """``results_dir/README.md``: what is stored, how it was made, what is missing."""
    root = Path(results_dir)
    rows, commands, machines = [], set(), set()
    for home in sorted(p for p in root.iterdir() if p.is_dir() and p.name != "figures"):
        for d in sorted(home.glob("*/*")):
            if not d.is_dir():
                continue
            done = [seed_of(s) for s in d.glob("seed_*")
                    if seed_of(s) is not None and training_done(s)]
            evals = sorted({p.stem[5:] for p in d.glob("seed_*/eval_*.json")})
            for s in d.glob("seed_*/provenance.json"):
                prov = read_json(s) or {}
                if prov.get("sweep_command"):
                    commands.add(prov["sweep_command"])
                m = prov.get("machine") or {}
                if m:
                    machines.add(f"{m.get('host')} ({m.get('cpus')} cpus, "
                                 f"{m.get('platform')})")
            rows.append(f"| {d.relative_to(root).as_posix()} | "
                        f"{seed_text(done) or '-'} | {', '.join(evals) or '-'} |")
    lines = [
        "# Stored sweep results", "",
        "Written by `python -m kgrl_min.sweep report results` (with `REPORT.md`). Runs "
        "are made by `python -m kgrl_min.sweep run EXPERIMENT --out results`; the "
        "layout, provenance and resume rules are in the README's sweep section and in "
        "`kgrl_min/lab/sweep.py`. Model weights are committed only for the agents that a "
        "stored evaluation or a later experiment reads (`kgrl_min.lab.weights`, "
        "`.gitignore`).", "",
        "Each run folder `<home>/<task>/<method>/seed_<s>/` holds `config.json`, "
        "`metrics.csv.gz` (the trainer's `metrics.csv`, one row per PPO update or SAC "
        "logging interval, gzipped: `zcat` shows it), `eval_<test>.json` (zero-shot "
        "evaluations), `provenance.json` (commit, commands, versions, machine, wall "
        "times, frames/s) and `status.json`.", "",
        "## What is here (finished trainings; seeds and evaluations)", "",
        "| run folder | seeds trained | evaluations |", "|---|---|---|", *rows, "",
        *_loose_files(root),
        "## Made by", "", *(f"* `{c}`" for c in sorted(commands)), "",
        "On: " + ("; ".join(sorted(machines)) or "-"), "",
        "## Missing (cells of each experiment at its default seeds)", "",
        "| experiment | done | missing | interrupted | failed | blocked |",
        "|---|---|---|---|---|---|"]
    for name, row in status(root).items():
        if name == "smoke":
            continue
        c = row["counts"]
        lines.append(f"| {name} | {c['done']} | {c['missing']} | {c['interrupted']} | "
                     f"{c['failed']} | {c['blocked']} |")
    lines += ["", "Blocked cells cannot run as the paper describes them yet; each "
              "block says why (`kgrl_min/lab/experiments.py`: `FIG4_BLOCK`, a missing "
              "option; `GOAL_RANGE_BLOCK` and `REACH_BLOCK`, what the paper leaves "
              "undefined).", ""]
    lines += ["## Compute still needed (default seeds, this machine's measured rates)",
              "", *compute_left_markdown(root)]
    path = root / "README.md"
    _write_own(path, "\n".join(lines))
    return path


OWN_HEADS = {"REPORT.md": "# Reproduction report",
             "README.md": "# Stored sweep results"}


def _check_own(root: Path) -> None:
    """Refuse to replace a REPORT.md or README.md this module did not write (a report
    aimed at the repository root must not overwrite the project's README)."""
    for name, head in OWN_HEADS.items():
        path = root / name
        if path.exists() and path.read_text().split("\n", 1)[0] != head:
            raise SystemExit(f"error: {path} exists and was not written by "
                             "kgrl_min.report; report into a results folder")


def _write_own(path: Path, text: str) -> None:
    _check_own(path.parent)
    path.write_text(text)


def rliable_rows(summ: dict, scores: dict) -> list[str]:
    """One markdown row per method of an rliable summary: runs x cells, IQM, mean and
    P(KIAN > method), each with its 95% CI."""
    rows = []
    for m, st in summ["methods"].items():
        poi = ci_text(summ["poi"][m]) if m in summ["poi"] else ""
        shape = "x".join(map(str, scores[m].shape))
        rows.append(f"| {m} | {shape} | {ci_text(st['IQM'])} | {ci_text(st['mean'])} "
                    f"| {poi} |")
    return rows
