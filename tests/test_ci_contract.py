"""CI runs what the README tells readers to run, word for word.

The README's "Set up" section has two commands: install + build the book (default
budget), and the tests. ``.ci/run`` (the project's CI) and
``.github/workflows/book.yml`` (GitHub Pages) must run exactly those, so that a broken
README command cannot pass CI.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
CI = ROOT / ".ci" / "run"
WORKFLOW = ROOT / ".github" / "workflows" / "book.yml"
PREBUILT_CHECK = "KGRL_BOOK_PREBUILT=1 .venv/bin/python -m pytest tests/test_book.py -q"


def readme_setup_commands(text: str) -> list[str]:
    """The shell commands of the README's "Set up" section, one per code block."""
    m = re.search(r"^## Set up\b.*?(?=^## |\Z)", text, re.S | re.M)
    assert m, 'README.md has no "## Set up" section'
    blocks = re.findall(r"^```(?:bash|sh|shell)?\n(.*?)^```", m.group(0), re.S | re.M)
    return [" ".join(b.replace("\\\n", " ").split()) for b in blocks]


def commands(script: str) -> list[str]:
    """The command lines of a shell script (comments and blank lines dropped)."""
    return [
        line.strip()
        for line in script.splitlines()
        if line.strip() and not line.strip().startswith("#")
    ]


def readme() -> tuple[str, str, str, str]:
    """(install + build, install, build, tests) from README.md."""
    cmds = readme_setup_commands((ROOT / "README.md").read_text(encoding="utf-8"))
    assert len(cmds) == 2, (
        f"README's Set up section should have two commands, has {cmds}"
    )
    first, tests = cmds
    install, build = (part.strip() for part in first.split("&&"))
    return first, install, build, tests


def test_readme_commands_are_install_build_and_test():
    first, install, build, tests = readme()
    assert install == "bash scripts/install.sh"
    assert build.startswith(".venv/bin/python scripts/build_book.py")
    assert "pytest" in tests and "--nbmake" in tests


def test_ci_runs_the_readme_commands_in_order():
    lines = commands(CI.read_text(encoding="utf-8"))
    _, install, build, tests = readme()
    for cmd in (install, tests, build, PREBUILT_CHECK):
        assert cmd in lines, f".ci/run does not run {cmd!r} as a line of its own"
    order = [lines.index(c) for c in (install, tests, build, PREBUILT_CHECK)]
    assert order == sorted(order), (
        ".ci/run must install, run the tests, build the book, then check that book"
    )
    assert "set -euo pipefail" in lines, (
        ".ci/run must stop at the first failing command"
    )


def test_ci_does_not_change_the_budget():
    """The README's build command builds the default budget; CI must not override it."""
    for path in (CI, WORKFLOW):
        text = path.read_text(encoding="utf-8")
        assert "KGRL_BUDGET" not in text and "--budget" not in text, (
            f"{path.relative_to(ROOT)} overrides the book's budget"
        )


def test_workflow_builds_checks_and_deploys_the_readme_book():
    wf = yaml.safe_load(WORKFLOW.read_text(encoding="utf-8"))
    first, _, _, tests = readme()
    build = wf["jobs"]["build"]
    runs = [" ".join(s["run"].split()) for s in build["steps"] if "run" in s]
    uses = [s["uses"].split("@")[0] for s in build["steps"] if "uses" in s]
    assert first in runs, (
        f"the workflow does not run the README's first command {first!r}"
    )
    assert tests in runs, (
        f"the workflow does not run the README's test command {tests!r}"
    )
    assert PREBUILT_CHECK in runs
    assert runs.index(first) < runs.index(PREBUILT_CHECK), (
        "check the book after building it"
    )
    # the deployed copy is staged before the test command rebuilds build/book at smoke
    stage = next(r for r in runs if "_site" in r and "build/book/html" in r)
    assert runs.index(PREBUILT_CHECK) < runs.index(stage) < runs.index(tests)
    assert "book.zip" in stage
    setup = {
        s["uses"].split("@")[0]: s.get("with", {})
        for s in build["steps"]
        if "uses" in s
    }
    assert str(setup["actions/setup-python"]["python-version"]) == "3.11"
    assert "actions/setup-node" in uses and "ubuntu" in build["runs-on"]
    assert setup["actions/upload-pages-artifact"]["path"] == "_site"
    deploy = wf["jobs"]["deploy"]
    assert deploy["needs"] == "build"
    assert [s["uses"].split("@")[0] for s in deploy["steps"]] == [
        "actions/deploy-pages"
    ]
    assert deploy["environment"]["name"] == "github-pages"
    assert wf["permissions"] == {
        "contents": "read",
        "pages": "write",
        "id-token": "write",
    }
    assert wf["concurrency"]["group"] == "pages"
    # PyYAML reads the key `on` as True
    triggers = wf.get("on", wf.get(True))
    assert "push" in triggers and triggers["push"]["branches"] == ["main"]


def test_readme_parser_reads_continued_lines():
    text = (
        "# T\n\n## Set up\n\nx\n\n```bash\nbash a.sh && \\\n  b --c\n```\n\n"
        "```bash\npytest t\n```\n\n## Next\n\n```bash\nnot this\n```\n"
    )
    assert readme_setup_commands(text) == ["bash a.sh && b --c", "pytest t"]
