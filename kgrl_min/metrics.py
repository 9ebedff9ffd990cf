"""The metrics CSV both trainers write: one row per PPO update or per SAC logging interval."""
from __future__ import annotations

import csv
import os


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
            self._writer.writerow({k: row.get(k, "") for k in self.fields})
            self._fh.flush()

    def close(self) -> None:
        if self._fh:
            self._fh.close()
            self._fh = None
