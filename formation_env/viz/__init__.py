"""Pictures: the one-frame renderer of ``env.render()``, figures and animations of recordings.

========================== ==================================================================
module                     contents
========================== ==================================================================
``viz.style``              every colour, the edge-error colour ramps, palettes, grid spacing,
                           figure sizes, line widths and font sizes, the agent / scripted
                           vocabulary and the robot order of figures
``viz.render``             :class:`Renderer`: one frame of a world (pygame, optional)
``viz.view``               the renderer's view box and world-to-pixel mapping
``viz.walls``              arena walls and obstacles drawn with pygame (renderer and replay)
``viz.pygame_support``     quiet pygame import, cached text surfaces
``viz.plots``              per-robot error and velocity figures; ``plot_all`` (matplotlib)
``viz.trajectories``       the trajectories figure (matplotlib)
``viz.neighbor_match``     which true robot each perceived neighbour is (for figure labels)
``viz.figure_io``          figures to small PNG files, written atomically
``viz.animation``          GIF/MP4 of a recording (pygame, optional ffmpeg)
``viz.scan_plot``          one robot's scan, from above and as readings (matplotlib)
========================== ==================================================================

Needs the ``render`` extra (pygame, matplotlib, imageio); importing this package alone imports
none of them. Imports :mod:`formation_env.analysis`, :mod:`formation_env.sensors`,
:mod:`formation_env.sim` (robot labels from :mod:`formation_env.sim.ids`) and
:mod:`formation_env.util`.
"""
