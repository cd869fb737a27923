"""Numbers quoted in the docs, bound to the results data they state.

A result quoted in prose carries the cell it comes from, invisible once rendered::

    the planner scores <!-- q:mppi.paper_aoi -->2.07<!-- /q --> AoI

``refresh`` rewrites every quoted number from the data at the digits it shows (so
``python -m marl_uav.results.leaderboard`` keeps the prose true when a row changes), and
``stale`` lists the quotes that no longer match. To quote a number, write ``{{KEY|DIGITS}}``
where it goes and run ``python -m marl_uav.results.quotes PAGE.md``: each becomes a quote of
the cell at that many decimals (and every table block, :mod:`marl_uav.results.tables`, is
written). The keys:

| key | the cell |
|---|---|
| ``NAME.COLUMN`` | ``leaderboard.csv``: row ``NAME``, ``COLUMN`` (``paper_aoi``, ...) |
| ``NAME@SEED.COLUMN`` | ``leaderboard_seeds.csv``: one seed of row ``NAME`` |
| ``PATH#KEY.KEY`` | a JSON file under ``docs/results`` (``bench/x.json#ms_per_slot.mppi``) |
| ``PATH?COL=V&...#COLUMN`` | the CSV row where each ``COL`` is ``V`` (``m.csv?frames=0#aoi``) |
| ``MODULE:FUNCTION#KEY.KEY`` | a figure derived from the data: ``FUNCTION(results)``'s dict |
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Iterable
from pathlib import Path

import pandas as pd

from marl_uav.experiments.records import LEADERBOARD
from marl_uav.results import tables

SEEDS = "leaderboard_seeds.csv"
TEMPLATE = re.compile(r"\{\{(?P<key>[^|}]+)\|(?P<digits>\d)\}\}")
QUOTE = re.compile(r"<!-- q:(?P<key>[^ ]+?) -->(?P<text>[^<]*?)<!-- /q -->")
# The results quoted in prose (README.md and docs/*.md, from the repository root).
PAGES = ("README.md", "docs/*.md")


class QuoteError(KeyError):
    """A quote whose key names no cell of the data."""

    def __str__(self) -> str:
        return str(self.args[0])


def _number(value: float, shown: str) -> str:
    """``value`` at the digits and thousands separators of ``shown``."""
    digits = len(shown.partition(".")[2]) if "." in shown else 0
    return f"{value:,.{digits}f}" if "," in shown else f"{value:.{digits}f}"


def _csv_cell(results: Path, key: str) -> float:
    where, _, column = key.partition("#")
    path, _, condition = where.partition("?")
    file = results / path
    if not file.is_file():
        raise QuoteError(f"q:{key}: no file {path} under {results.name}/")
    match = pd.read_csv(file)
    for term in condition.split("&"):
        name, _, wanted = term.partition("=")
        for col in (name, column):
            if col not in match.columns:
                raise QuoteError(f"q:{key}: {path} has no column {col!r}")
        try:
            match = match[match[name].astype(float) == float(wanted)]
        except ValueError:
            match = match[match[name].astype(str) == wanted]
    if len(match) != 1:
        raise QuoteError(f"q:{key}: {len(match)} rows of {path} have {condition}, not 1")
    return float(match[column].iloc[0])


def _json_cell(results: Path, key: str) -> float:
    path, _, inner = key.partition("#")
    file = results / path
    if not file.is_file():
        raise QuoteError(f"q:{key}: no file {path} under {results.name}/")
    return _at(json.loads(file.read_text()), inner, f"q:{key}: {path} has no {inner!r}")


def _at(value: object, inner: str, missing: str) -> float:
    """The number at the dotted path ``inner`` of nested dicts (``missing``: the error)."""
    for part in inner.split(".") if inner else ():
        if not isinstance(value, dict) or part not in value:
            raise QuoteError(missing)
        value = value[part]
    return float(value)


def _derived_cell(results: Path, key: str, computed: dict[str, dict]) -> float:
    name, _, inner = key.partition("#")
    if name not in computed:
        try:
            computed[name] = tables.writer(name)(results)
        except tables.TableError as error:
            raise QuoteError(f"q:{key}: {error}") from None
    return _at(computed[name], inner, f"q:{key}: {name} gives no {inner!r}")


def lookup(results: Path) -> Callable[[str], float]:
    """A reader of quote keys over the committed data in ``results`` (cached tables)."""
    tables: dict[str, pd.DataFrame] = {}
    computed: dict[str, dict] = {}

    def table(name: str) -> pd.DataFrame:
        if name not in tables:
            path = results / name
            tables[name] = pd.read_csv(path) if path.exists() else pd.DataFrame()
        return tables[name]

    def cell(key: str) -> float:
        if ":" in key.partition("#")[0]:
            return _derived_cell(results, key, computed)
        if "?" in key:
            return _csv_cell(results, key)
        if "#" in key:
            return _json_cell(results, key)
        row, _, column = key.partition(".")
        name, _, seed = row.partition("@")
        frame = table(SEEDS if seed else LEADERBOARD)
        if frame.empty or column not in frame.columns:
            raise QuoteError(f"q:{key}: no column {column!r} in {SEEDS if seed else LEADERBOARD}")
        match = frame[frame["name"] == name]
        if seed:
            match = match[match["seed"] == int(seed)]
        if match.empty:
            where = f"seed {seed} of {name!r}" if seed else repr(name)
            raise QuoteError(f"q:{key}: no row {where} in {SEEDS if seed else LEADERBOARD}")
        return float(match[column].iloc[0])

    return cell


def refresh(text: str, cell: Callable[[str], float]) -> str:
    """``text`` with every quote's number rewritten from its cell.

    Raises:
        QuoteError: a key names no cell, or its cell is empty.
    """

    def sub(match: re.Match[str]) -> str:
        key, shown = match["key"], match["text"]
        value = cell(key)
        if not math.isfinite(value):
            raise QuoteError(f"q:{key}: the cell is empty")
        return f"<!-- q:{key} -->{_number(value, shown.strip())}<!-- /q -->"

    return QUOTE.sub(sub, text)


def stale(text: str, cell: Callable[[str], float]) -> list[str]:
    """The quotes of ``text`` whose number is not their cell's: ``"key: shown != data"``."""
    out = []
    for match in QUOTE.finditer(text):
        value = cell(match["key"])
        data = _number(value, match["text"].strip()) if math.isfinite(value) else "empty"
        if data != match["text"].strip():
            out.append(f"{match['key']}: {match['text'].strip()} != {data}")
    return out


