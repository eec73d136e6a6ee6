import os
import sys

# MuJoCo chooses its OpenGL backend on first import: render headless (CI has no display) via EGL.
os.environ.setdefault("MUJOCO_GL", "egl")

from hypothesis import HealthCheck, settings

sys.path.insert(0, os.path.dirname(__file__))

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=40,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
