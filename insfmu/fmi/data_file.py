"""A block's data file: a CSV table with a header of named columns and a time column.

The recorded logs a block plays (:mod:`imu_fmu.imu_log`, :mod:`gnss_fmu.gnss_log`) are
read here, checked, so that a bad file is one message naming the file, the line, the
column, the value and what is valid (:class:`DataFileError`), never a traceback from
numpy: a header line naming the columns (any order; ``#`` lines and blank lines are
skipped), one line per sample, every value a finite number, times strictly increasing.

Public: :func:`read_table`, :class:`DataFileError`.
"""
from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Sequence

import numpy as np


class DataFileError(ValueError):
    """A data file that cannot be used; the message says where, what and what is valid."""


def read_table(path: str | os.PathLike, required: Sequence[str], optional: Sequence[str] = (),
               alternatives: Sequence[Sequence[str]] = (), min_rows: int = 1) -> dict[str, np.ndarray]:
    """The columns of the CSV file ``path`` by name, as float arrays, with ``time`` strictly
    increasing. ``required`` columns must all be there, ``optional`` ones may be;
    ``alternatives`` are groups of columns of which the file holds exactly one group whole
    (increments or rates); anything else is refused with :class:`DataFileError`."""
    path = Path(path)
    try:
        with open(path, newline="") as stream:
            rows = [(line, row) for line, row in enumerate(csv.reader(stream), start=1)
                    if any(cell.strip() for cell in row) and not row[0].lstrip().startswith("#")]
    except OSError as error:
        raise DataFileError(f"{path}: cannot read the data file ({error.strerror})") from None
    grouped = [name for group in alternatives for name in group]
    valid = [*required, *grouped, *optional]
    groups = " | ".join(", ".join(group) for group in alternatives)
    expected = ", ".join(required) + (f" and one group of {groups}" if alternatives else "")
    if not rows:
        raise DataFileError(f"{path}: empty; expected a header line naming the columns {expected}")
    header_line, header = rows[0][0], [cell.strip() for cell in rows[0][1]]
    for name in header:
        if name not in valid:
            raise DataFileError(f"{path}, line {header_line}: unknown column {name!r}; valid columns are "
                                f"{', '.join(valid)}")
    if len(set(header)) != len(header):
        raise DataFileError(f"{path}, line {header_line}: a column is named twice in {header}")
    missing = [name for name in required if name not in header]
    if missing:
        raise DataFileError(f"{path}, line {header_line}: missing column(s) {', '.join(missing)}; the file needs "
                            f"{expected}")
    if alternatives:
        whole = [group for group in alternatives if all(name in header for name in group)]
        partial = [name for group in alternatives for name in group if name in header and group not in whole]
        if len(whole) != 1 or partial:
            raise DataFileError(f"{path}, line {header_line}: the columns {header} hold "
                                f"{'more than one' if len(whole) > 1 else 'none whole'} of the groups {groups}; "
                                f"give exactly one")
    data = rows[1:]
    if len(data) < min_rows:
        raise DataFileError(f"{path}: {len(data)} data row(s); at least {min_rows} needed")
    values = np.empty((len(data), len(header)))
    for index, (line, row) in enumerate(data):
        if len(row) != len(header):
            raise DataFileError(f"{path}, line {line}: {len(row)} values, the header has {len(header)}")
        for column, (name, cell) in enumerate(zip(header, row)):
            try:
                value = float(cell)
            except ValueError:
                raise DataFileError(f"{path}, line {line}, column {name!r}: {cell.strip()!r} is not a number") from None
            if not math.isfinite(value):
                raise DataFileError(f"{path}, line {line}, column {name!r}: {cell.strip()!r}; values must be finite "
                                    f"numbers")
            values[index, column] = value
    columns = {name: values[:, k] for k, name in enumerate(header)}
    steps = np.diff(columns["time"])
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise DataFileError(f"{path}, line {data[k + 1][0]}, column 'time': {float(columns['time'][k + 1])!r} follows "
                            f"{float(columns['time'][k])!r} (line {data[k][0]}); times must be strictly increasing")
    columns["line"] = np.array([line for line, _ in data])
    return columns
