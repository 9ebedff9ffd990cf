"""The book's figure style: legible at the width the rendered page shows them.

The book's pages are at most ``PAGE_WIDTH_PX`` CSS pixels wide. A figure saved at ``DPI`` dots
per inch and at most ``MAX_FIG_WIDTH_IN`` inches wide is shown at its natural size, so a font of
``s`` points in matplotlib is ``s`` points on the page. Wider figures are scaled down by the
browser and their text shrinks with them: the book's browser test measures that scale and fails
when any text would fall below ``MIN_FONT_PT`` on the page.
"""
from __future__ import annotations

import matplotlib as mpl

DPI = 100
PAGE_WIDTH_PX = 720
MAX_FIG_WIDTH_IN = PAGE_WIDTH_PX / DPI  # 7.2 in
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
    try:  # the notebook's inline backend keeps its own dpi and bbox settings
        from matplotlib_inline.backend_inline import set_matplotlib_formats  # noqa: F401
        import matplotlib_inline.config as cfg

        cfg.InlineBackend.instance().rc.update({"figure.dpi": DPI})
        cfg.InlineBackend.instance().print_figure_kwargs = {"bbox_inches": None}
    except Exception:  # noqa: BLE001 - outside a notebook there is no inline backend
        pass


def width(fraction: float = 1.0) -> float:
    """A figure width in inches: ``fraction`` of the page's width."""
    if not 0 < fraction <= 1:
        raise ValueError(f"width fraction must be in (0, 1], got {fraction}")
    return MAX_FIG_WIDTH_IN * fraction
