"""Mutation test of kgrl_min: plant one planned bug at a time and see whether the tests
notice.

    .venv/bin/python scripts/mutation_test.py                 # every mutant, 2 workers
    .venv/bin/python scripts/mutation_test.py --sample        # the CI sample only
    .venv/bin/python scripts/mutation_test.py --only ppo-clip-hardcoded,sac-twin-max
    .venv/bin/python scripts/mutation_test.py --markdown build/m.md --json build/m.json

The mutants are a planned list (``tests/mutants/*.toml``): small, realistic bugs, each
an exact text edit of one library file (``find`` -> ``replace``, or several
``[[mutant.edit]]`` pairs). The working tree is never touched: for each mutant the
library, the tests and what the test configuration imports are copied into a fresh
temporary folder, the edit is applied there, the module's tests run there
(``PYTHONPATH`` = the copy, first failure stops), and the folder is deleted. A failing
(or timed-out) test run kills the mutant; a passing one lets it survive.

Speed: importing torch and the env libraries is most of a small test run, so by default
each worker is a fork server (``--zygote``, internal) that imports them once (never
``kgrl_min``) and forks a fresh child per mutant; the child puts the copy first on
``sys.path`` and runs pytest in-process. ``--no-fork`` starts a plain ``python -m
pytest`` per mutant instead.

A mutant whose ``find`` text no longer occurs exactly once is *stale* (the library
changed under it): it is reported and fails the run, so the list is kept in step with
the code. ``equivalent = "why"`` marks a mutant that cannot change behaviour; it is
still run, and the score is killed / (mutants - equivalent ones).
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MUTANT_DIR = ROOT / "tests" / "mutants"
#: what a test run needs: the library, the tests, and the root conftest (it loads
#: build_book)
COPY = ["kgrl_min", "tests", "scripts/build_book.py", "conftest.py", "pytest.ini"]
IGNORE = shutil.ignore_patterns("__pycache__", ".hypothesis", "*.pyc", "mutants")
#: the tests each library file answers to: (the specific, fast ones; the rest), run in
#: order
TESTS = {
    "kgrl_min/ppo.py": (["test_ppo_update.py", "test_episode_log.py"], ["test_ppo.py"]),
    "kgrl_min/sac.py": (["test_sac_update.py"], ["test_fetch.py"]),
    "kgrl_min/checkpoint.py": (
        ["test_checkpoint_write.py"],
        ["test_checkpoint_cli.py"],
    ),
    "kgrl_min/actors/": (["test_actor_math.py"], ["test_actors.py", "test_fetch.py"]),
    "kgrl_min/knowledge/": (
        ["test_actor_math.py", "test_knowledge.py"],
        ["test_fetch.py"],
    ),
}


@dataclass
class Mutant:
    id: str
    file: str
    edits: list  # [(find, replace), ...]
    why: str
    issue: bool = False  # one of the bugs listed in issue 15
    sample: bool = False  # run by the CI sample
    equivalent: str = ""  # why it cannot change behaviour (empty: it can)
    tests: list = field(default_factory=list)
    full_text: str = ""  # generated mutants (--auto) carry the whole mutated file


@dataclass
class Result:
    id: str
    status: str  # killed, survived, timeout, stale
    seconds: float
    killed_by: str = ""
    detail: str = ""


def load_mutants(folder: Path = MUTANT_DIR) -> list[Mutant]:
    out, seen = [], set()
    for path in sorted(folder.glob("*.toml")):
        for m in tomllib.loads(path.read_text())["mutant"]:
            edits = [(e["find"], e["replace"]) for e in m.pop("edit", [])]
            if "find" in m:
                edits.insert(0, (m.pop("find"), m.pop("replace")))
            if not edits:
                raise SystemExit(f"{path.name}: mutant {m.get('id')!r} has no edit")
            mutant = Mutant(edits=edits, **m)
            if mutant.id in seen:
                raise SystemExit(f"{path.name}: mutant id {mutant.id!r} is used twice")
            seen.add(mutant.id)
            out.append(mutant)
    return out


def tests_for(m: Mutant, quick: bool = False) -> list[str]:
    if m.tests:
        return m.tests
    for prefix, (fast, rest) in TESTS.items():
        if m.file == prefix or (prefix.endswith("/") and m.file.startswith(prefix)):
            return fast if quick else fast + rest
    raise SystemExit(
        f"mutant {m.id!r}: no tests known for {m.file}; give it tests = [...]"
    )


def copy_tree(dest: Path) -> None:
    for rel in COPY:
        src, dst = ROOT / rel, dest / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            shutil.copytree(src, dst, ignore=IGNORE)
        else:
            shutil.copy2(src, dst)


def mutated_text(m: Mutant, text: str) -> tuple[str, str | None]:
    """``text`` with the mutant's edits; an error if a ``find`` is not there once."""
    for find, replace in m.edits:
        n = text.count(find)
        if n != 1:
            return text, f"{m.file}: {find!r} occurs {n} times (want exactly 1)"
        text = text.replace(find, replace)
    return text, None


