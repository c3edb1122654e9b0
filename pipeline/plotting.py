"""One plotting style for every stage: sizes, fonts, resolution, and PNG + SVG output.

Every figure of the pipeline is made with :func:`pyplot` (matplotlib's Agg backend with :data:`STYLE`) and
written with :func:`save_figure`: a PNG at :data:`DPI` dots per inch (what the report embeds) and an SVG beside it
(same name, ``.svg``: vector, for papers and slides), both atomically and byte-reproducible (no time stamps,
fixed SVG ids). Figure sizes: :data:`SINGLE` (one panel), :data:`WIDE` (panels side by side), :data:`TALL`
(stacked panels), in inches. Axis labels are words with units in brackets, e.g. ``"frequency [Hz]"``.
"""

from __future__ import annotations

from pathlib import Path

DPI = 150
SINGLE = (6.4, 4.0)
WIDE = (10.0, 4.0)
TALL = (7.0, 8.0)
STYLE = {
    "figure.dpi": DPI, "savefig.dpi": DPI, "figure.figsize": SINGLE, "figure.constrained_layout.use": False,
    "font.family": "DejaVu Sans", "font.size": 9.0, "axes.titlesize": 10.0, "axes.labelsize": 9.0,
    "legend.fontsize": 8.0, "xtick.labelsize": 8.0, "ytick.labelsize": 8.0, "figure.titlesize": 11.0,
    "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.6, "lines.linewidth": 1.3,
    "axes.spines.top": False, "axes.spines.right": False, "legend.frameon": False,
    "svg.hashsalt": "gla-pipeline", "svg.fonttype": "path", "image.cmap": "viridis",
}
#: Metadata that would differ between runs (creation date) is left out, so equal figures give equal bytes.
_PNG_METADATA = {"Software": None}
_SVG_METADATA = {"Date": None, "Creator": None}


def pyplot():
    """``matplotlib.pyplot`` with the Agg backend (stages run without a display) and the project's style."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    matplotlib.rcParams.update(STYLE)
    return plt


def save_figure(fig, path: str | Path, svg: bool = True, tight: bool = True) -> Path:
    """Write ``fig`` to ``path`` (PNG, :data:`DPI`) and, with ``svg``, to ``path`` with suffix ``.svg``;
    atomically; closes the figure. Returns ``path``."""
    from pipeline.io.atomic import atomic_path

    path = Path(path)
    options = {"bbox_inches": "tight"} if tight else {}
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png", metadata=_PNG_METADATA, **options)
    if svg:
        with atomic_path(path.with_suffix(".svg")) as tmp:
            fig.savefig(tmp, format="svg", metadata=_SVG_METADATA, **options)
    pyplot().close(fig)
    return path
