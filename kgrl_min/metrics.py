"""The metrics CSV both trainers write: one row per PPO update or per SAC logging interval."""
from __future__ import annotations

import csv
import json
import math
import numbers
import os

#: significant digits kept for a float: the curves need far fewer, and a full repr (17
#: digits) made metrics.csv about twice the size (results/ must stay under 50 MB)
DIGITS = 6


def cell(value):
    """A value as written: floats to ``DIGITS`` significant digits, the rest unchanged."""
    real = isinstance(value, numbers.Real) and not isinstance(value, numbers.Integral)
    if real and math.isfinite(value):
        return format(value, f".{DIGITS}g")
    return value


def finite(value):
    """``value`` with every NaN or infinite float (in lists and dicts too) replaced by None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


def json_line(value) -> str:
    """Strict JSON (NaN is no JSON value: a parser other than Python's refuses it), with
    ``null`` where a number is not finite, e.g. a mean return before any episode ended."""
    return json.dumps(finite(value), allow_nan=False)


class MetricsCSV:
    """Append rows to ``path`` (flushed each row, so a crashed run keeps its curve); with
    ``path=None`` it only discards them, so trainers need no special case."""

    def __init__(self, path: str | os.PathLike | None, fields: list[str]):
        self.fields = fields
        self._fh = open(path, "w", newline="") if path is not None else None
        if self._fh:
            self._writer = csv.DictWriter(self._fh, fieldnames=fields)
            self._writer.writeheader()

    def write(self, row: dict) -> None:
        if self._fh:
            self._writer.writerow({k: cell(row.get(k, "")) for k in self.fields})
            self._fh.flush()

    def close(self) -> None:
        if self._fh:
            self._fh.close()
            self._fh = None
