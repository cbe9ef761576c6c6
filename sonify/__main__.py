"""``python -m sonify`` runs the command line."""

from sonify.cli import main

raise SystemExit(main())
