"""Shared test setup: off-screen rendering through EGL unless the user chose otherwise."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
