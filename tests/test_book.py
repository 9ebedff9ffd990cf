"""The rendered book: build it at the smoke budget, then read its pages in headless
Chromium.

The book is built by ``scripts/build_book.py --budget smoke --reuse``: when this test
runs after ``pytest ... chapters proofs --nbmake --overwrite`` (the root conftest orders
it last), it reuses the notebooks nbmake has just executed; otherwise it executes them
itself. With ``KGRL_BOOK_PREBUILT=1`` nothing is built: the checks read the book already
in ``build/book`` (CI builds it with the README's command, at the default budget, and
then runs this file so).

Checked here: every page exists and is in the sidebar; code and output lines fit (at
most 88 columns in the built Markdown, and no code block scrolls sideways in the
browser); every figure is shown at its natural size and every chapter figure has a
caption naming its budget or its ``results/`` source; math is typeset (no raw TeX
anywhere, the proofs appendix included); every local link and anchor resolves;
references to chapters and equations have targets; the offline zip holds the book; the
timings page gives the build's wall time.

Each page is served from ``build/book/html`` by a local HTTP server that, for URLs
ending in ``?kgrl-check``, appends one checking script to the HTML it serves (the built
files are not touched). Chromium loads the page with every host but 127.0.0.1
unresolvable, so anything the page tried to fetch from the internet (a math CDN, a web
font) would fail and be reported. The script waits for fonts and images and writes a
JSON report into the DOM, which ``--dump-dom`` returns. A screenshot of one chapter is
kept at ``build/book/screenshot.png`` (a CI artifact).

Needs ``chromium`` (Debian: ``apt-get install -y chromium``). Set
``KGRL_SKIP_BROWSER=1`` to skip the browser part on a machine without it; CI must not
set it.
"""

from __future__ import annotations

import functools
import html as html_lib
import html.parser
import http.server
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import warnings
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HTML = ROOT / "build" / "book" / "html"
SRC = ROOT / "build" / "book" / "src"
SCREENSHOT = ROOT / "build" / "book" / "screenshot.png"
PREBUILT = os.environ.get("KGRL_BOOK_PREBUILT") == "1"
# a desktop window: sidebar shown, content column at its full width
WINDOW = "--window-size=1280,1800"
MAX_COLUMNS = 88


def _plotting():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "kgrl_plotting_book", ROOT / "kgrl_min" / "plotting.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


PLOTTING = _plotting()
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--hide-scrollbars",
    "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
]

