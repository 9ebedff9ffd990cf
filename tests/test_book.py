"""The rendered book: build it at the smoke budget, then read its pages in headless Chromium.

The book is built by ``scripts/build_book.py --budget smoke --reuse``: when this test runs after
``pytest ... chapters proofs --nbmake --overwrite`` (the root conftest orders it last), it reuses
the notebooks nbmake has just executed; otherwise it executes them itself.

Each page is served from ``build/book/html`` by a local HTTP server that, for URLs ending in
``?kgrl-check``, appends one checking script to the HTML it serves (the built files are not
touched). Chromium loads the page with
every host but 127.0.0.1 unresolvable, so anything the page tried to fetch from the internet
(a math CDN, a web font) would fail and be reported. The script waits for fonts and images and
writes a JSON report into the DOM, which ``--dump-dom`` returns. A screenshot of one chapter is
kept at ``build/book/screenshot.png`` (a CI artifact).

Needs ``chromium`` (Debian: ``apt-get install -y chromium``). Set ``KGRL_SKIP_BROWSER=1`` to
skip the browser part on a machine without it; CI must not set it.
"""
from __future__ import annotations

import functools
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
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HTML = ROOT / "build" / "book" / "html"
SRC = ROOT / "build" / "book" / "src"
SCREENSHOT = ROOT / "build" / "book" / "screenshot.png"
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
    "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
]

