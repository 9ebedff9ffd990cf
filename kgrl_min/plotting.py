"""The book's figure style: legible at the width the rendered page shows them.

The book's pages are at most ``PAGE_WIDTH_PX`` CSS pixels wide. A figure saved at ``DPI`` dots
per inch and at most ``MAX_FIG_WIDTH_IN`` inches wide is shown at its natural size, so a font of
``s`` points in matplotlib is ``s`` points on the page. Wider figures are scaled down by the
browser and their text shrinks with them: the book's browser test measures that scale and fails
when any text would fall below ``MIN_FONT_PT`` on the page.
"""
from __future__ import annotations

import io

import matplotlib as mpl

DPI = 100
# mdBook's content column (--content-max-width), measured in headless Chromium by the book
# test (tests/test_book.py) at every window width from 800 px up
PAGE_WIDTH_PX = 750
MAX_FIG_WIDTH_IN = PAGE_WIDTH_PX / DPI  # 7.5 in
MIN_FONT_PT = 9
BASE_FONT_PT = 10

STYLE = {
    "figure.dpi": DPI,
    "savefig.dpi": DPI,
    "font.size": BASE_FONT_PT,
    "axes.titlesize": BASE_FONT_PT,
    "axes.labelsize": BASE_FONT_PT,
    "figure.titlesize": BASE_FONT_PT + 1,
    "legend.fontsize": MIN_FONT_PT,
    "legend.title_fontsize": MIN_FONT_PT,
    "xtick.labelsize": MIN_FONT_PT,
    "ytick.labelsize": MIN_FONT_PT,
    "figure.figsize": (MAX_FIG_WIDTH_IN, 3.4),
    "figure.constrained_layout.use": True,
}


def book_style() -> None:
    """Apply the book's style to matplotlib (every chapter calls this once, at its top)."""
    mpl.rcParams.update(STYLE)


def width(fraction: float = 1.0) -> float:
    """A figure width in inches: ``fraction`` of the page's width."""
    if not 0 < fraction <= 1:
        raise ValueError(f"width fraction must be in (0, 1], got {fraction}")
    return MAX_FIG_WIDTH_IN * fraction


#: one colour per method in every figure of the book and of REPORT.md (the discrete and
#: the continuous family share a colour where they share a row of the paper's tables)
COLORS = {"kian": "C0", "ppo": "C1", "sac": "C1", "ppo_bc": "C2", "sac_bc": "C2",
          "kogun": "C3", "a2t": "C4", "bc": "C7", "kian_naive": "C5"}


def band(ax, x, mean, lo, hi, color=None, label=None, alpha=0.2, **line):
    """A mean curve and its interval as a shaded band (the interval is computed by the
    caller: :func:`kgrl_min.lab.stats.mean_curve` for runs over seeds); ``line`` goes to
    the curve's ``ax.plot`` (a marker, for a run of a few updates)."""
    ax.plot(x, mean, label=label, color=color, **line)
    ax.fill_between(x, lo, hi, alpha=alpha, color=color)


CAPTION_MARK = "<!-- kgrl-caption -->"


def show(fig, caption: str) -> None:
    """Show ``fig`` with its caption underneath (what it shows, and its budget or source).

    In a notebook the figure goes out as a PNG and the caption as a Markdown output that starts
    with ``CAPTION_MARK``; the book's build pairs the two into one captioned figure. Run as a
    script, the figure opens in a window (or is simply closed on a headless backend) and the
    caption is printed.
    """
    import matplotlib.pyplot as plt

    if not caption or not caption.strip():
        raise ValueError("a figure needs a caption that says what it shows and its budget/source")
    try:
        from IPython import get_ipython
        from IPython.display import Image, Markdown, display

        in_notebook = get_ipython() is not None and "IPKernelApp" in get_ipython().config
    except ImportError:
        in_notebook = False
    if in_notebook:
        # saved here, not by the inline backend, so that the PNG is exactly figsize x DPI
        # pixels (no "tight" bounding box that would widen it past the page)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=DPI)
        display(Image(data=buf.getvalue(), format="png"))
        display(Markdown(f"{CAPTION_MARK}\n{caption.strip()}"))
        plt.close(fig)
    else:
        print(f"[figure] {caption.strip()}")
        plt.show()


def finish(ax, own: bool, path=None):
    """The end of a function that draws on ``ax``, a caller's axes or, with ``own``, those
    of a figure of its own: that figure is saved to ``path`` and closed (returning the
    path), or returned; a caller's axes are handed back."""
    if not own:
        return ax
    if path is None:
        return ax.figure
    import matplotlib.pyplot as plt

    ax.figure.savefig(path)
    plt.close(ax.figure)
    return path