CHECK_JS = r"""
<script>
(async () => {
  if (document.readyState !== "complete")
    await new Promise(r => addEventListener("load", r));
  // an await here can stall in headless Chromium (seen: some runs never reported), so
  // each is raced against a timer; whether images really loaded is judged below from
  // naturalWidth
  const within = (p, ms) => Promise.race([p, new Promise(r => setTimeout(r, ms))]);
  await within(document.fonts.ready, 5000);
  const main = document.querySelector("main") || document.body;
  const imgs = [...main.querySelectorAll("img")];
  await within(Promise.all(imgs.map(i => i.decode().catch(() => null))), 5000);
  const skip = el => el.closest("pre, code, script, style, .katex");
  const walker = document.createTreeWalker(main, NodeFilter.SHOW_TEXT);
  const text = [];
  while (walker.nextNode())
    if (!skip(walker.currentNode.parentElement))
      text.push(walker.currentNode.textContent);
  const joined = text.join(" ");
  const raw = [...joined.matchAll(/\$[^$\n]{1,80}\$|\\[a-zA-Z]{2,}|KGRLMATH\w*/g)]
    .map(m => m[0]);
  const katex = [...main.querySelectorAll(".katex")];
  // code blocks that scroll sideways (mdBook lets <pre><code> scroll, not wrap)
  const overflow = [];
  for (const pre of main.querySelectorAll("pre")) {
    const wide = [pre, pre.querySelector(":scope > code")]
      .filter(e => e && e.scrollWidth > e.clientWidth);
    if (wide.length) {
      const lines = pre.textContent.split("\n");
      const longest = lines.reduce((a, b) => (b.length > a.length ? b : a), "");
      overflow.push({line: longest.slice(0, 100), columns: longest.length,
                     scrollWidth: wide[0].scrollWidth,
                     clientWidth: wide[0].clientWidth});
    }
  }
  // figures as the reader sees them (not mdBook's hidden zoom copies of images)
  const figures = imgs.filter(i => !i.closest(".img-wrapper")).map(i => {
    const fig = i.closest("figure");
    const cap = fig && fig.querySelector("figcaption");
    return {src: i.getAttribute("src"), natural: i.naturalWidth,
            shown: i.getBoundingClientRect().width,
            caption: cap ? cap.textContent.trim() : null};
  });
  // formulas written as code spans instead of math (Greek, math symbols, arrows, TeX)
  const mathInCode = [...main.querySelectorAll("code")].filter(c => !c.closest("pre"))
    .map(c => c.textContent)
    .filter(t => /\\[a-zA-Z]+|[\u0370-\u03ff\u2016\u2190-\u21ff\u2200-\u22ff]/.test(t)
                 || /[\u2070-\u209f\u00b2\u00b3\u00b9]/.test(t));
  const report = {
    title: document.title,
    katex: katex.length,
    katexErrors: document.querySelectorAll(".katex-error").length,
    rawTex: raw.slice(0, 20),
    katexFontFamily: katex.length ? getComputedStyle(katex[0]).fontFamily : "",
    katexFontsLoaded: [...new Set([...document.fonts]
      .filter(f => f.family.includes("KaTeX") && f.status === "loaded")
      .map(f => f.family))],
    images: imgs.map(i => ({src: i.getAttribute("src"),
                            ok: i.complete && i.naturalWidth > 0,
                            width: i.naturalWidth})),
    external: performance.getEntriesByType("resource").map(e => e.name)
      .filter(u => !u.startsWith(location.origin)),
    textChars: joined.length,
    mainWidth: main.clientWidth,
    overflow: overflow.slice(0, 20),
    figures,
    mathInCode: mathInCode.slice(0, 20),
  };
  const pre = document.createElement("pre");
  pre.id = "kgrl-check";
  pre.textContent = JSON.stringify(report);
  document.body.appendChild(pre);
})();
</script>
"""


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def summary_pages() -> list[str]:
    return re.findall(
        r"\]\(([^)]+)\.md\)", (SRC / "SUMMARY.md").read_text(encoding="utf-8")
    )


@pytest.fixture(scope="module")
def book():
    if PREBUILT:
        assert (HTML / "index.html").is_file() and (SRC / "SUMMARY.md").is_file(), (
            "KGRL_BOOK_PREBUILT=1 but there is no built book: "
            "run .venv/bin/python scripts/build_book.py"
        )
        return "(prebuilt)"
    env = dict(os.environ, KGRL_BUDGET="smoke")
    # e.g. KGRL_BOOK_ARGS="--dirs proofs" while working on one part
    extra = shlex.split(os.environ.get("KGRL_BOOK_ARGS", ""))
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "build_book.py"),
            "--budget",
            "smoke",
            "--reuse",
            *extra,
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, (
        f"book build failed\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    )
    return proc.stdout


def notebook_pages() -> list[str]:
    extra = shlex.split(os.environ.get("KGRL_BOOK_ARGS", ""))
    dirs = (
        extra[extra.index("--dirs") + 1 :]
        if "--dirs" in extra
        else ["chapters", "proofs"]
    )
    dirs = [d for d in dirs if d in ("chapters", "proofs")]
    return [
        f"{d}/{p.stem}"
        for d in dirs
        for p in sorted((ROOT / d).glob("*.py"))
        if p.read_text(encoding="utf-8").find("# %%") >= 0
        and not p.name.startswith("_")
    ]


def test_every_chapter_page_exists(book):
    pages = summary_pages()
    assert pages, "SUMMARY.md lists no pages"
    for page in pages:
        assert (HTML / f"{page}.html").is_file(), (
            f"{page}.html missing from the built book"
        )
    for page in notebook_pages():
        assert page in pages, f"{page} is a notebook but not in the book's SUMMARY"
        html = (HTML / f"{page}.html").read_text(encoding="utf-8")
        assert "Not written yet" not in html
        assert "This chapter ran in" in html or page.startswith("proofs/"), (
            f"{page}: the chapter does not print its run time"
        )
    stubs = [
        p
        for p in pages
        if "Not written yet" in (HTML / f"{p}.html").read_text(encoding="utf-8")
    ]
    if stubs:
        warnings.warn(f"chapters announced in SUMMARY.md but not written yet: {stubs}")
    toc = (HTML / "toc.html").read_text(encoding="utf-8")
    for page in pages:
        assert f'href="{page}.html"' in toc, f"{page} is not in the sidebar"
    assert "KGRLMATH" not in "".join(
        p.read_text(encoding="utf-8") for p in HTML.rglob("*.html")
    )


class _Handler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # quiet
        pass

    def send_head(self):
        path = self.translate_path(self.path)
        if (
            self.path.endswith("?kgrl-check")
            and path.endswith(".html")
            and os.path.isfile(path)
        ):
            body = (
                Path(path)
                .read_text(encoding="utf-8")
                .replace("</body>", CHECK_JS + "</body>", 1)
                .encode()
            )
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            import io

            return io.BytesIO(body)
        return super().send_head()


@pytest.fixture(scope="module")
def server(book):
    httpd = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(_Handler, directory=str(HTML))
    )
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()