def apply(m: Mutant, tree: Path) -> str | None:
    """Edit the copy (never the working tree); an error message if it is stale."""
    if tree.resolve().is_relative_to(ROOT):
        raise RuntimeError(f"refusing to mutate {tree}: it is inside the repository")
    path = tree / m.file
    if m.full_text:
        path.write_text(m.full_text)
        return None
    text, problem = mutated_text(m, path.read_text())
    if problem is None:
        path.write_text(text)
    return problem


def stale(mutants: list[Mutant]) -> dict[str, str]:
    """Mutants whose edits no longer apply to the library as it is (nothing is run)."""
    out = {}
    for m in mutants:
        _, problem = mutated_text(m, (ROOT / m.file).read_text())
        if problem:
            out[m.id] = problem
    return out


def test_env(tree: Path) -> dict:
    return {
        "PYTHONPATH": str(tree),
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "PYTHONDONTWRITEBYTECODE": "1",
        "PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1",
    }


def pytest_args(tests: list[str]) -> list[str]:
    return [
        "-x",
        "-q",
        "-p",
        "no:cacheprovider",
        "-rf",
        "--no-header",
        *[f"tests/{t}" for t in tests],
    ]


class Finished:
    def __init__(self, returncode: int, stdout: str):
        self.returncode, self.stdout = returncode, stdout


