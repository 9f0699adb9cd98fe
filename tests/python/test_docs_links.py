"""Every relative link in README.md and docs/**/*.md resolves.

A link is an inline link or image, ``[text](target)`` / ``![alt](target)``, or a reference definition,
``[label]: target``, outside fenced code blocks and inline code. Targets with a URL scheme (``https:``,
``mailto:``...) are not checked (no network). A relative target must name an existing file or folder,
resolved against the folder of the Markdown file; a ``#fragment`` pointing into a Markdown file must match
one of its headings, slugged as GitHub does (lower case, punctuation dropped, spaces to hyphens).

Needs nothing but the repository. Run: .venv/bin/python -m pytest tests/python/test_docs_links.py -q
"""
from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

REPO = Path(__file__).resolve().parents[2]

INLINE_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^()\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
REFERENCE_DEFINITION = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+\"[^\"]*\")?\s*$")
FENCE = re.compile(r"^\s{0,3}(```|~~~)")
INLINE_CODE = re.compile(r"(`+)(?:(?!\1).)+\1")
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
HEADING = re.compile(r"^\s{0,3}#{1,6}\s+(.*?)\s*#*\s*$")


def markdown_files(root: Path) -> list[Path]:
    """README.md and every Markdown file under docs/, sorted."""
    files = [root / "README.md"] if (root / "README.md").is_file() else []
    files += sorted((root / "docs").rglob("*.md")) if (root / "docs").is_dir() else []
    return files


def prose_lines(text: str):
    """(line number, line) outside fenced code blocks, with inline code spans blanked."""
    fenced = False
    for number, line in enumerate(text.splitlines(), start=1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            yield number, INLINE_CODE.sub("", line)


def links(path: Path) -> list[tuple[int, str]]:
    """(line number, target) of every link in a Markdown file."""
    found = []
    for number, line in prose_lines(path.read_text(encoding="utf-8")):
        definition = REFERENCE_DEFINITION.match(line)
        if definition:
            found.append((number, definition.group(1)))
            continue
        found.extend((number, m.group(1)) for m in INLINE_LINK.finditer(line))
    return found


def github_slug(heading: str) -> str:
    """The anchor GitHub gives a heading: markup and punctuation dropped, lower case, spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link in a heading keeps its text
    text = text.replace("`", "").lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """The heading anchors of a Markdown file (repeated headings get -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    result = set()
    for _, line in prose_lines(path.read_text(encoding="utf-8")):
        heading = HEADING.match(line)
        if not heading:
            continue
        slug = github_slug(heading.group(1))
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        result.add(slug if count == 0 else f"{slug}-{count}")
    return result


def broken_links(path: Path, root: Path) -> list[str]:
    """Descriptions of the links of `path` that do not resolve ("file:line: target (why)")."""
    problems = []
    for number, target in links(path):
        if SCHEME.match(target):
            continue
        location, _, fragment = target.partition("#")
        resolved = (path.parent / unquote(location)).resolve() if location else path
        where = f"{path.relative_to(root)}:{number}: {target}"
        if not resolved.exists():
            problems.append(f"{where} (no such file: {resolved})")
        elif fragment and resolved.suffix == ".md" and fragment not in anchors(resolved):
            problems.append(f"{where} (no heading #{fragment} in {resolved.name})")
    return problems


def test_every_relative_link_in_readme_and_docs_resolves():
    files = markdown_files(REPO)
    assert REPO / "README.md" in files and REPO / "docs" / "benchmark.md" in files, files
    checked = sum(1 for f in files for _, t in links(f) if not SCHEME.match(t))
    problems = [p for f in files for p in broken_links(f, REPO)]
    print(f"{checked} relative links in {len(files)} Markdown files")
    assert checked >= 20, f"only {checked} relative links found: is the link pattern broken?"
    assert not problems, "broken links:\n" + "\n".join(problems)


def test_the_checker_reports_broken_files_and_anchors(tmp_path: Path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("# Time base\n\n## Time base\n\ntext\n", encoding="utf-8")
    (tmp_path / "README.md").write_text(
        "\n".join([
            "[ok](docs/a.md) [ok anchor](docs/a.md#time-base) [repeated](docs/a.md#time-base-1)",
            "![missing image](docs/img/none.png) [bad anchor](docs/a.md#integration)",
            "[web](https://example.org/x.md) `[in code](nowhere.md)`",
            "```",
            "[in a fence](nowhere.md)",
            "```",
            "[ref]: docs/missing.md",
        ]),
        encoding="utf-8",
    )
    problems = broken_links(tmp_path / "README.md", tmp_path)
    assert len(problems) == 3, problems
    assert any("docs/img/none.png" in p for p in problems)
    assert any("#integration" in p for p in problems)
    assert any("docs/missing.md" in p for p in problems)


@pytest.mark.parametrize(
    ("heading", "slug"),
    [
        ("Time base", "time-base"),
        ("The J7-J10 floor", "the-j7-j10-floor"),
        ("Corrections to the paper's formulas", "corrections-to-the-papers-formulas"),
        ("Table 1: tracking the Kobe-driven target", "table-1-tracking-the-kobe-driven-target"),
        ("1. Design (paper section 4)", "1-design-paper-section-4"),
    ],
)
def test_github_slugs(heading: str, slug: str):
    assert github_slug(heading) == slug
