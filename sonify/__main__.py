"""``python -m sonify`` runs the command line, from any folder.

Why the check below: ``python -m`` puts the current folder first on ``sys.path``. Run from the
folder above a clone named ``sonify`` (or beside any folder of that name), Python imports that
folder as a namespace package ``sonify`` (no ``__init__``, no ``__version__``), while an editable
install's finder still supplies this file and the subpackages: the command would crash on the
half-imported package. So when ``sonify`` is a namespace package, the current folder is dropped
from ``sys.path`` and the installed package imported again before anything else runs.
"""

import os
import sys


def _shadowed() -> bool:
    """True when the imported ``sonify`` is a folder without ``__init__.py`` (a namespace package)."""
    return getattr(sys.modules.get("sonify"), "__file__", None) is None


def _import_installed() -> None:
    """Forget the shadowing folder: the current folder off ``sys.path``, every ``sonify`` module
    unloaded (none of them has run any code yet but this one), then the installed one imported."""
    import importlib

    here = os.path.realpath(os.getcwd())
    sys.path[:] = [p for p in sys.path if os.path.realpath(p or os.curdir) != here]
    for name in [n for n in sys.modules if n == "sonify" or n.startswith("sonify.")]:
        del sys.modules[name]
    importlib.invalidate_caches()
    import sonify  # noqa: F401  (the installed package, now that the folder no longer hides it)

    if _shadowed():
        sys.stderr.write(f"sonify: error: the folder {os.path.join(here, 'sonify')} hides the installed sonify "
                         "package; run from another folder, or use the sonify command\n")
        raise SystemExit(2)


if _shadowed():
    _import_installed()

from sonify.cli.main import main  # noqa: E402  (after the package is the installed one)

raise SystemExit(main())