class PlainRunner:
    """One ``python -m pytest`` process per run."""

    def run(self, tree: Path, tests: list[str], timeout: float) -> Finished:
        proc = subprocess.run(
            [sys.executable, "-m", "pytest", *pytest_args(tests)],
            cwd=tree,
            env={**os.environ, **test_env(tree)},
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        return Finished(proc.returncode, proc.stdout + proc.stderr)

    def close(self):
        pass


class ForkRunner:
    """Talks to one fork server (``--zygote``): a JSON request line in, a reply out."""

    def __init__(self):
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--zygote"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env={**os.environ, "OMP_NUM_THREADS": "1"},
        )

    def run(self, tree: Path, tests: list[str], timeout: float) -> Finished:
        self.proc.stdin.write(
            json.dumps({"tree": str(tree), "tests": tests, "timeout": timeout}) + "\n"
        )
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError("the fork server died")
        reply = json.loads(line)
        out = (tree / ".pytest-output").read_text(errors="replace")
        if reply["timeout"]:
            raise subprocess.TimeoutExpired("pytest", timeout)
        return Finished(reply["rc"], out)

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def zygote() -> None:
    """Fork server: import the heavy libraries once, then fork one child per request."""
    import numpy  # noqa: F401
    import torch
    import gymnasium  # noqa: F401
    import minigrid  # noqa: F401
    import pytest  # noqa: F401
    import safetensors.torch  # noqa: F401
    import hypothesis  # noqa: F401

    try:
        import gymnasium_robotics  # noqa: F401
    except ImportError:
        pass
    torch.set_num_threads(1)
    assert not any(name.startswith("kgrl_min") for name in sys.modules), (
        "kgrl_min imported early"
    )
    for line in sys.stdin:
        req = json.loads(line)
        tree = Path(req["tree"])
        out = os.open(tree / ".pytest-output", os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        pid = os.fork()
        if pid == 0:  # the child: the mutated copy first on the path, pytest in-process
            try:
                os.setpgid(0, 0)
                os.dup2(out, 1)
                os.dup2(out, 2)
                os.chdir(tree)
                os.environ.update(test_env(tree))
                sys.path.insert(0, str(tree))
                rc = int(pytest.main(pytest_args(req["tests"])))
            except BaseException:  # noqa: BLE001 - any crash is a failed run
                import traceback

                traceback.print_exc()
                rc = 99
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(rc)
        os.close(out)
        deadline, timed_out = time.monotonic() + req["timeout"], False
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() > deadline:
                timed_out = True
                try:
                    os.killpg(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                os.waitpid(pid, 0)
                status = 0
                break
            time.sleep(0.02)
        rc = os.waitstatus_to_exitcode(status) if not timed_out else -9
        print(json.dumps({"rc": rc, "timeout": timed_out}), flush=True)


def first_failure(output: str) -> str:
    m = re.search(r"^(?:FAILED|ERROR) (\S+)", output, re.M)
    return m.group(1) if m else ""


def run_mutant(m: Mutant, runners: queue.Queue, timeout: float) -> Result:
    start = time.perf_counter()
    tree = Path(tempfile.mkdtemp(prefix=f"kgrl-mutant-{m.id}-"))
    runner = runners.get()
    try:
        copy_tree(tree)
        problem = apply(m, tree)
        if problem:
            return Result(m.id, "stale", 0.0, detail=problem)
        try:
            proc = runner.run(tree, tests_for(m), timeout)
        except subprocess.TimeoutExpired:
            return Result(
                m.id,
                "timeout",
                time.perf_counter() - start,
                detail=f"over {timeout:.0f} s",
            )
        took = time.perf_counter() - start
        if proc.returncode == 0:
            return Result(m.id, "survived", took)
        if (
            proc.returncode != 1
        ):  # 2-5: interrupted, internal error, usage, no tests; 99: crash
            tail = proc.stdout.strip().splitlines()[-3:]
            return Result(
                m.id, "killed", took, "(collection or import)", " / ".join(tail)
            )
        return Result(m.id, "killed", took, first_failure(proc.stdout))
    finally:
        runners.put(runner)
        shutil.rmtree(tree, ignore_errors=True)


def baseline(mutants: list[Mutant], runner, timeout: float) -> None:
    """The unmutated copy must pass the tests the mutants use (else nothing counts)."""
    tests = sorted({t for m in mutants for t in tests_for(m)})
    tree = Path(tempfile.mkdtemp(prefix="kgrl-mutant-baseline-"))
    try:
        copy_tree(tree)
        proc = runner.run(tree, tests, timeout)
    finally:
        shutil.rmtree(tree, ignore_errors=True)
    if proc.returncode != 0:
        sys.exit(
            "baseline: the unmutated copy fails its tests:\n" + proc.stdout[-3000:]
        )


def summarise(mutants: list[Mutant], results: list[Result]) -> dict:
    by_id = {m.id: m for m in mutants}
    counted = [r for r in results if r.status != "stale" and not by_id[r.id].equivalent]
    killed = [r for r in counted if r.status in ("killed", "timeout")]
    return {
        "mutants": len(results),
        "equivalent": sum(1 for r in results if by_id[r.id].equivalent),
        "stale": sum(1 for r in results if r.status == "stale"),
        "killed": len(killed),
        "counted": len(counted),
        "score": len(killed) / len(counted) if counted else float("nan"),
        "survivors": [r.id for r in counted if r.status == "survived"],
        "issue_survivors": [
            r.id for r in counted if r.status == "survived" and by_id[r.id].issue
        ],
        "equivalent_killed": [
            r.id for r in results if by_id[r.id].equivalent and r.status == "killed"
        ],
    }


def markdown(
    mutants: list[Mutant], results: list[Result], summary: dict, command: str
) -> str:
    """Score; the issue's bugs and what caught each; what was not killed; every row."""
    by_id = {m.id: m for m in mutants}

    def row(r: Result) -> str:
        m = by_id[r.id]
        status = "equivalent" if m.equivalent and r.status == "survived" else r.status
        note = m.equivalent if m.equivalent else r.killed_by.replace("tests/", "")
        module = m.file.removeprefix("kgrl_min/")
        return f"| `{m.id}` | {module} | {m.why} | {status} | {note} |"

    head = ["| mutant | module | bug | result | caught by |", "|---|---|---|---|---|"]
    lines = [
        f"Score: **{summary['killed']} / {summary['counted']} killed "
        f"({100 * summary['score']:.1f} %)**; {summary['equivalent']} equivalent "
        f"mutants not counted, {summary['stale']} stale; "
        f"{summary.get('wall_seconds', '?')} s. Command: `{command}`.",
        "",
        "The bugs issue 15 lists:",
        "",
        *head,
        *[row(r) for r in results if by_id[r.id].issue],
        "",
        "Not killed:",
        "",
        *head,
        *[row(r) for r in results if r.status == "survived"],
        "",
        "Every mutant:",
        "",
        *head,
        *[row(r) for r in results],
    ]
    return "\n".join(lines) + "\n"


def run_all(mutants, runners, jobs, timeout) -> list[Result]:
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(run_mutant, m, runners, timeout) for m in mutants]
        results = []
        for m, fut in zip(mutants, futures):
            r = fut.result()
            results.append(r)
            flag = " (equivalent)" if m.equivalent else ""
            what = r.killed_by or r.detail
            print(f"{r.status:9s} {r.seconds:6.1f}s {m.id}{flag} {what}", flush=True)
    return results


#: library files the generated (--auto) mutants are drawn from
AUTO_FILES = [
    "kgrl_min/ppo.py",
    "kgrl_min/sac.py",
    "kgrl_min/checkpoint.py",
    "kgrl_min/actors/kian.py",
    "kgrl_min/actors/continuous.py",
    "kgrl_min/knowledge/base.py",
    "kgrl_min/knowledge/fetch.py",
]
#: the training loops and CLI glue: run by the CLI tests, not checked value by value
AUTO_SKIP_FUNCTIONS = {
    "train",
    "train_cli",
    "evaluate_cli",
    "add_sac_arguments",
    "_int_tuple",
    "frames_to_threshold",
    "first_frames_at",
}
_SWAP_CMP = {
    "Lt": "LtE",
    "LtE": "Lt",
    "Gt": "GtE",
    "GtE": "Gt",
    "Eq": "NotEq",
    "NotEq": "Eq",
    "In": "NotIn",
    "NotIn": "In",
    "Is": "IsNot",
    "IsNot": "Is",
}
_SWAP_BIN = {"Add": "Sub", "Sub": "Add", "Mult": "Div", "Div": "Mult"}
_SWAP_NAME = {
    "min": "max",
    "max": "min",
    "minimum": "maximum",
    "maximum": "minimum",
    "clamp_min": "clamp_max",
    "clamp_max": "clamp_min",
    "amin": "amax",
    "amax": "amin",
    "argmin": "argmax",
    "argmax": "argmin",
}


def auto_mutants(n: int, seed: int) -> list[Mutant]:
    """``n`` operator flips drawn at random from :data:`AUTO_FILES`, an unplanned check
    of the planned list: comparisons, + - * /, unary minus, min/max-like calls. Code
    that only builds error messages (``raise``, f-strings) is left alone."""
    import ast
    import copy
    import random

    cands = []
    for rel in AUTO_FILES:
        src = (ROOT / rel).read_text()
        tree = ast.parse(src)
        skip = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.Raise, ast.JoinedStr, ast.Assert)) or (
                isinstance(node, ast.FunctionDef) and node.name in AUTO_SKIP_FUNCTIONS
            ):
                skip.update(id(x) for x in ast.walk(node))
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            kind = None
            if isinstance(node, ast.Compare) and len(node.ops) == 1:
                kind = _SWAP_CMP.get(type(node.ops[0]).__name__)
            elif isinstance(node, ast.BinOp):
                kind = _SWAP_BIN.get(type(node.op).__name__)
            elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
                # -x for a variable; a literal -1 is almost always an axis
                if not isinstance(node.operand, ast.Constant):
                    kind = "drop-minus"
            elif isinstance(node, ast.Call):
                f = node.func
                name = (
                    f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
                )
                kind = _SWAP_NAME.get(name)
            if kind:
                cands.append((rel, src, tree, node, kind))
    random.Random(seed).shuffle(cands)
    out = []
    for rel, src, tree, node, kind in cands[:n]:
        new = copy.deepcopy(node)
        if isinstance(node, ast.Compare):
            new.ops = [getattr(ast, kind)()]
        elif isinstance(node, ast.BinOp):
            new.op = getattr(ast, kind)()
        elif isinstance(node, ast.UnaryOp):
            new = node.operand
        else:
            f = new.func
            if isinstance(f, ast.Attribute):
                f.attr = kind
            else:
                f.id = kind
        old = ast.get_source_segment(src, node)
        lines = src.splitlines(keepends=True)
        start = sum(map(len, lines[: node.lineno - 1])) + node.col_offset
        end = sum(map(len, lines[: node.end_lineno - 1])) + node.end_col_offset
        text = src[:start] + "(" + ast.unparse(new) + ")" + src[end:]
        short = " ".join(old.split())[:60]
        flipped = " ".join(ast.unparse(new).split())[:60]
        out.append(
            Mutant(
                id=f"auto-{Path(rel).stem}-{node.lineno}-{node.col_offset}",
                file=rel,
                edits=[],
                full_text=text,
                why=f"line {node.lineno}: `{short}` -> `{flipped}`",
            )
        )
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--jobs", type=int, default=2, help="mutants run side by side (default 2)"
    )
    p.add_argument(
        "--sample", action="store_true", help="only the mutants marked sample = true"
    )
    p.add_argument("--only", default="", help="comma-separated mutant ids")
    p.add_argument(
        "--timeout", type=float, default=300.0, help="seconds per mutant's test run"
    )
    p.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    p.add_argument("--markdown", type=Path, help="write the result table here")
    p.add_argument("--json", type=Path, help="write the results here")
    p.add_argument(
        "--quick",
        action="store_true",
        help="run only each module's specific, fast test files",
    )
    p.add_argument(
        "--no-fork",
        action="store_true",
        help="a fresh python per mutant, no fork server",
    )
    p.add_argument("--zygote", action="store_true", help=argparse.SUPPRESS)
    p.add_argument(
        "--from-json", type=Path, help="only render --markdown from a saved run"
    )
    p.add_argument("--check", action="store_true", help="only check the edits apply")
    p.add_argument(
        "--auto",
        type=int,
        default=0,
        metavar="N",
        help="instead of the planned list: N generated operator flips",
    )
    p.add_argument("--seed", type=int, default=0, help="which flips --auto draws")
    args = p.parse_args(argv)
    if args.zygote:
        zygote()
        return 0
    mutants = load_mutants()
    if args.check:
        problems = stale(mutants)
        for mid, problem in problems.items():
            print(f"stale {mid}: {problem}")
        print(f"{len(mutants) - len(problems)} of {len(mutants)} mutants apply")
        return 1 if problems else 0
    if args.from_json:  # re-render a finished run (same mutant list) without running it
        saved = json.loads(args.from_json.read_text())
        results = [Result(**r) for r in saved["results"]]
        known = {m.id: m for m in mutants}
        mutants = [known[r.id] for r in results]
        out = args.markdown or Path("/dev/stdout")
        out.write_text(
            markdown(
                mutants,
                results,
                saved["summary"],
                saved.get("command", "python scripts/mutation_test.py"),
            )
        )
        return 0
    if args.auto:
        mutants = auto_mutants(args.auto, args.seed)
    if args.sample:
        mutants = [m for m in mutants if m.sample]
    if args.only:
        wanted = args.only.split(",")
        unknown = sorted(set(wanted) - {m.id for m in mutants})
        if unknown:
            p.error(f"unknown mutant id(s) {unknown}")
        mutants = [m for m in mutants if m.id in wanted]
    if args.quick:
        for m in mutants:
            m.tests = tests_for(m, quick=True)
    start = time.perf_counter()
    jobs = max(1, args.jobs)
    runners = queue.Queue()
    made = [PlainRunner() if args.no_fork else ForkRunner() for _ in range(jobs)]
    for r in made:
        runners.put(r)
    try:
        if not args.no_baseline:
            baseline(mutants, made[0], args.timeout)
        results = run_all(mutants, runners, jobs, args.timeout)
    finally:
        for r in made:
            r.close()
    summary = summarise(mutants, results)
    summary["wall_seconds"] = round(time.perf_counter() - start, 1)
    command = (
        "python scripts/mutation_test.py"
        + (" --sample" if args.sample else "")
        + (" --quick" if args.quick else "")
        + (f" --auto {args.auto} --seed {args.seed}" if args.auto else "")
        + (f" --only {args.only}" if args.only else "")
    )
    print(
        f"\nkilled {summary['killed']} / {summary['counted']} non-equivalent mutants "
        f"({100 * summary['score']:.1f} %); {summary['equivalent']} equivalent, "
        f"{summary['stale']} stale; {summary['wall_seconds']} s"
    )
    for key in ("survivors", "equivalent_killed"):
        if summary[key]:
            print(f"{key}: {', '.join(summary[key])}")
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(markdown(mutants, results, summary, command))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps(
                {
                    "command": command,
                    "summary": summary,
                    "results": [asdict(r) for r in results],
                },
                indent=1,
            )
        )
    return 1 if summary["stale"] or summary["issue_survivors"] else 0


if __name__ == "__main__":
    sys.exit(main())
