"""``python -m talos_sts.cli``: the same as the ``talos-sts`` command."""

import sys

from talos_sts.cli import main

sys.exit(main())
