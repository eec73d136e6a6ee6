import os

# MuJoCo chooses its OpenGL backend on first import: render headless (CI has no display) via EGL.
os.environ.setdefault("MUJOCO_GL", "egl")

from safenav_core.testing import load_hypothesis_profile

load_hypothesis_profile(max_examples=40)
