"""``python -m kgrl_min.sweep run|status|report|verify``: the lab's runner
(:mod:`kgrl_min.lab.sweep`, where the commands are documented).

The runner is imported here as a module, never run as ``__main__``, so Ray pickles its
worker function by reference (``kgrl_min.lab.sweep._ray_task``), not by value."""
import sys

from kgrl_min.lab.sweep import main

if __name__ == "__main__":
    sys.exit(main())
