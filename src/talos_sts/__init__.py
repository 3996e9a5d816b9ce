"""talos-sts: the pulling force that helps the TALOS humanoid stand up from a chair."""

from __future__ import annotations

import logging
import os
import sys

# MuJoCo picks its GL backend once, when it is first imported: default to EGL (off-screen, works
# on a CPU with Mesa) before any submodule imports mujoco. MuJoCo rejects egl off Linux. This is
# the one place the default is set; report.render reads the two facts recorded first (whether
# the user chose a backend, whether mujoco was imported before talos_sts) to explain failures.
MUJOCO_GL_WAS_SET = "MUJOCO_GL" in os.environ
MUJOCO_PREIMPORTED = "mujoco" in sys.modules
if sys.platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
