"""``python -m kgrl_min.train``: train one agent into a run folder.

The command line lives in :mod:`kgrl_min.cli.train` (its flags in
:mod:`kgrl_min.cli.flags`, the run folder and resume in :mod:`kgrl_min.cli.run_folder`);
this module is its entry point, kept so that ``python -m kgrl_min.train`` and every
stored command keep working.
"""

import sys

from .cli.train import main

if __name__ == "__main__":
    sys.exit(main())
