"""Entry point of ``python -m forcepos.report`` (the same as ``python -m forcepos report``)."""

import sys

from .cli import main

__all__: list[str] = []

sys.exit(main())