@pytest.fixture(scope="module")
def browser():
    if os.environ.get("KGRL_SKIP_BROWSER") == "1":
        pytest.skip("KGRL_SKIP_BROWSER=1")
    exe = chromium()
    assert exe, (
        "chromium not found: apt-get install -y chromium (or set KGRL_SKIP_BROWSER=1)"
    )
    return exe


def run_chromium(
    exe: str, *args: str, timeout: int = 90
) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="kgrl-chromium-") as profile:
        return subprocess.run(
            [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
        )


def page_report(exe: str, url: str, tries: int = 3) -> dict:
    # virtual time only fast-forwards timers; a page with many figures needs more of it.
    # A missing report is a harness hiccup, not a page fault (a bad page still reports,
    # with its problems), so it is retried before the test fails.
    for _ in range(tries):
        proc = run_chromium(
            exe, "--virtual-time-budget=60000", WINDOW, "--dump-dom", url
        )
        m = re.search(r'<pre id="kgrl-check">(.*?)</pre>', proc.stdout, re.S)
        if m:
            break
    assert m, (
        f"no report from {url} after {tries} tries: rc={proc.returncode}\n"
        f"{proc.stderr[-2000:]}"
    )
    import html

    return json.loads(html.unescape(m.group(1)))


@pytest.fixture(scope="module")
def reports(book, server, browser) -> dict:
    """One browser report per page of the book (see CHECK_JS), kept in build/book."""
    out = {
        page: page_report(browser, f"{server}/{page}.html?kgrl-check")
        for page in summary_pages()
    }
    (ROOT / "build" / "book" / "browser_report.json").write_text(
        json.dumps(out, indent=1)
    )
    return out


def test_pages_in_browser(reports):
    """Math typeset (no raw TeX left), KaTeX fonts loaded locally, figures load, nothing
    external."""
    for page, r in reports.items():
        assert r["external"] == [], (
            f"{page} fetched from outside the book: {r['external']}"
        )
        assert r["rawTex"] == [], f"{page} shows raw TeX: {r['rawTex']}"
        assert r["katexErrors"] == 0, page
        bad = [i for i in r["images"] if not i["ok"]]
        assert not bad, f"{page}: images that did not load: {bad}"
        if r["katex"]:
            assert "KaTeX_Main" in r["katexFontFamily"], (page, r["katexFontFamily"])
            assert r["katexFontsLoaded"], f"{page}: KaTeX fonts not loaded"
    pages_with_math = [p for p, r in reports.items() if r["katex"]]
    pages_with_figures = [p for p, r in reports.items() if r["images"]]
    assert pages_with_math, "no page has typeset math"
    md_math = [p for p in notebook_pages() if re.search(r"\$", _notebook_markdown(p))]
    for p in md_math:
        assert reports[p]["katex"] > 0, f"{p} has math in its source but none typeset"
    for page in notebook_pages():
        files = HTML / f"{page}_files"
        figures = (
            {f"{files.name}/{f.name}" for f in files.glob("*")}
            if files.exists()
            else set()
        )
        shown = {i["src"] for i in reports[page]["images"]}
        assert shown == figures, (page, sorted(figures), sorted(shown))
    assert pages_with_figures or not any((HTML / "chapters").glob("*_files")), (
        "figures written but not shown"
    )


def test_no_code_block_scrolls_sideways(reports):
    """Every <pre> (and its <code>) is as wide as its content, at the window the checks
    use."""
    wide = [
        f"{page}: {o['columns']} columns, {o['scrollWidth']} > {o['clientWidth']} px: "
        f"{o['line']!r}"
        for page, r in reports.items()
        for o in r["overflow"]
    ]
    assert not wide, (
        f"{len(wide)} code/output block(s) cut at the right edge:\n  "
        + "\n  ".join(wide[:40])
    )


def test_figures_shown_at_natural_size(reports):
    """Figures are not scaled down, so their fonts are the sizes matplotlib drew (>=
    MIN_FONT_PT).

    The content column must be kgrl_min.plotting.PAGE_WIDTH_PX wide: the figures'
    maximum width.
    """
    widths = {r["mainWidth"] for r in reports.values()}
    assert widths == {PLOTTING.PAGE_WIDTH_PX}, (
        f"content column {sorted(widths)} px, "
        f"kgrl_min.plotting.PAGE_WIDTH_PX = {PLOTTING.PAGE_WIDTH_PX}"
    )
    small = [
        f"{page}: {f['src']} shown {f['shown']:.0f} of {f['natural']} px"
        for page, r in reports.items()
        for f in r["figures"]
        if f["natural"] and f["shown"] / f["natural"] < 0.99
    ]
    assert not small, (
        "figures scaled down (their text shrinks below the book's minimum font):\n  "
        + "\n  ".join(small)
    )


def test_chapter_figures_name_their_budget_or_source(reports):
    """A chapter figure's caption says which budget made it, or which results/ runs it
    plots."""
    bad = []
    for page, r in reports.items():
        if not page.startswith("chapters/"):
            continue
        for f in r["figures"]:
            cap = f["caption"]
            if cap is None:
                bad.append(f"{page}: {f['src']} has no caption")
            elif "budget" not in cap.lower() and "results/" not in cap:
                bad.append(
                    f"{page}: {f['src']} caption names no budget or results/ source: "
                    f"{cap[:80]!r}"
                )
    assert not bad, f"{len(bad)} figure(s):\n  " + "\n  ".join(bad)


def test_proofs_appendix_is_typeset(reports):
    """The appendix page (from proofs/README.md) has KaTeX math and no formulas left in
    code spans."""
    r = reports["proofs/appendix"]
    assert r["katex"] > 0, "proofs/appendix: no typeset math (write formulas as $...$)"
    assert r["mathInCode"] == [], (
        f"proofs/appendix: formulas in code spans: {r['mathInCode']}"
    )


def _fenced_lines(md: str):
    """(line number, text) of every line inside a fenced block of a Markdown page."""
    fence = None
    for n, line in enumerate(md.splitlines(), 1):
        m = re.match(r"^\s*(`{3,}|~{3,})", line)
        if fence is None:
            if m:
                fence = m.group(1)
        elif line.strip().startswith(fence) and set(line.strip()) == {fence[0]}:
            fence = None
        else:
            yield n, line


def test_code_and_output_lines_fit(book):
    """At most 88 columns in every code and output block of chapter and proof pages."""
    long = []
    for page in sorted(
        [*(SRC / "chapters").glob("*.md"), *(SRC / "proofs").glob("*.md")]
    ):
        for n, line in _fenced_lines(page.read_text(encoding="utf-8")):
            width = len(line.expandtabs(8))
            if width > MAX_COLUMNS:
                long.append(
                    f"{page.relative_to(SRC)}:{n}: {width} columns: {line[:60]!r}..."
                )
    assert not long, (
        f"{len(long)} line(s) over {MAX_COLUMNS} columns:\n  " + "\n  ".join(long)
    )


class _Refs(html.parser.HTMLParser):
    """The ids a page defines and the local URLs it refers to."""

    def __init__(self):
        super().__init__()
        self.ids, self.urls = set(), []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("id", "name") if tag == "a" else ("id",):
            if a.get(key):
                self.ids.add(a[key])
        for key in ("href", "src"):
            url = a.get(key)
            if url and not re.match(r"^[a-z][a-z0-9+.-]*:|^//", url, re.I):
                self.urls.append(url)


def test_links_resolve(book):
    """Every local href/src of the HTML book names a file that exists, and an anchor on
    it."""
    parsed = {}

    def refs(path: Path) -> _Refs:
        if path not in parsed:
            parser = _Refs()
            parser.feed(path.read_text(encoding="utf-8"))
            parsed[path] = parser
        return parsed[path]

    dead = []
    pages = sorted(HTML.rglob("*.html"))
    for page in pages:
        for url in refs(page).urls:
            path, _, frag = html_lib.unescape(url).split("?")[0].partition("#")
            if path.startswith("/"):  # 404.html: <base href="/">, the book's root
                target = HTML / path.lstrip("/")
            else:
                target = (page.parent / path).resolve() if path else page
            if target.is_dir():
                target = target / "index.html"
            if not target.is_file():
                dead.append(f"{page.relative_to(HTML)}: {url} (no such file)")
            elif frag and target.suffix == ".html" and frag not in refs(target).ids:
                dead.append(f"{page.relative_to(HTML)}: {url} (no anchor #{frag})")
    assert pages and not dead, f"{len(dead)} dead link(s):\n  " + "\n  ".join(dead[:40])


def test_references_have_targets(book):
    """'Chapter N', 'eq. (N)', 'Algorithm 1' in the text all found a page or anchor to
    link to."""
    xrefs = json.loads((ROOT / "build" / "book" / "xrefs.json").read_text())
    assert not xrefs["unresolved"], (
        f"{len(xrefs['unresolved'])} reference(s) without a target:\n  "
        + "\n  ".join(xrefs["unresolved"][:40])
    )


def test_offline_zip(book):
    """build/book/book.zip holds the HTML book with KaTeX's stylesheet and fonts."""
    names = set(zipfile.ZipFile(ROOT / "build" / "book" / "book.zip").namelist())
    assert "kgrl-book/index.html" in names
    assert "kgrl-book/katex/katex.min.css" in names
    assert any(n.startswith("kgrl-book/katex/fonts/KaTeX_Main") for n in names)
    built = {
        f"kgrl-book/{p.relative_to(HTML).as_posix()}"
        for p in HTML.rglob("*")
        if p.is_file()
    }
    assert built == names, sorted(built ^ names)[:10]


def test_timings_page_gives_wall_time(book):
    page = (HTML / "timings.html").read_text(encoding="utf-8")
    assert re.search(r"Total wall time of the build: \d+ s", page), (
        "no wall time on timings.html"
    )
    meta = json.loads((ROOT / "build" / "book" / "timings.json").read_text())
    assert meta["wall_seconds"] > 0 and meta["jobs"] >= 1


def _notebook_markdown(page: str) -> str:
    """The Markdown cells of a notebook page's source (empty for static pages)."""
    src = ROOT / f"{page}.py"
    if not src.exists():
        return ""
    text = src.read_text(encoding="utf-8")
    cells = re.split(r"^# %%", text, flags=re.M)
    return "\n".join(c for c in cells if c.startswith(" [markdown]"))


def test_screenshot(book, server, browser):
    pages = [p for p in summary_pages() if p.startswith("chapters/")]
    pick = next((p for p in pages if p.startswith("chapters/04")), pages[0])
    if SCREENSHOT.exists():
        SCREENSHOT.unlink()
    proc = run_chromium(
        browser,
        "--virtual-time-budget=20000",
        WINDOW,
        f"--screenshot={SCREENSHOT}",
        f"{server}/{pick}.html",
    )
    assert SCREENSHOT.exists() and SCREENSHOT.stat().st_size > 10_000, proc.stderr[
        -2000:
    ]
    assert SCREENSHOT.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
