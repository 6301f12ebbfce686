"""Headless rendering of a simulated run to an animated GIF (MuJoCo offscreen renderer).

Works where an OpenGL platform is available: ``MUJOCO_GL=egl`` (what
``scripts/env.sh`` and the tests set when no display exists; MuJoCo reads it
when first imported) or ``osmesa`` with the Debian packages.
Where none is, :class:`RenderUnavailable` explains why instead of a crash.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


class RenderUnavailable(RuntimeError):
    """No OpenGL context could be created for offscreen rendering."""


def _default_gl() -> None:
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"


class VideoRecorder:
    """Captures frames at ``fps`` of simulated time from a tracking camera."""

    def __init__(self, model, width: int = 480, height: int = 360, fps: float = 30.0, track_body: int = 1):
        _default_gl()
        import mujoco

        try:
            self.renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # no EGL/OSMesa/display
            raise RenderUnavailable(
                f"offscreen rendering is not available here ({exc}); install an OpenGL platform "
                "(e.g. Debian's libegl1 or libosmesa6) and set MUJOCO_GL=egl or osmesa") from exc
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.trackbodyid = track_body
        self.camera.distance, self.camera.elevation, self.camera.azimuth = 1.6, -15.0, 135.0
        self.period = 1.0 / fps
        self.fps = fps
        self.frames: list[np.ndarray] = []
        self._next = 0.0

    def maybe_capture(self, data) -> None:
        if data.time + 1e-9 >= self._next:
            self.renderer.update_scene(data, self.camera)
            self.frames.append(self.renderer.render().copy())
            self._next += self.period

    def save_gif(self, path: str | Path) -> Path:
        from PIL import Image

        if not self.frames:
            raise ValueError("no frames captured")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        images = [Image.fromarray(f) for f in self.frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / self.fps), loop=0)
        return path

    def close(self) -> None:
        self.renderer.close()
