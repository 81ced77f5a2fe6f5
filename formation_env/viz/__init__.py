"""Pictures: the one-frame renderer of ``env.render()``, figures and animations of recordings.

======================  =====================================================================
module                  contents
======================  =====================================================================
``viz.render``          :class:`Renderer`: one frame of a world (pygame, optional)
``viz.plots``           per-robot error and velocity figures, trajectories (matplotlib)
``viz.animation``       GIF/MP4 of a recording (pygame, optional ffmpeg)
``viz.scan_plot``       one robot's scan, from above and as readings (matplotlib)
======================  =====================================================================

Needs the ``render`` extra (pygame, matplotlib, imageio); importing this package alone imports
none of them. Imports :mod:`formation_env.analysis`, :mod:`formation_env.sensors` and
:mod:`formation_env.sim`.
"""
