"""Numbers quoted in the docs are the results data's (marl_uav.results.quotes, issue 41)."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

from marl_uav.results import leaderboard as lb
from marl_uav.results import quotes

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "docs" / "results"
# Sections whose every decimal is a quote or inside a leaderboard block: (page, heading).
QUOTED_SECTIONS = (
    ("README.md", "## Results"),
    ("docs/results.md", "## The standard-budget comparison"),
    ("docs/onpolicy.md", "## Results"),
    ("docs/distillation.md", "## The flat student, 3 seeds (measured)"),
    ("docs/distillation.md", "## The set-encoder student across layouts, 3 seeds (measured)"),
    ("docs/distillation.md", "## Status"),
    ("docs/generalisation.md", "## The set encoder: `model.obs_encoder=set`"),
)


def _section(text: str, heading: str) -> str:
    start = text.index(heading + "\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end >= 0 else len(text)]


def _unquoted(text: str) -> str:
    """``text`` without quotes, leaderboard blocks, code blocks, links' targets and targets
    (``<= 2.45``: a goal set beforehand, not a result)."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"[<>]= ?\d+\.\d+", "", text)
    text = re.sub(re.escape("<!-- leaderboard:") + r".*?" + re.escape(lb.END), "", text, flags=re.S)
    text = quotes.QUOTE.sub("", text)
    return re.sub(r"\]\([^)]*\)", "]", text)


@pytest.fixture(scope="module")
def cell():
    return quotes.lookup(RESULTS)


def test_every_quoted_number_is_its_cell(cell):
    """Each quote in README.md and docs/*.md shows its cell at the digits it shows."""
    found = 0
    for page in quotes.pages(REPO):
        text = page.read_text()
        found += len(quotes.QUOTE.findall(text))
        assert quotes.stale(text, cell) == [], f"{page.name}: rerun marl_uav.results.leaderboard"
        assert quotes.refresh(text, cell) == text
    assert found > 50  # the comparison's prose is quoted


@pytest.mark.parametrize(("page", "heading"), QUOTED_SECTIONS)
def test_the_quoted_sections_state_no_number_by_hand(page, heading):
    section = _section((REPO / page).read_text(), heading)
    assert quotes.QUOTE.search(section) or lb.END in section  # the section quotes data
    assert re.findall(r"(?<![\w.])\d+\.\d+", _unquoted(section)) == []


def _tiny_results(tmp_path: Path, aoi: float) -> Path:
    pd.DataFrame([{"name": "greedy", "paper_aoi": aoi, "frames": 12345.0}]).to_csv(
        tmp_path / "leaderboard.csv", index=False
    )
    pd.DataFrame([{"name": "greedy", "seed": 2, "paper_aoi": aoi + 1}]).to_csv(
        tmp_path / quotes.SEEDS, index=False
    )
    (tmp_path / "bench").mkdir(exist_ok=True)
    (tmp_path / "bench" / "cost.json").write_text('{"ms_per_slot": {"greedy": 0.25}}')
    pd.DataFrame({"frames": [0, 4800], "time_avg_aoi": [9.5, aoi]}).to_csv(
        tmp_path / "bench" / "metrics.csv", index=False
    )
    return tmp_path


def test_refresh_rewrites_a_changed_cell_at_the_digits_shown(tmp_path):
    page = (
        "greedy <!-- q:greedy.paper_aoi -->4.03<!-- /q --> AoI, seed 2 "
        "<!-- q:greedy@2.paper_aoi -->5.0<!-- /q -->, "
        "<!-- q:greedy.frames -->12,345<!-- /q --> frames, "
        "<!-- q:bench/cost.json#ms_per_slot.greedy -->0.25<!-- /q --> ms, at 4,800 frames "
        "<!-- q:bench/metrics.csv?frames=4800#time_avg_aoi -->4.0<!-- /q -->"
    )
    cell = quotes.lookup(_tiny_results(tmp_path, 4.03))
    assert quotes.stale(page, cell) == []
    cell = quotes.lookup(_tiny_results(tmp_path, 3.987))
    assert quotes.stale(page, cell) == ["greedy.paper_aoi: 4.03 != 3.99"]  # seed 2: 4.99 -> 5.0
    new = quotes.refresh(page, cell)
    assert "<!-- q:greedy.paper_aoi -->3.99<!-- /q -->" in new
    assert "<!-- q:greedy.frames -->12,345<!-- /q -->" in new
    assert quotes.stale(new, cell) == []


def test_bind_writes_templates_as_quotes(tmp_path):
    _tiny_results(tmp_path, 4.0312)
    page = tmp_path / "page.md"
    page.write_text("greedy {{greedy.paper_aoi|2}} and {{ greedy@2.paper_aoi |1}}\n")
    assert quotes.main([str(page), "--results", str(tmp_path)]) == 0
    assert page.read_text() == (
        "greedy <!-- q:greedy.paper_aoi -->4.03<!-- /q --> and "
        "<!-- q:greedy@2.paper_aoi -->5.0<!-- /q -->\n"
    )


@pytest.mark.parametrize(
    ("key", "message"),
    [
        ("nosuch.paper_aoi", "no row 'nosuch'"),
        ("greedy.nosuch", "no column 'nosuch'"),
        ("greedy@7.paper_aoi", "no row seed 7 of 'greedy'"),
        ("bench/none.json#a", "no file bench/none.json"),
        ("bench/cost.json#ms_per_slot.sac", "has no 'ms_per_slot.sac'"),
        ("bench/metrics.csv?frames=7#time_avg_aoi", "0 rows of bench/metrics.csv have frames=7"),
        ("bench/metrics.csv?step=0#time_avg_aoi", "has no column 'step'"),
    ],
)
def test_an_unknown_key_is_named(tmp_path, key, message):
    cell = quotes.lookup(_tiny_results(tmp_path, 4.0))
    with pytest.raises(quotes.QuoteError, match=re.escape(message)) as error:
        quotes.refresh(f"<!-- q:{key} -->1.0<!-- /q -->", cell)
    assert key in str(error.value)


def test_a_pages_own_rows_block_is_those_rows_and_a_bad_one_is_named():
    table, pairs = lb.read_leaderboard(RESULTS)
    rows = lb.block("rows=greedy,mppi", table, pairs).splitlines()[2:]
    assert [r.split(" | ")[1] for r in rows] == ["MPPI 256x30x3", "greedy"]  # leaderboard order
    with pytest.raises(ValueError, match="no row nosuch"):
        lb.block("rows=greedy,nosuch", table, pairs)
    with pytest.raises(ValueError, match="leaderboard:bogus: not one of short, full, comparison"):
        lb.block("bogus", table, pairs)
