"""The book build's machinery on tiny inputs (no chapter is executed; seconds in all).

Captioned figures (``kgrl_min.plotting.show`` -> ``<figure>`` with ``<figcaption>``),
the build error for a figure without a caption, cross-references as links, the offline
zip, the order and thread count of parallel execution.
"""

from __future__ import annotations

import base64
import importlib.util
import zipfile
from pathlib import Path

import nbformat
import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


BB = _load("kgrl_build_book_under_test", ROOT / "scripts" / "build_book.py")
PLOTTING = _load("kgrl_plotting_under_test", ROOT / "kgrl_min" / "plotting.py")
MARK = PLOTTING.CAPTION_MARK
PNG = base64.b64encode(b"\x89PNG\r\n\x1a\n" + b"0" * 32).decode()


def png_out():
    return new_output("display_data", data={"image/png": PNG, "text/plain": "<Figure>"})


def md_out(text: str):
    return new_output(
        "display_data", data={"text/markdown": text, "text/plain": "<Markdown>"}
    )


def to_markdown(tmp_path, cells, xrefs=None):
    nb = new_notebook(cells=cells)
    page = tmp_path / "chapters" / "09_test.md"
    page.parent.mkdir(parents=True, exist_ok=True)
    errors: list[str] = []
    store = BB.MathStore()
    md, n = BB.notebook_to_markdown(nb, page, store, errors, xrefs)
    return md, n, errors, store


def test_figure_and_caption_become_one_captioned_figure(tmp_path):
    cell = new_code_cell(
        "show(fig, '...')",
        outputs=[
            png_out(),
            md_out(f"{MARK}\nReturn of *PPO*, $\\beta$ at the smoke budget."),
        ],
    )
    md, n, errors, store = to_markdown(tmp_path, [cell])
    assert errors == [] and n == 1
    assert '<figure class="kgrl-figure">' in md and "<figcaption>" in md
    assert '<img src="09_test_files/figure_1.png"' in md
    assert (tmp_path / "chapters" / "09_test_files" / "figure_1.png").read_bytes()[
        :4
    ] == b"\x89PNG"
    # the caption's math is behind a token (typeset later); the alt text has no TeX or
    # marks
    assert [it["tex"] for it in store.items] == ["\\beta"]
    assert "KGRLMATHI00000Z" in md.split("<figcaption>")[1]
    assert 'alt="Return of PPO, beta at the smoke budget."' in md
    assert MARK not in md
    # blank lines around the caption: mdBook parses it as Markdown inside the HTML block
    assert "<figcaption>\n\n" in md and "\n\n</figcaption>" in md


def test_figure_without_caption_is_an_error_naming_page_and_cell(tmp_path):
    cells = [new_markdown_cell("# T"), new_code_cell("plt.show()", outputs=[png_out()])]
    cells[1].outputs.append(new_output("stream", name="stdout", text="done\n"))
    _, _, errors, _ = to_markdown(tmp_path, cells)
    assert len(errors) == 1
    assert errors[0].startswith("09_test.md, cell 2")
    assert "cell 2" in errors[0] and "no caption" in errors[0]
    # without an error list it raises at once
    with pytest.raises(SystemExit, match="cell 2"):
        BB.notebook_to_markdown(
            new_notebook(cells=cells), tmp_path / "x.md", BB.MathStore()
        )


def test_caption_must_follow_its_figure(tmp_path):
    cell = new_code_cell("", outputs=[md_out(f"{MARK}\nlost caption"), png_out()])
    _, _, errors, _ = to_markdown(tmp_path, [cell])
    assert any("caption with no figure" in e for e in errors)
    assert any("figure 1 has no caption" in e for e in errors)


def test_error_gives_the_source_line_of_the_cell(tmp_path):
    src = tmp_path / "nb.py"
    src.write_text("# %% [markdown]\n# # T\n\n# %%\nx = 1\n\n# %%\nplt.show()\n")
    nb = new_notebook(
        cells=[
            new_markdown_cell("# T"),
            new_code_cell("x = 1"),
            new_code_cell("plt.show()", outputs=[png_out()]),
        ]
    )
    nb.metadata["kgrl"] = {"source": str(src)}  # absolute: ROOT / abs == abs
    errors: list[str] = []
    BB.notebook_to_markdown(nb, tmp_path / "nb.md", BB.MathStore(), errors)
    assert "cell 3 (line 7)" in errors[0], errors


