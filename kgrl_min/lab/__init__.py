"""The reproduction lab: the paper's experiments as data, the sweep that runs them
through the command line, and the report that reads the stored runs back.

Inside, a module imports only those before it in this list (ARCHITECTURE.md draws the
whole package): ``grid``, ``paper``, ``experiments``, ``verdicts``, ``stats``, ``runs``,
``steps``, ``cost``, ``figures``, ``tables``, ``paper_claims``, ``incremental``,
``fidelity``, ``fetch``, ``benchmarks``, ``report``, ``readme_blocks``, ``findings``,
``verify``, ``sweep``; ``weights`` reads ``paper`` and ``experiments`` only.
"""
