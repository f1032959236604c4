"""Headless rendering of comparison videos, one module per idea.

- :mod:`~mjosc.render.gl`: the OpenGL backend choice (before mujoco loads its rendering);
- :mod:`~mjosc.render.options`: the video options and their one check (no mujoco);
- :mod:`~mjosc.render.colours`: the colours the view, the legend and the panel share;
- :mod:`~mjosc.render.scene`: :class:`RunRenderer` (robot, twin ghost, paths, goal) and the cameras;
- :mod:`~mjosc.render.overlay`: the title bar with its clock, and the legend;
- :mod:`~mjosc.render.panel`: the side panel (|x(t)| and the MuJoCo-twin distance);
- :mod:`~mjosc.render.video`: :func:`render_run` and the MP4 and GIF writers.

Importing this package imports neither mujoco nor matplotlib (``import mjosc`` chooses the GL
backend through :mod:`mjosc.render.gl` before anything loads mujoco's rendering); the names
below load on first use.
"""

from mjosc._lazy import lazy_exports as _lazy_exports

_LAZY = {
    "RunRenderer": "mjosc.render.scene",
    "fit_camera": "mjosc.render.scene",
    "GoalFramingCamera": "mjosc.render.scene",
    "render_run": "mjosc.render.video",
    "PaletteGifWriter": "mjosc.render.video",
    "BrockettNormPanel": "mjosc.render.panel",
    "check_video_options": "mjosc.render.options",
    "VideoOptions": "mjosc.render.options",
}


__getattr__, __dir__ = _lazy_exports(__name__, _LAZY)

__all__ = sorted(_LAZY)