CHECK_JS = r"""
<script>
(async () => {
  if (document.readyState !== "complete") await new Promise(r => addEventListener("load", r));
  // an await here can stall in headless Chromium (seen: some runs never reported), so each is
  // raced against a timer; whether images really loaded is judged below from naturalWidth
  const within = (p, ms) => Promise.race([p, new Promise(r => setTimeout(r, ms))]);
  await within(document.fonts.ready, 5000);
  const main = document.querySelector("main") || document.body;
  const imgs = [...main.querySelectorAll("img")];
  await within(Promise.all(imgs.map(i => i.decode().catch(() => null))), 5000);
  const skip = el => el.closest("pre, code, script, style, .katex");
  const walker = document.createTreeWalker(main, NodeFilter.SHOW_TEXT);
  const text = [];
  while (walker.nextNode()) if (!skip(walker.currentNode.parentElement)) text.push(walker.currentNode.textContent);
  const joined = text.join(" ");
  const raw = [...joined.matchAll(/\$[^$\n]{1,80}\$|\\[a-zA-Z]{2,}|KGRLMATH\w*/g)].map(m => m[0]);
  const katex = [...main.querySelectorAll(".katex")];
  const report = {
    title: document.title,
    katex: katex.length,
    katexErrors: document.querySelectorAll(".katex-error").length,
    rawTex: raw.slice(0, 20),
    katexFontFamily: katex.length ? getComputedStyle(katex[0]).fontFamily : "",
    katexFontsLoaded: [...new Set([...document.fonts].filter(f => f.family.includes("KaTeX") && f.status === "loaded").map(f => f.family))],
    images: imgs.map(i => ({src: i.getAttribute("src"), ok: i.complete && i.naturalWidth > 0, width: i.naturalWidth})),
    external: performance.getEntriesByType("resource").map(e => e.name).filter(u => !u.startsWith(location.origin)),
    textChars: joined.length,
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
    return re.findall(r"\]\(([^)]+)\.md\)", (SRC / "SUMMARY.md").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def book():
    env = dict(os.environ, KGRL_BUDGET="smoke")
    extra = shlex.split(os.environ.get("KGRL_BOOK_ARGS", ""))  # e.g. "--dirs chapters" while working on one part
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "build_book.py"), "--budget", "smoke", "--reuse", *extra],
                          cwd=ROOT, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, f"book build failed\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    return proc.stdout


def notebook_pages() -> list[str]:
    extra = shlex.split(os.environ.get("KGRL_BOOK_ARGS", ""))
    dirs = extra[extra.index("--dirs") + 1:] if "--dirs" in extra else ["chapters", "proofs"]
    dirs = [d for d in dirs if d in ("chapters", "proofs")]
    return [f"{d}/{p.stem}" for d in dirs for p in sorted((ROOT / d).glob("*.py"))
            if p.read_text(encoding="utf-8").find("# %%") >= 0 and not p.name.startswith("_")]


def test_every_chapter_page_exists(book):
    pages = summary_pages()
    assert pages, "SUMMARY.md lists no pages"
    for page in pages:
        assert (HTML / f"{page}.html").is_file(), f"{page}.html missing from the built book"
    for page in notebook_pages():
        assert page in pages, f"{page} is a notebook but not in the book's SUMMARY"
        html = (HTML / f"{page}.html").read_text(encoding="utf-8")
        assert "Not written yet" not in html
        assert "This chapter ran in" in html or page.startswith("proofs/"), \
            f"{page}: the chapter does not print its run time"
    stubs = [p for p in pages if "Not written yet" in (HTML / f"{p}.html").read_text(encoding="utf-8")]
    if stubs:
        warnings.warn(f"chapters announced in SUMMARY.md but not written yet: {stubs}")
    toc = (HTML / "toc.html").read_text(encoding="utf-8")
    for page in pages:
        assert f'href="{page}.html"' in toc, f"{page} is not in the sidebar"
    assert "KGRLMATH" not in "".join(p.read_text(encoding="utf-8") for p in HTML.rglob("*.html"))


class _Handler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # quiet
        pass

    def send_head(self):
        path = self.translate_path(self.path)
        if self.path.endswith("?kgrl-check") and path.endswith(".html") and os.path.isfile(path):
            body = Path(path).read_text(encoding="utf-8").replace("</body>", CHECK_JS + "</body>", 1).encode()
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            import io

            return io.BytesIO(body)
        return super().send_head()


@pytest.fixture(scope="module")
def server(book):
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_Handler, directory=str(HTML)))
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()


@pytest.fixture(scope="module")
def browser():
    if os.environ.get("KGRL_SKIP_BROWSER") == "1":
        pytest.skip("KGRL_SKIP_BROWSER=1")
    exe = chromium()
    assert exe, "chromium not found: apt-get install -y chromium (or set KGRL_SKIP_BROWSER=1)"
    return exe


def run_chromium(exe: str, *args: str, timeout: int = 90) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="kgrl-chromium-") as profile:
        return subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=timeout)


def page_report(exe: str, url: str, tries: int = 3) -> dict:
    # virtual time only fast-forwards timers; a page with many figures needs more of it. A
    # missing report is a harness hiccup, not a page fault (a bad page still reports, with its
    # problems), so it is retried before the test fails.
    for _ in range(tries):
        proc = run_chromium(exe, "--virtual-time-budget=60000", "--dump-dom", url)
        m = re.search(r'<pre id="kgrl-check">(.*?)</pre>', proc.stdout, re.S)
        if m:
            break
    assert m, f"no report from {url} after {tries} tries: rc={proc.returncode}\n{proc.stderr[-2000:]}"
    import html

    return json.loads(html.unescape(m.group(1)))


def test_pages_in_browser(book, server, browser):
    """Math typeset (no raw TeX left), KaTeX fonts loaded locally, figures load, nothing external."""
    reports = {}
    for page in summary_pages():
        r = page_report(browser, f"{server}/{page}.html?kgrl-check")
        reports[page] = r
        assert r["external"] == [], f"{page} fetched from outside the book: {r['external']}"
        assert r["rawTex"] == [], f"{page} shows raw TeX: {r['rawTex']}"
        assert r["katexErrors"] == 0, page
        bad = [i for i in r["images"] if not i["ok"]]
        assert not bad, f"{page}: images that did not load: {bad}"
        if r["katex"]:
            assert "KaTeX_Main" in r["katexFontFamily"], (page, r["katexFontFamily"])
            assert r["katexFontsLoaded"], f"{page}: KaTeX fonts not loaded"
    pages_with_math = [p for p, r in reports.items() if r["katex"]]
    pages_with_figures = [p for p, r in reports.items() if r["images"]]
    (ROOT / "build" / "book" / "browser_report.json").write_text(json.dumps(reports, indent=1))
    assert pages_with_math, "no page has typeset math"
    md_math = [p for p in summary_pages() if re.search(r"\$", _notebook_markdown(p))]
    for p in md_math:
        assert reports[p]["katex"] > 0, f"{p} has math in its source but none typeset"
    for page in notebook_pages():
        files = HTML / f"{page}_files"
        figures = {f"{files.name}/{f.name}" for f in files.glob("*")} if files.exists() else set()
        shown = {i["src"] for i in reports[page]["images"]}  # (mdBook draws each image twice, for zooming)
        assert shown == figures, (page, sorted(figures), sorted(shown))
    assert pages_with_figures or not any((HTML / "chapters").glob("*_files")), "figures written but not shown"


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
    proc = run_chromium(browser, "--virtual-time-budget=20000", "--window-size=1280,1800",
                        f"--screenshot={SCREENSHOT}", f"{server}/{pick}.html")
    assert SCREENSHOT.exists() and SCREENSHOT.stat().st_size > 10_000, proc.stderr[-2000:]
    assert SCREENSHOT.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
