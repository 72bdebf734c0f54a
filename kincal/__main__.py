"""``python -m kincal``: the same as the ``kincal`` command."""

from __future__ import annotations

import sys

from kincal.commands.cli import main

if __name__ == "__main__":
    sys.exit(main())
