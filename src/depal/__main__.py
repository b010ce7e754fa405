"""``python -m depal``: the ``depal`` command."""

from depal.cli import main

raise SystemExit(main())
