"""Figure files: the format follows the flag or the suffix, resolution reaches the pixels, the bytes reproduce, bad values are InputErrors."""

import pytest

from infrastructure.errors import InputError
from infrastructure.figures import DEFAULT_DPI, FigureError, figure_format, figure_path, pyplot, save_figure


def _figure():
    plt = pyplot()
    figure, axis = plt.subplots(figsize=(2, 1))
    axis.plot([0, 1], [0, 1], label="a line")
    axis.legend()
    return figure


@pytest.mark.parametrize("format", ["png", "svg", "pdf"])
def test_each_format_writes_a_valid_file(tmp_path, figures, format):
    written = save_figure(_figure(), tmp_path / f"f.{format}")
    assert written == tmp_path / f"f.{format}"
    figures.assert_file(written, format)


def test_the_format_flag_adds_a_missing_suffix_and_the_suffix_decides_otherwise(tmp_path, figures):
    assert figure_path(tmp_path / "f", "pdf") == tmp_path / "f.pdf"
    assert figure_path(tmp_path / "f") == tmp_path / "f.png"
    assert figure_format(tmp_path / "f.SVG") == "svg"
    figures.assert_file(save_figure(_figure(), tmp_path / "g", "svg"), "svg")


@pytest.mark.parametrize("path, format, complaint", [
    ("f.png", "pdf", "ends in .png but the format asked for is pdf"),
    ("f.jpg", None, "not .jpg"),
    ("f", "gif", "must be one of png, svg, pdf"),
])
def test_contradictory_or_unknown_formats_are_input_errors(tmp_path, path, format, complaint):
    with pytest.raises(FigureError, match=complaint) as caught:
        figure_path(tmp_path / path, format)
    assert isinstance(caught.value, InputError)


def test_png_pixels_scale_with_dpi(tmp_path, figures):
    low = figures.png_size(save_figure(_figure(), tmp_path / "low.png", dpi=100))
    high = figures.png_size(save_figure(_figure(), tmp_path / "high.png", dpi=200))
    assert low == (200, 100) and high == (400, 200)
    assert figures.png_size(save_figure(_figure(), tmp_path / "default.png")) == (2 * DEFAULT_DPI, DEFAULT_DPI)


@pytest.mark.parametrize("dpi", [10, 5000])
def test_a_resolution_out_of_range_is_refused(tmp_path, dpi):
    with pytest.raises(FigureError, match="dpi must be between"):
        save_figure(_figure(), tmp_path / "f.png", dpi=dpi)
    assert not (tmp_path / "f.png").exists()


@pytest.mark.parametrize("format", ["png", "svg", "pdf"])
def test_the_same_figure_gives_the_same_bytes(tmp_path, figures, format):
    first = save_figure(_figure(), tmp_path / f"one.{format}").read_bytes()
    assert first == save_figure(_figure(), tmp_path / f"two.{format}").read_bytes()
    assert "a line" in figures.svg_text(save_figure(_figure(), tmp_path / "three.svg"))
