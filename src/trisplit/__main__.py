"""``python -m trisplit``: the same as the ``trisplit`` command."""

import sys

from trisplit.cli.main import main

__all__: list[str] = []

sys.exit(main())
