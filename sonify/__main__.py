"""``python -m sonify`` runs the command line."""

from sonify.cli.main import main

raise SystemExit(main())
