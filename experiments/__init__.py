"""Runnable studies: ``python -m experiments.<name> [--quick] [--out DIR]``.

Each writes ``DIR/<name>/summary.json`` (our figures beside the paper's), ``report.md`` and PNG figures.
"""
