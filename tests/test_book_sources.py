"""Static checks of the chapter and proof sources for how their figures render in the
book.

No notebook is run: these read ``chapters/*.py`` and ``proofs/*.py``. Figures are made
for the book's page (``kgrl_min.plotting``): ``book_style()`` sets the sizes,
``show(fig, caption)`` shows a figure with its caption, and no text is drawn below
``MIN_FONT_PT`` points (a figure is shown at its natural size, so a point in matplotlib
is a point on the page).
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


PLOTTING = _module("kgrl_plotting_sources", ROOT / "kgrl_min" / "plotting.py")
BOOK = _module("kgrl_build_book_sources", ROOT / "scripts" / "build_book.py")
SOURCES = BOOK.notebook_sources()

# matplotlib's named sizes, as a fraction of the base font (font_manager.font_scalings)
NAMED = {
    "xx-small": 0.579,
    "x-small": 0.694,
    "small": 0.833,
    "smaller": 0.833,
    "medium": 1.0,
    "large": 1.2,
    "larger": 1.2,
    "x-large": 1.44,
    "xx-large": 1.728,
}
VALUE = r"""(?P<v>[0-9]*\.?[0-9]+|["'][a-z-]+["'])"""
FONT_KW = re.compile(
    rf"(?<![\w.])(?P<k>fontsize|labelsize|titlesize|title_fontsize)\s*=\s*{VALUE}"
)
# size= means a font only in a call that draws text (elsewhere: rng.normal(size=...))
TEXT_CALL = re.compile(
    r"\.(text|annotate|set_title|suptitle|set_xlabel|set_ylabel|legend|"
    r"set_xticklabels|set_yticklabels|tick_params|label)\(|FontProperties\(|prop="
)
SIZE_KW = re.compile(rf"(?<![\w.])(?P<k>size)\s*=\s*{VALUE}")
# rcParams["font.size"] = 7, {"legend.fontsize": 7}, prop={"size": 7}
RC_KEY = re.compile(
    rf"""["'](?P<k>(?:[\w]+\.)*(?:font|label|title)?size)["']\s*\]?\s*[:=]\s*{VALUE}"""
)


def _points(value: str) -> float | None:
    value = value.strip("'\"")
    if value in NAMED:
        return NAMED[value] * PLOTTING.BASE_FONT_PT
    try:
        return float(value)
    except ValueError:
        return None


def small_fonts(text: str) -> list[str]:
    """'line N: what' for every font size below MIN_FONT_PT given in ``text``."""
    out = []
    for n, line in enumerate(text.splitlines(), 1):
        code = line.split("#", 1)[0] if not line.lstrip().startswith("#") else ""
        hits = [*FONT_KW.finditer(code), *RC_KEY.finditer(code)]
        if TEXT_CALL.search(code):
            hits += SIZE_KW.finditer(code)
        for m in hits:
            pts = _points(m.group("v"))
            if pts is not None and pts < PLOTTING.MIN_FONT_PT:
                out.append(
                    f"line {n}: {m.group(0)} ({pts:g} pt < {PLOTTING.MIN_FONT_PT} pt)"
                )
    return out


def draws(text: str) -> bool:
    """Makes figures (pyplot); importing matplotlib only to print its version does not
    count."""
    return bool(re.search(r"\bplt\.|\bpyplot\b", text))


def _code(text: str) -> str:
    """The source without its Markdown cells (Jupytext keeps those as comments)."""
    return "\n".join(
        line for line in text.splitlines() if not line.lstrip().startswith("#")
    )


def test_font_size_finder_catches_what_it_should():
    bad = (
        'ax.legend(fontsize=7)\nax.tick_params(labelsize="small")\n'
        'plt.rcParams["font.size"] = 8\nax.text(0, 0, "a", size=6)\n'
        'ax.legend(prop={"size": 5})\n'
    )
    assert len(small_fonts(bad)) == 5
    fine = (
        'ax.legend(fontsize=9)\nax.set_title("t", fontsize="medium")\n'
        'rng.normal(size=3)\nfig, ax = plt.subplots(figsize=(7, 3))\n'
        'cfg = {"batch_size": 2}\n# ax.legend(fontsize=7)\n'
    )
    assert small_fonts(fine) == []


@pytest.mark.parametrize("src", SOURCES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_no_font_below_the_minimum(src):
    bad = small_fonts(src.read_text(encoding="utf-8"))
    assert not bad, (
        f"{src.relative_to(ROOT)}: fonts below kgrl_min.plotting.MIN_FONT_PT:\n  "
        + "\n  ".join(bad)
    )


@pytest.mark.parametrize("src", SOURCES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_figures_use_the_book_style_and_show(src):
    """A notebook that draws calls book_style() and shows its figures with show(fig,
    caption)."""
    code = _code(src.read_text(encoding="utf-8"))
    if not draws(code):
        return
    problems = []
    if not re.search(r"\bbook_style\(\)", code):
        problems.append("never calls kgrl_min.plotting.book_style()")
    shows = [
        n
        for n, line in enumerate(src.read_text(encoding="utf-8").splitlines(), 1)
        if re.search(r"\b(plt|fig)\.show\(", line) and not line.lstrip().startswith("#")
    ]
    if shows:
        problems.append(
            f"plt.show()/fig.show() on line(s) {shows}: "
            "use kgrl_min.plotting.show(fig, caption)"
        )
    wide = [
        f"line {n}: figsize width {w} in > {PLOTTING.MAX_FIG_WIDTH_IN} in"
        for n, line in enumerate(src.read_text(encoding="utf-8").splitlines(), 1)
        for w in re.findall(r"figsize\s*=\s*\(\s*([0-9.]+)\s*,", line)
        if float(w) > PLOTTING.MAX_FIG_WIDTH_IN + 1e-9
    ]
    problems += wide
    assert not problems, f"{src.relative_to(ROOT)}:\n  " + "\n  ".join(problems)


def hidden_cells(text: str) -> list[tuple[int, int]]:
    """(first line, code lines) of every cell the book hides (``remove-input``); a
    cell's code lines are its lines up to its last non-blank one."""
    out, start, body = [], None, []

    def close():
        if start is not None:
            while body and not body[-1].strip():
                body.pop()
            out.append((start, len(body)))

    for n, line in enumerate(text.splitlines(), 1):
        if line.startswith("# %%"):
            close()
            start, body = (n, []) if "remove-input" in line else (None, [])
        elif start is not None:
            body.append(line)
    close()
    return out


def test_hidden_cell_counter():
    text = '# %%\nx = 1\n# %% tags=["remove-input"]\na\nb\n\n# %% [markdown]\n# m\n'
    assert hidden_cells(text) == [(3, 2)]


@pytest.mark.parametrize("name", ["09_results.py", "10_what_makes_kian_work.py"])
def test_results_chapters_hide_no_long_cell(name):
    # the lab computes and renders (kgrl_min.lab.report, .findings); a hidden cell only
    # calls it and shows the result, so what the page says can be read in the library
    long = [(n, k) for n, k in hidden_cells((ROOT / "chapters" / name).read_text())
            if k > 20]
    assert not long, f"chapters/{name}: hidden cells over 20 lines (line, lines): {long}"