def test_show_in_a_kernel_gives_what_the_build_pairs(tmp_path):
    """The contract between kgrl_min.plotting.show and the build, in a real kernel."""
    from nbclient import NotebookClient

    code = (
        "import matplotlib.pyplot as plt\n"
        "from kgrl_min.plotting import book_style, show, width\n"
        "book_style()\nfig, ax = plt.subplots(figsize=(width(), 2))\nax.plot([0, 1])\n"
        "show(fig, 'A line, $x$, at the smoke budget.')\n"
    )
    nb = new_notebook(cells=[new_code_cell(code)])
    env = BB.kernel_env("smoke")
    import os

    old = dict(os.environ)
    os.environ.update(env)
    try:
        NotebookClient(
            nb,
            timeout=120,
            kernel_name="python3",
            resources={"metadata": {"path": str(tmp_path)}},
        ).execute()
    finally:
        os.environ.clear()
        os.environ.update(old)
    md, n, errors, _ = to_markdown(tmp_path, nb.cells)
    assert errors == [] and n == 1, errors
    from PIL import Image

    img = Image.open(tmp_path / "chapters" / "09_test_files" / "figure_1.png")
    # exactly the page width: shown unscaled, so matplotlib's font sizes are the page's
    assert img.size[0] == PLOTTING.PAGE_WIDTH_PX


SUMMARY = """# Summary
[Preface](chapters/00_preface.md)
- [1. One](chapters/01_one.md)
- [4. Four](chapters/04_four.md)
- [A. Proofs](proofs/appendix.md)
"""
NOTATION = '# Notation\n<a id="eq-5"></a>\n<a id="eq-7"></a>\n\n## Algorithm 1\n'


def test_references_become_page_relative_links():
    x = BB.CrossRefs(SUMMARY, NOTATION)
    out = x.link(
        "See Chapter 4, eqs. (5)-(7), Prop. 4.2 and Algorithm 1.\n",
        "chapters/01_one.md",
    )
    assert "[Chapter 4](04_four.md)" in out
    assert "[eqs. (5)](../notation.md#eq-5)-[(7)](../notation.md#eq-7)" in out
    assert "[Prop. 4.2](../proofs/appendix.md)" in out
    assert "[Algorithm 1](../notation.md#algorithm-1)" in out
    assert x.unresolved == []
    top = x.link("eq. 5 and Chapter 1\n", "notation.md")  # from the book's root
    assert "[eq. 5](#eq-5)" in top and "[Chapter 1](chapters/01_one.md)" in top


def test_references_in_code_links_math_and_headings_stay_text():
    x = BB.CrossRefs(SUMMARY, NOTATION)
    md = (
        "# Chapter 4 in a heading\n\n"
        "`Chapter 4` and [Chapter 4](elsewhere.md), KGRLMATHI00001Z,"
        " Chapter 3 of Sutton and Barto.\n\n```python\n# see eq. (5)\n```\n"
        "<div>\nChapter 4\n</div>\n"
    )
    assert x.link(md, "chapters/01_one.md") == md
    assert x.count == 0


def test_reference_without_target_is_recorded_not_linked():
    x = BB.CrossRefs(SUMMARY, NOTATION)
    out = x.link("Chapter 9 and eq. (12); Chapter 1 here.\n", "chapters/01_one.md")
    # (and no link from a page to itself)
    assert out == "Chapter 9 and eq. (12); Chapter 1 here.\n"
    assert len(x.unresolved) == 2
    assert "Chapter 9" in x.unresolved[0] and "eq. (12)" in x.unresolved[1]
    # no notation page: equations stay text (the build reports the missing page once)
    nowhere = BB.CrossRefs(SUMMARY, None)
    assert (
        nowhere.link("eq. (5) and Chapter 4\n", "chapters/01_one.md")
        == "eq. (5) and [Chapter 4](04_four.md)\n"
    )


def test_index_page_links_are_rebased_to_the_root(tmp_path):
    html = tmp_path / "html"
    (html / "chapters").mkdir(parents=True)
    (html / "chapters" / "04_four.html").write_text("")
    (html / "proofs").mkdir()
    (html / "proofs" / "appendix.html").write_text("")
    (html / "chapters" / "00_preface_files").mkdir()
    (html / "chapters" / "00_preface_files" / "f.png").write_text("")
    (html / "index.html").write_text(
        '<link href="css/x.css"><main><a href="04_four.html#s">4</a>'
        ' <a href="../proofs/appendix.html">A</a> <img src="00_preface_files/f.png">'
        ' <a href="https://x.org/a.html">x</a> <a href="#top">t</a>'
        '</main><a href="04_four.html">nav</a>'
    )
    assert (
        BB.rebase_index(
            html, SUMMARY.replace("(chapters/00_preface.md)", "(chapters/00_p.md)")
        )
        == 3
    )
    out = (html / "index.html").read_text()
    assert (
        '<a href="chapters/04_four.html#s">' in out
        and '<a href="proofs/appendix.html">' in out
    )
    assert 'src="chapters/00_preface_files/f.png"' in out
    assert (
        'href="https://x.org/a.html"' in out
        and 'href="#top"' in out
        and 'href="css/x.css"' in out
    )
    # outside <main>: untouched
    assert out.endswith('</main><a href="04_four.html">nav</a>')


