"""Every relative link of the user docs points to a file (and heading) that exists."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = sorted(
    [ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "results").rglob("README.md")]
)
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)
CODE_SPAN = re.compile(r"`[^`]*`")


def prose(path: Path) -> str:
    """The Markdown of ``path`` without code blocks and code spans."""
    return CODE_SPAN.sub("", FENCE.sub("", path.read_text()))


def heading_anchors(path: Path) -> set[str]:
    """GitHub's anchors of a Markdown file's headings: lower case, punctuation dropped."""
    text = FENCE.sub("", path.read_text())
    anchors = set()
    for line in text.splitlines():
        if line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            anchors.add(re.sub(r"[^\w\- ]", "", title).replace(" ", "-"))
    return anchors


def relative_links(path: Path) -> list[str]:
    """The link targets of ``path`` outside code blocks that are neither URLs nor mail."""
    return [t for t in LINK.findall(prose(path)) if not re.match(r"[a-z]+:", t)]


def broken_links(doc: Path) -> list[str]:
    """The relative links of ``doc`` whose file or heading does not exist."""
    broken = []
    for target in relative_links(doc):
        file_part, _, anchor = target.partition("#")
        dest = (doc.parent / file_part).resolve() if file_part else doc
        if not dest.exists():
            broken.append(f"{target} (no such file)")
        elif anchor and dest.suffix == ".md" and anchor not in heading_anchors(dest):
            broken.append(f"{target} (no such heading)")
    return broken


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(doc: Path) -> None:
    broken = broken_links(doc)
    assert not broken, f"{doc.relative_to(ROOT)}: " + "; ".join(broken)


def test_the_checker_finds_broken_links(tmp_path: Path) -> None:
    (tmp_path / "b.md").write_text("## Sec one, (two)\n")
    doc = tmp_path / "a.md"
    doc.write_text(
        "# Top\n[ok](b.md#sec-one-two) [file](c.md) [heading](b.md#nope) [self](#top)\n"
        "`[code](z.md)` [web](https://example.org/x.md)\n```\n[block](q.md)\n```\n"
    )
    assert broken_links(doc) == ["c.md (no such file)", "b.md#nope (no such heading)"]


def test_the_readme_links_to_the_docs() -> None:
    assert any(t.startswith("docs/") for t in relative_links(ROOT / "README.md"))
