"""``python -m flexctl`` runs the ``flexctl`` command line."""

from .cli import main

raise SystemExit(main())
