"""Pygame plumbing shared by the renderer and the replay: a quiet import and cached text.

======================= =========================================================================
name                    what it does
======================= =========================================================================
:func:`import_pygame`   imports pygame without its banner (``headless``: SDL's dummy video driver
                        and fonts ready), or says how to install it
:class:`TextCache`      the default font at :data:`~formation_env.viz.style.FONT_PX` and
                        :data:`~formation_env.viz.style.SMALL_FONT_PX` px, and text surfaces
                        rendered with it, cached by (text, colour, size)
======================= =========================================================================
"""

from __future__ import annotations

import os
from types import ModuleType
from typing import TYPE_CHECKING

from formation_env.viz.style import FONT_PX, SMALL_FONT_PX, TEXT_COLOR, Color

if TYPE_CHECKING:
    import pygame

__all__ = ["TextCache", "import_pygame"]


def import_pygame(*, headless: bool = False) -> ModuleType:
    """Import pygame quietly (``headless``: with SDL's dummy video driver and fonts ready), or
    explain how to install it."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    if headless:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    try:
        import pygame
        import pygame.gfxdraw
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError(
            "drawing needs pygame: pip install 'formation-env[render]' (or pip install pygame)"
        ) from exc
    if headless and not pygame.font.get_init():
        pygame.font.init()
    return pygame


class TextCache:
    """Text surfaces of pygame's default font, cached by content.

    Args:
        pg: the pygame module (fonts initialised).
        antialias: smooth glyph edges (the renderer) or flat colours only (the palettized replay).
        max_size: the cache is emptied when it holds this many surfaces.
    """

    def __init__(self, pg: ModuleType, *, antialias: bool, max_size: int) -> None:
        self.font = pg.font.Font(None, FONT_PX)
        self.small_font = pg.font.Font(None, SMALL_FONT_PX)
        self.antialias = bool(antialias)
        self.max_size = int(max_size)
        self._cache: dict[tuple[str, Color, bool], pygame.Surface] = {}

    def __call__(self, text: str, color: Color = TEXT_COLOR, small: bool = False) -> pygame.Surface:
        """``text`` rendered in ``color`` (small font if ``small``), from the cache when seen before."""
        key = (text, color, small)
        surface = self._cache.get(key)
        if surface is None:
            if len(self._cache) >= self.max_size:
                self._cache.clear()
            font = self.small_font if small else self.font
            surface = font.render(text, self.antialias, color)
            self._cache[key] = surface
        return surface
