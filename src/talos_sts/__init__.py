"""talos-sts: the pulling force that helps the TALOS humanoid stand up from a chair."""

from __future__ import annotations

import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
