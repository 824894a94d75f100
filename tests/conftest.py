"""Checks of figure files shared by the tests of every plot: format by magic bytes or SVG parsing, PNG size, SVG text."""

import struct
import xml.etree.ElementTree as ElementTree
from types import SimpleNamespace

import pytest

MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-"}
SVG = "{http://www.w3.org/2000/svg}"


def png_size(path) -> tuple[int, int]:
    """Width and height in pixels, from a PNG's IHDR chunk."""
    data = path.read_bytes()
    assert data[:8] == MAGIC["png"] and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def assert_figure_file(path, format: str) -> None:
    """The file is a well-formed figure of `format`: PNG and PDF by their magic bytes, SVG by parsing it."""
    if format == "svg":
        assert ElementTree.parse(path).getroot().tag == SVG + "svg"
    else:
        assert path.read_bytes().startswith(MAGIC[format])


def svg_text(path) -> str:
    """Every text element of an SVG, one a line: legends, titles and labels (figures keep SVG text as text)."""
    root = ElementTree.parse(path).getroot()
    return "\n".join("".join(element.itertext()) for element in root.iter(SVG + "text"))


@pytest.fixture(scope="session")
def figures() -> SimpleNamespace:
    """The helpers above, for test modules (importlib mode: conftest cannot be imported by name)."""
    return SimpleNamespace(png_size=png_size, assert_file=assert_figure_file, svg_text=svg_text)