def test_zip_holds_the_html_book(tmp_path):
    html = tmp_path / "html"
    (html / "katex" / "fonts").mkdir(parents=True)
    (html / "index.html").write_text("<html></html>")
    (html / "katex" / "fonts" / "KaTeX_Main-Regular.woff2").write_bytes(b"w")
    z = BB.write_zip(html, tmp_path / "book.zip")
    names = zipfile.ZipFile(z).namelist()
    assert "kgrl-book/index.html" in names
    assert "kgrl-book/katex/fonts/KaTeX_Main-Regular.woff2" in names


def test_longest_notebook_first_and_one_thread_per_kernel(tmp_path, monkeypatch):
    env = BB.kernel_env("smoke")
    assert env["OMP_NUM_THREADS"] == "1" and env["MKL_NUM_THREADS"] == "1"
    assert BB.default_jobs() == (2 if BB.cpu_cores() >= 2 else 1)
    started = []
    monkeypatch.setattr(
        BB, "_execute_job", lambda a: started.append(a[0]) or (a[0], 1.0, None)
    )
    monkeypatch.setattr(BB, "run_seconds", lambda nb: 1.0)
    monkeypatch.setattr(nbformat, "read", lambda *a, **k: None)
    a, b, c = (ROOT / "chapters" / n for n in ("a.py", "b.py", "c.py"))
    todo = [(a, tmp_path / "a"), (b, tmp_path / "b"), (c, tmp_path / "c")]
    BB.execute_all(todo, "smoke", 60, 1, [b, a, c])
    assert started == [str(tmp_path / "b"), str(tmp_path / "a"), str(tmp_path / "c")]


def test_execution_order(tmp_path, monkeypatch):
    """Last build's times at this budget first; else chapters (by last run time) before
    proofs."""
    import json

    root = tmp_path
    for d, name, size in (
        ("chapters", "01_a.py", 10),
        ("chapters", "02_b.py", 5000),
        ("chapters", "03_c.py", 100),
        ("proofs", "p.py", 90000),
    ):
        (root / d).mkdir(exist_ok=True)
        (root / d / name).write_text("x" * size)
    monkeypatch.setattr(BB, "ROOT", root)
    monkeypatch.setattr(BB, "BOOK_DIR", root / "book")
    monkeypatch.setattr(BB, "NB_DIR", root / "nb")
    srcs = sorted([*(root / "chapters").glob("*.py"), *(root / "proofs").glob("*.py")])
    names = lambda order: [p.name for p in order]  # noqa: E731
    # a clean clone: chapters by size, then proofs
    assert names(BB.execution_order(srcs, "tutorial")) == [
        "02_b.py",
        "03_c.py",
        "01_a.py",
        "p.py",
    ]
    (root / "book").mkdir()
    times = {
        "chapters/01_a.py": 300.0,
        "chapters/02_b.py": 20.0,
        "chapters/03_c.py": 90.0,
        "proofs/p.py": 40.0,
    }
    (root / "book" / "timings.json").write_text(
        json.dumps(
            {
                "budget": "tutorial",
                "notebooks": {k: {"seconds": v} for k, v in times.items()},
            }
        )
    )
    assert names(BB.execution_order(srcs, "tutorial")) == [
        "01_a.py",
        "03_c.py",
        "p.py",
        "02_b.py",
    ]
    # times at another budget: proofs last
    assert names(BB.execution_order(srcs, "paper"))[-1] == "p.py"
    del times[
        "chapters/02_b.py"
    ]  # a partial record is not used: back to chapters first
    (root / "book" / "timings.json").write_text(
        json.dumps(
            {
                "budget": "tutorial",
                "notebooks": {k: {"seconds": v} for k, v in times.items()},
            }
        )
    )
    assert names(BB.execution_order(srcs, "tutorial"))[-1] == "p.py"
