"""Figure files shared by every plot: the formats, the resolution, and saving that reproduces byte for byte."""

from __future__ import annotations

from pathlib import Path

from .errors import InputError

FORMATS = ("png", "svg", "pdf")
DEFAULT_FORMAT = "png"
# 300 dots per inch is what print journals ask of raster figures; SVG and PDF stay vectors and use
# it only for embedded images.
DEFAULT_DPI = 300
MIN_DPI, MAX_DPI = 50, 1200
# Style of every figure: one font size scale, no top and right spines, light grids.
STYLE = {
    "font.size": 8,
    "axes.titlesize": 9,
    "axes.labelsize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "font.monospace": ["DejaVu Sans Mono", "Bitstream Vera Sans Mono", "Courier New"],  # SVG text names them, then "monospace"
    "svg.hashsalt": "hotswarm",  # element ids from a fixed salt, not a random one: SVG output is reproducible
    "svg.fonttype": "none",  # text stays text in an SVG (searchable, editable), not outlines
    "pdf.fonttype": 42,  # TrueType in PDFs: editable text, and accepted by publishers that refuse Type 3
}


class FigureError(InputError):
    """A figure that cannot be written as asked: unknown format, a file name that contradicts it, a resolution out of range."""


def pyplot():
    """matplotlib.pyplot on the file-only Agg backend (no display is ever opened), with STYLE applied."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update(STYLE)
    return plt


def check_dpi(dpi: int) -> int:
    if not MIN_DPI <= dpi <= MAX_DPI:
        raise FigureError(f"dpi must be between {MIN_DPI} and {MAX_DPI}, got {dpi}")
    return dpi


def figure_format(path: str | Path, format: str | None = None) -> str:
    """The format to write `path` in: `format` when given, else the file's suffix, else png. A
    suffix naming another known format than `format`, or an unknown one, is a FigureError."""
    if format is not None and format not in FORMATS:
        raise FigureError(f"figure format must be one of {', '.join(FORMATS)}, got {format!r}")
    suffix = Path(path).suffix.lower().lstrip(".")
    if not suffix:
        return format or DEFAULT_FORMAT
    if suffix not in FORMATS:
        raise FigureError(f"{path}: a figure file ends in {', '.join('.' + f for f in FORMATS)}, not .{suffix}")
    if format is not None and suffix != format:
        raise FigureError(f"{path} ends in .{suffix} but the format asked for is {format}")
    return suffix


def figure_path(path: str | Path, format: str | None = None) -> Path:
    """`path` with its format's suffix (added when it has none), after the checks of figure_format."""
    path = Path(path)
    chosen = figure_format(path, format)
    return path if path.suffix else path.with_name(path.name + "." + chosen)


def save_figure(figure, path: str | Path, format: str | None = None, dpi: int = DEFAULT_DPI) -> Path:
    """Write `figure` to `path` (suffix added when missing) and close it. No timestamp goes into
    SVG or PDF metadata, so the same figure gives the same bytes."""
    import matplotlib.pyplot as plt

    path = figure_path(path, format)
    chosen = path.suffix.lstrip(".").lower()
    check_dpi(dpi)
    metadata = {"svg": {"Date": None}, "pdf": {"CreationDate": None, "ModDate": None}, "png": {}}[chosen]
    try:
        figure.savefig(path, format=chosen, dpi=dpi, metadata=metadata)
    finally:
        plt.close(figure)
    return path
