"""``python -m depal.cli``: the ``depal`` command."""

from depal.cli import main

raise SystemExit(main())
