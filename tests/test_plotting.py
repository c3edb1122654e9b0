"""One plotting style: PNG at >= 150 dpi with an SVG beside it, byte-reproducible."""

from __future__ import annotations

import struct

from pipeline.plotting import DPI, pyplot, save_figure


def _figure():
    plt = pyplot()
    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [0, 1, 4])
    ax.set(xlabel="time [s]", ylabel="root bending moment [N m]")
    return fig


def _png_dpi(data: bytes) -> float:
    """Resolution from the PNG's pHYs chunk (pixels per metre)."""
    i = data.index(b"pHYs")
    ppm_x, _, _ = struct.unpack(">IIB", data[i + 4:i + 13])
    return ppm_x * 0.0254


def test_png_and_svg_are_written_reproducibly(tmp_path):
    save_figure(_figure(), tmp_path / "a.png")
    save_figure(_figure(), tmp_path / "b.png")
    png, svg = (tmp_path / "a.png").read_bytes(), (tmp_path / "a.svg").read_bytes()
    assert png.startswith(b"\x89PNG") and b"<svg" in svg
    assert DPI >= 150 and round(_png_dpi(png)) == DPI
    assert png == (tmp_path / "b.png").read_bytes() and svg == (tmp_path / "b.svg").read_bytes()
