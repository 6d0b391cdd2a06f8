"""Fast offscreen rendering of one camera.

On CPU machines use ``MUJOCO_GL=egl`` (Mesa). Shadows, reflections and skybox are off: with
them a 84x84 frame costs about two orders of magnitude more. Each renderer's offscreen
buffer has the frame's own size, not the model's ``offwidth`` x ``offheight`` (640x480):
the same pixels at about 1.06x less CPU time a frame with Mesa's llvmpipe
(``render_frame_buffer_ratio`` of ``python -m rfl.bench --only render``).
"""

from __future__ import annotations

import mujoco
import numpy as np

FAST_RENDER_FLAGS_OFF = (
    mujoco.mjtRndFlag.mjRND_SHADOW,
    mujoco.mjtRndFlag.mjRND_REFLECTION,
    mujoco.mjtRndFlag.mjRND_SKYBOX,
)


class CameraRenderer:
    """Renders RGB frames of one named camera of a dm_control ``Physics``.

    Args:
        physics: the environment's physics.
        camera: the camera's full name, e.g. ``"panda/peg/hand_camera"``.
        size_px: the image's side for a square image, or (height, width), px.
        frame_sized_buffer: give the offscreen buffer the frame's size (the default) or
            keep the model's ``offwidth`` x ``offheight`` (to compare; the same pixels).
    """

    def __init__(
        self,
        physics,
        camera: str,
        size_px: int | tuple[int, int] = 84,
        frame_sized_buffer: bool = True,
    ) -> None:
        height, width = (size_px, size_px) if isinstance(size_px, int) else size_px
        self._model = physics.model.ptr
        self._data = physics.data.ptr
        self._camera_id = self._model.camera(camera).id
        buffer = self._model.vis.global_
        model_buffer = (buffer.offwidth, buffer.offheight)
        if frame_sized_buffer:  # read once, when the renderer makes its OpenGL context
            buffer.offwidth, buffer.offheight = width, height
        try:
            self._renderer = mujoco.Renderer(self._model, height, width)
        finally:
            buffer.offwidth, buffer.offheight = model_buffer
        for flag in FAST_RENDER_FLAGS_OFF:
            self._renderer.scene.flags[flag] = 0
        self._frame = np.empty((height, width, 3), np.uint8)

    def render(self) -> np.ndarray:
        """The current frame, shape (height, width, 3), uint8 RGB. Reused between calls."""
        self._renderer.update_scene(self._data, camera=self._camera_id)
        self._renderer.render(out=self._frame)
        return self._frame

    def close(self) -> None:
        self._renderer.close()
