"""The typed row decoder: every value read from a project is checked here, where it is read.

A project file can be edited by other programs. A value of the wrong type, a BLOB of the wrong
length, JSON that does not parse or a non-finite time raises CorruptRow, "corrupt project P:
table T, row R, column C: why" (the Project adds P), instead of an error deep in the caller.
"""
from __future__ import annotations

import json
import math
import sqlite3
from typing import Any, Iterator

import numpy as np

from ..checks import MAX_FRAMES, MAX_TIME_S, rate_problem, time_problem
from ..errors import ProjectError


class CorruptRow(ProjectError):
    """A row of the project file holds a value VisemeLab never writes there."""

    def __init__(self, table: str, row: Any, column: str, reason: str, path: Any = None):
        self.table, self.row, self.column, self.reason, self.path = table, row, column, reason, path
        where = f"table {table}, row {row}, column {column}"
        super().__init__(f"corrupt project {path if path is not None else '?'}: {where}: {reason}. "
                         "Restore it from a backup; VisemeLab did not change it.")

    def with_path(self, path: Any) -> "CorruptRow":
        return CorruptRow(self.table, self.row, self.column, self.reason, path)


def _key(values: tuple) -> str:
    return repr(values[0]) if len(values) == 1 else "(" + ", ".join(map(repr, values)) + ")"


class Row:
    """One row read from `table`, named by its key columns; typed getters check each value."""

    __slots__ = ("table", "key", "values")

    def __init__(self, table: str, key: str, values: dict[str, Any]):
        self.table, self.key, self.values = table, key, values

    def fail(self, column: str, reason: str) -> CorruptRow:
        return CorruptRow(self.table, self.key, column, reason)

    def _get(self, column: str, nullable: bool) -> Any:
        v = self.values[column]
        if v is None and not nullable:
            raise self.fail(column, "is empty (NULL)")
        return v

    def text(self, column: str, nullable: bool = False) -> str | None:
        v = self._get(column, nullable)
        if v is not None and not isinstance(v, str):
            raise self.fail(column, f"holds {type(v).__name__} where text belongs")
        return v

    def int(self, column: str, lo: int = 0, hi: int = MAX_FRAMES, nullable: bool = False
            ) -> int | None:
        v = self._get(column, nullable)
        if v is None:
            return None
        if not isinstance(v, int) or isinstance(v, bool):
            raise self.fail(column, f"holds {type(v).__name__} {_brief(v)} where a whole number "
                                    "belongs")
        if not lo <= v <= hi:
            raise self.fail(column, f"{v} is out of range ({lo} to {hi})")
        return v

    def real(self, column: str, nullable: bool = False) -> float | None:
        v = self._get(column, nullable)
        if v is None:
            return None
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            raise self.fail(column, f"holds {type(v).__name__} {_brief(v)} where a number belongs")
        if not math.isfinite(v):
            raise self.fail(column, f"holds the non-finite number {v!r}")
        return float(v)

    def time(self, column: str, nullable: bool = False) -> float | None:
        """A time in seconds: finite, not negative, not absurd (NULL allowed if nullable)."""
        v = self._get(column, nullable)
        if v is None:
            return None
        if (why := time_problem(v)) is not None:
            raise self.fail(column, why)
        return float(v)

    def rate(self, column: str) -> float:
        v = self.real(column)
        if (why := rate_problem(v)) is not None:
            raise self.fail(column, why.replace("the sample times give a frame rate of ", ""))
        return v

    def blob(self, column: str, n_bytes: int) -> bytes:
        v = self._get(column, False)
        if not isinstance(v, bytes):
            raise self.fail(column, f"holds {type(v).__name__} where binary data belongs")
        if len(v) != n_bytes:
            raise self.fail(column, f"holds {len(v)} bytes where its shape needs {n_bytes}")
        return v

    def json(self, column: str, kind: type = list) -> Any:
        text = self.text(column)
        try:
            value = json.loads(text)
        except (ValueError, RecursionError) as exc:
            raise self.fail(column, f"is not JSON ({str(exc)[:80]})") from None
        if not isinstance(value, kind):
            raise self.fail(column, f"holds a JSON {type(value).__name__} where a "
                                    f"{kind.__name__} belongs")
        return value

    def names(self, column: str) -> tuple[str, ...]:
        """A JSON list of distinct non-empty strings (channel names)."""
        value = self.json(column, list)
        if not all(isinstance(v, str) and v for v in value) or len(set(value)) != len(value):
            raise self.fail(column, "is not a list of distinct names")
        return tuple(value)


def _brief(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:40] + "..."


def rows(con: sqlite3.Connection, table: str, sql: str, params: tuple = (),
         key: tuple[str, ...] = ("rowid",)) -> Iterator[Row]:
    """The rows of a query on `table` as Rows named by the `key` columns (which it selects)."""
    cur = con.execute(sql, params)
    names = [d[0] for d in cur.description]
    idx = [names.index(k) for k in key]
    found = cur.fetchall()   # all at once: a bad row raising mid-loop must not leave SQL running
    cur.close()
    for values in found:
        yield Row(table, _key(tuple(values[i] for i in idx)), dict(zip(names, values)))


def one(con: sqlite3.Connection, table: str, sql: str, params: tuple = (),
        key: tuple[str, ...] = ("rowid",)) -> Row | None:
    """The first row of a query as a Row, or None."""
    return next(rows(con, table, sql, params, key), None)


def finite_times(row: Row, column: str, times: np.ndarray) -> np.ndarray:
    """`times` decoded from a BLOB, checked to be finite and in range."""
    if times.size and (not np.isfinite(times).all() or np.abs(times).max() > MAX_TIME_S):
        raise row.fail(column, "holds a non-finite or absurd time")
    return times