def bind(text: str, cell: Callable[[str], float]) -> str:
    """``text`` with every ``{{KEY|DIGITS}}`` written as a quote of its cell."""

    def sub(match: re.Match[str]) -> str:
        key, digits = match["key"].strip(), int(match["digits"])
        value = cell(key)
        if not math.isfinite(value):
            raise QuoteError(f"q:{key}: the cell is empty")
        return f"<!-- q:{key} -->{value:.{digits}f}<!-- /q -->"

    return TEMPLATE.sub(sub, text)


def pages(root: Path, patterns: Iterable[str] = PAGES) -> list[Path]:
    """The Markdown pages that may quote results."""
    return sorted({p for pattern in patterns for p in root.glob(pattern)})


def refresh_pages(root: Path, results: Path) -> list[Path]:
    """Rewrite the table blocks and quotes of every page under ``root`` from ``results``;
    the changed pages."""
    cell, changed = lookup(results), []
    for path in pages(root):
        text = path.read_text()
        new = tables.refresh(text, results) if tables.END in text else text
        if "<!-- q:" in new:
            new = refresh(new, cell)
        if new != text:
            path.write_text(new)
            changed.append(path)
    return changed


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m marl_uav.results.quotes",
        description="Write each {{KEY|DIGITS}} of the pages as a quote of its cell, and "
        "refresh the quotes and table blocks already there.",
    )
    parser.add_argument("pages", nargs="+", type=Path)
    parser.add_argument("--results", type=Path, default=Path("docs/results"))
    args = parser.parse_args(argv)
    cell = lookup(args.results)
    for path in args.pages:
        try:
            text = tables.refresh(refresh(bind(path.read_text(), cell), cell), args.results)
        except (QuoteError, tables.TableError) as error:
            parser.exit(2, f"{path}: {error}\n")
        path.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
