"""rfl: residual feedback learning for contact-rich manipulation (Ranjbar et al., IROS 2021)."""

from __future__ import annotations

import os

# Headless rendering by default (CPU machines and clusters have no display): MuJoCo and
# dm_control pick their OpenGL backend when first imported, so this must come first.
# Set MUJOCO_GL=glfw yourself for an on-screen viewer.
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
# Mesa's software rasteriser (llvmpipe) renders a small frame faster and with less CPU in
# the calling thread than on its worker threads, and gives the same pixels
# (rfl.benchmarks.render_threads). Read when the EGL display is created, so also first.
os.environ.setdefault("LP_NUM_THREADS", "0")

__version__ = "0.1.0"
