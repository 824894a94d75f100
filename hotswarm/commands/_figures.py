"""The --format and --dpi flags of every command that draws a figure."""

from __future__ import annotations

import argparse

from infrastructure.figures import DEFAULT_DPI, FORMATS, MAX_DPI, MIN_DPI, FigureError, check_dpi


def _dpi(text: str) -> int:
    try:
        return check_dpi(int(text))
    except ValueError as error:  # int() of the flag's text, or check_dpi's FigureError (a ValueError too)
        message = str(error) if isinstance(error, FigureError) else f"dpi must be a whole number, got {text!r}"
        raise argparse.ArgumentTypeError(message) from None


def add_figure_arguments(parser: argparse.ArgumentParser, default_format: str | None = None) -> None:
    """--format (default: the output file's suffix, else `default_format` or png) and --dpi."""
    where = "the output file's suffix, else png" if default_format is None else default_format
    parser.add_argument("--format", choices=FORMATS, default=default_format,
                        help=f"figure file format (default: {where}); svg and pdf are vector graphics")
    parser.add_argument("--dpi", type=_dpi, default=DEFAULT_DPI, metavar="N",
                        help=f"resolution in dots per inch, {MIN_DPI}..{MAX_DPI} (default {DEFAULT_DPI}; in svg and pdf "
                             "only embedded images use it)")
