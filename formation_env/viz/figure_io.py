"""Writing matplotlib figures as small PNG files.

======================== ==========================================================================
name                     what it does
======================== ==========================================================================
:func:`figure_png_bytes` one Agg draw at :data:`DPI`, reduced to a :data:`PNG_COLORS`-colour
                         adaptive palette (octree, no dithering: saturated line colours survive
                         and anti-aliased edges collapse to few shades, so files are ~4x smaller
                         than RGB), PNG bytes with PIL ``optimize=True``
:func:`save_figure`      those bytes written atomically (a temporary file in the target
                         directory, fsync, then ``os.replace``), parent directories created
======================== ==========================================================================
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from formation_env.util.atomic import write_bytes_atomic
from formation_env.viz.style import FIGURE_DPI

__all__ = ["DPI", "PNG_COLORS", "figure_png_bytes", "save_figure"]

#: Resolution of the written PNGs, dots per inch (:data:`formation_env.viz.style.FIGURE_DPI`).
DPI = FIGURE_DPI
#: Palette size of the written PNGs (None: full RGB).
PNG_COLORS: int | None = 32


def figure_png_bytes(fig: Figure, *, dpi: int = DPI, colors: int | None = PNG_COLORS) -> bytes:
    """Render ``fig`` (one Agg draw at ``dpi``) and encode it as PNG bytes.

    With ``colors`` (default :data:`PNG_COLORS`) the RGB image is reduced to an adaptive
    palette of that many colours (octree, no dithering): line plots look the same and the
    file is ~4x smaller (median cut, tried before, dulls saturated colours at 32 colours). ``colors=None`` keeps 24-bit RGB. PIL ``optimize=True`` either way.
    """
    from PIL import Image  # matplotlib depends on Pillow

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    if fig.dpi != dpi:
        fig.set_dpi(dpi)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    image = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
    if colors is not None:
        image = image.quantize(colors=int(colors), method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    buf = io.BytesIO()
    image.save(buf, format="png", optimize=True, dpi=(dpi, dpi))
    return buf.getvalue()


def save_figure(
    fig: Figure, path: str | os.PathLike[str], *, dpi: int = DPI, colors: int | None = PNG_COLORS
) -> Path:
    """Write ``fig`` as a PNG to ``path`` atomically (see :func:`figure_png_bytes`); return the path.

    The PNG is encoded in memory, written to a temporary file in the target directory, fsync'ed
    and renamed over ``path`` (``os.replace``); parent directories are created. On any error the
    temporary file is removed and ``path`` is untouched.
    """
    return write_bytes_atomic(Path(path), figure_png_bytes(fig, dpi=dpi, colors=colors))
