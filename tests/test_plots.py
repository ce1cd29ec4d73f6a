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


def test_book_extension_writes_the_png_description_as_alt_text(tmp_path):
    """imuvib.book (a Sphinx extension of the book) gives an image without alt text the Description its PNG holds,
    and leaves an image with its own alt text, or a PNG without a description, alone."""
    import subprocess
    import sys

    src = tmp_path / "src"
    src.mkdir()
    fig = matplotlib.pyplot.figure(figsize=(2, 1))
    fig.savefig(src / "a.png", metadata={"Description": "a test figure. Panels: x against t"})
    fig.savefig(src / "b.png")
    matplotlib.pyplot.close(fig)
    (src / "conf.py").write_text('extensions = ["imuvib.book"]\n')
    (src / "index.rst").write_text("T\n=\n\n.. image:: a.png\n\n.. image:: b.png\n\n.. image:: a.png\n   :alt: given\n")
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-q", "-W", "-b", "html", str(src), str(tmp_path / "out")],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    page = (tmp_path / "out" / "index.html").read_text()
    assert 'alt="a test figure. Panels: x against t"' in page
    assert 'alt="_images/b.png"' in page and 'alt="given"' in page
