"""Sets of experiment records: looked up by name, ordered with the rows they depend on, or
read from a yaml file (a study of one's own, or a tiny one in the tests).

The built-in table is ``marl_uav.experiments.records.RECORDS``; like it, this module imports
no torch.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any

from marl_uav.experiments.records import RECORDS, Record


def records_by_name(records: Iterable[Record] = RECORDS) -> dict[str, Record]:
    out: dict[str, Record] = {}
    for record in records:
        if record.name in out:
            raise ValueError(f"two records are named {record.name!r}")
        out[record.name] = record
    return out


def unknown_row_message(name: str, names: Sequence[str]) -> str:
    """One line: the unknown row and the closest names."""
    close = difflib.get_close_matches(name, names, n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return f"no row named {name!r}{hint} (rows: reproduce --dry-run all lists them)"


def with_dependencies(names: Sequence[str], records: dict[str, Record]) -> list[Record]:
    """The rows asked for and the rows they depend on, dependencies first.

    Raises:
        KeyError: a row (or a dependency) that no record names (``unknown_row_message``).
    """
    order: list[Record] = []

    def visit(name: str, chain: tuple[str, ...]) -> None:
        if name in chain:
            raise ValueError(f"records depend on each other in a cycle: {' -> '.join(chain)}")
        if name not in records:
            raise KeyError(unknown_row_message(name, sorted(records)))
        record = records[name]
        for dep in record.depends:
            visit(dep, (*chain, name))
        if record not in order:
            order.append(record)

    for name in names:
        visit(name, ())
    return order


def load_records(path: str | Path) -> tuple[Record, ...]:
    """Records from a yaml file: a list of mappings with ``Record``'s fields (another set of
    rows than the built-in table: a study of one's own, or a tiny one in the tests).

    Raises:
        ValueError: a record with a missing or unknown field, naming it.
    """
    import yaml

    entries = yaml.safe_load(Path(path).read_text()) or []
    names = {f.name for f in fields(Record)}
    required = {
        f.name for f in fields(Record) if f.default is MISSING and f.default_factory is MISSING
    }
    out = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise ValueError(f"{path}: record {i} is not a mapping")
        unknown = sorted(set(entry) - names)
        missing = sorted(required - set(entry))
        if unknown or missing:
            raise ValueError(
                f"{path}: record {entry.get('name', i)!r}: unknown fields {unknown}, "
                f"missing fields {missing} (fields: {sorted(names)})"
            )
        values: dict[str, Any] = dict(entry)
        for key in ("overrides", "seeds", "depends"):
            if key in values:
                values[key] = tuple(values[key])
        out.append(Record(**values))
    records_by_name(out)
    return tuple(out)
