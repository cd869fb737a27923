"""The README stays a newcomer's page: short, and every relative link in it resolves.

The rest of the documentation is the MkDocs site under ``docs/``; ``make test`` builds it
with ``mkdocs build --strict``, which fails on a broken link there.
"""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote, urlsplit

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
# 15,000 until the newcomer's notes (install size and time, how long make run / make test /
# make test-slow take, a shipped policy's one command) came in; the details live in docs/.
MAX_README_CHARS = 15_500

_FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.MULTILINE | re.DOTALL)
_CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1", re.DOTALL)
# the target of every [text](target "title") and ![alt](target), found from its "](": an
# image inside a link ([![alt](img)](target)) yields both targets
_INLINE = re.compile(r"\]\(\s*<?([^)\s>]+)>?(?:\s+[\"'(][^)]*)?\)")
# [label]: target
_REFERENCE = re.compile(r"^[ ]{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s|$)", re.MULTILINE)
# <img src="..."> and <a href="...">
_HTML = re.compile(r"<(?:img|a|source)\b[^>]*?\b(?:src|href)\s*=\s*[\"']([^\"']+)[\"']", re.I)


def link_targets(markdown: str) -> list[str]:
    """Every link and image target of ``markdown``, outside code blocks and code spans."""
    text = _CODE_SPAN.sub("", _FENCE.sub("", markdown))
    return [m.group(1) for pattern in (_INLINE, _REFERENCE, _HTML) for m in pattern.finditer(text)]


def broken_relative_links(markdown: str, base: Path, root: Path = REPO) -> list[str]:
    """The relative targets of ``markdown`` that name no existing file under ``root``.

    Targets resolve against ``base`` (the folder of the Markdown file). URLs with a scheme
    (``https:``, ``mailto:``) and pure ``#anchor`` links are not checked; a query or
    fragment is dropped before the file is looked up. A target that names a directory, or
    leaves ``root``, counts as broken.
    """
    broken = []
    for target in link_targets(markdown):
        parts = urlsplit(target)
        if parts.scheme or parts.netloc or not parts.path:
            continue
        path = (base / unquote(parts.path)).resolve()
        if not path.is_file() or not path.is_relative_to(root.resolve()):
            broken.append(target)
    return broken


def test_readme_is_short():
    n = len(README.read_text(encoding="utf-8"))
    assert n <= MAX_README_CHARS, (
        f"README.md has {n:,} characters (at most {MAX_README_CHARS:,}): move the details "
        "into a page under docs/ and link it"
    )


def test_readme_relative_links_exist():
    markdown = README.read_text(encoding="utf-8")
    assert link_targets(markdown), "found no links at all: the link pattern is broken"
    assert broken_relative_links(markdown, REPO) == []


def test_link_check_catches_broken_links(tmp_path):
    """The checker itself: it must report what GitHub would show as a dead link."""
    repo = tmp_path / "repo"
    (repo / "docs").mkdir(parents=True)
    (repo / "docs" / "page.md").write_text("x")
    (tmp_path / "outside.md").write_text("exists, but outside the repository")
    markdown = "\n".join(
        [
            "[ok](docs/page.md) [ok with anchor](docs/page.md#part) [web](https://example.org)",
            "[anchor only](#section) [mail](mailto:someone@example.org)",
            "![missing image](docs/missing.png) [missing page](docs/nope.md#x)",
            "[a directory](docs/) [outside](../outside.md)",
            "[![badge](docs/badge.svg)](docs/page.md)",
            "[ref]: docs/gone.md",
            '<img src="docs/gone.png" width="50%">',
            "`[in code](docs/code.md)`",
            "```",
            "[in a fence](docs/fence.md)",
            "```",
        ]
    )
    broken = broken_relative_links(markdown, repo, root=repo)
    assert broken == [
        "docs/missing.png",
        "docs/nope.md#x",
        "docs/",
        "../outside.md",
        "docs/badge.svg",
        "docs/gone.md",
        "docs/gone.png",
    ]
    # and through the function the README test uses, against the real repository
    assert broken_relative_links("[x](docs/no-such-page.md)", REPO) == ["docs/no-such-page.md"]
    assert broken_relative_links("[x](README.md#two-commands)", REPO) == []
