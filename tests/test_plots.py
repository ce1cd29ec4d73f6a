"""imuvib.plots: figures at the book's column width (never drawn wider and shrunk), titles wrapped inside it, and
an alt text that says what a figure shows."""

import io

import matplotlib

matplotlib.use("Agg")

import pytest
from PIL import Image

import imuvib.plots as ip


def _png_width(fig) -> int:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")       # as the notebook's inline backend renders it
    return Image.open(buf).size[0]


@pytest.mark.parametrize("ncols, width", [(1, None), (2, 10.0), (4, 13.0), (3, 6.0)])
def test_figures_fit_the_column(ncols, width):
    title = "a long figure title that would run past the right edge of a figure of the column's width " * 2
    fig, axes = ip.subplots(1, ncols, title=title, width=width)
    assert fig.get_figwidth() <= ip.COLUMN_WIDTH_IN
    if width is not None and width < ip.COLUMN_WIDTH_IN:
        assert fig.get_figwidth() == width                       # narrower requests are kept
    assert _png_width(fig) <= 772                                # the rendered book's text column [px]
    matplotlib.pyplot.close(fig)


def test_alt_text_says_what_the_figure_shows():
    fig, axes = ip.subplots(2, 1, title="static: 1.3 h at rest")
    ip.label(axes[0], "time [s]", "angular rate [°/s]", "gyroscopes")
    ip.label(axes[1], "time [s]", "specific force [m/s²]")
    assert ip.alt_text(fig) == ("static: 1.3 h at rest. Panels: gyroscopes: angular rate [°/s] against time [s]; "
                                "specific force [m/s²] against time [s]")
    assert ip.alt_text(matplotlib.pyplot.figure()) == "Figure"
    matplotlib.pyplot.close("all")
