"""talos-sts: the pulling force that helps the TALOS humanoid stand up from a chair."""

from __future__ import annotations

import logging
import os
import sys

# MuJoCo picks its GL backend once, when it is first imported: default to EGL (off-screen, works
# on a CPU with Mesa) before any submodule imports mujoco. MuJoCo rejects egl off Linux.
if sys.platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
