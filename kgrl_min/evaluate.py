"""``python -m kgrl_min.evaluate``: a trained agent on fresh episodes of a task.

The command line lives in :mod:`kgrl_min.cli.evaluate`, the evaluation itself in
:mod:`kgrl_min.evaluation`; this module is the entry point, kept so that
``python -m kgrl_min.evaluate`` and every stored command keep working.
"""

import sys

from .cli.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
