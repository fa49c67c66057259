"""``python -m usvtrack`` is the ``usvtrack`` command."""

import sys

from .cli import main

sys.exit(main())
