"""new_figure and save: equal-aspect panels of the size asked for; files at 150 dpi, a PDF only when asked,
PostScript without its date, the figure closed."""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from lmslam.plots import style


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) in pixels, from the PNG's IHDR chunk."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_new_figure_gives_equal_aspect_panels_row_by_row_each_of_the_size_asked() -> None:
    fig, axes = style.new_figure(ncols=3, width=2.0, height=1.5, nrows=2)
    assert axes.shape == (6,) and list(axes) == fig.axes
    assert tuple(fig.get_size_inches()) == pytest.approx((6.0, 3.0))
    assert all(ax.get_aspect() == 1.0 for ax in axes)
    assert axes[2].get_position().y0 > axes[3].get_position().y0  # the first row on top
    plt.close(fig)


def test_save_writes_a_png_at_150_dpi_and_a_pdf_beside_it_only_when_asked(tmp_path: Path) -> None:
    for name, pdf in (("plain", False), ("paper", True)):
        fig, (ax,) = style.new_figure(width=4.0, height=2.0)
        ax.plot([0, 1], [0, 1])
        style.save(fig, str(tmp_path / f"{name}.png"), pdf=pdf)
        assert png_size(tmp_path / f"{name}.png") == (600, 300)
        assert (tmp_path / f"{name}.pdf").is_file() == pdf
    assert (tmp_path / "paper.pdf").read_bytes().startswith(b"%PDF")


def test_save_closes_the_figure(tmp_path: Path) -> None:
    fig, _ = style.new_figure()
    style.save(fig, str(tmp_path / "f.png"))
    assert fig.number not in plt.get_fignums()  # a long run plotting many figures does not pile them up


def test_save_keeps_the_share_of_the_height_asked_free_below_the_axes(tmp_path: Path) -> None:
    fig, (ax,) = style.new_figure(width=4.0, height=4.0)
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("x [m]")
    style.save(fig, str(tmp_path / "f.png"), bottom=0.3)
    assert ax.get_position().y0 > 0.3


def test_a_ps_file_of_the_same_figure_has_the_same_bytes_at_another_time(tmp_path: Path, monkeypatch) -> None:
    for run, date in (("a", "1000000000"), ("b", "2000000000")):
        monkeypatch.setenv("SOURCE_DATE_EPOCH", date)
        (tmp_path / run).mkdir()
        fig, (ax,) = style.new_figure()
        ax.plot(np.arange(3.0), np.arange(3.0) ** 2)
        style.save(fig, str(tmp_path / run / "f.ps"))
    first, second = ((tmp_path / run / "f.ps").read_bytes() for run in "ab")
    assert first.startswith(b"%!PS") and b"%%CreationDate" not in first
    assert first == second
