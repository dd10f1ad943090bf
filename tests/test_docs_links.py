"""Every relative link and image of README.md, CHANGELOG.md and docs/**/*.md names a file or
folder that exists, and every #anchor into a Markdown page names one of its headings."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# [text](target) and ![alt](target); the target ends at whitespace or ")"
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^(```|~~~)")


def pages() -> list[Path]:
    return [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").rglob("*.md"))]


def prose(text: str, inline_code: bool = False) -> str:
    """The page without its fenced code blocks and, unless `inline_code`, its `code` spans
    (a link-like string in code is no link)."""
    out, inside = [], False
    for line in text.splitlines():
        if FENCE.match(line.lstrip()):
            inside = not inside
            continue
        if not inside:
            out.append(line if inline_code else re.sub(r"`[^`]*`", "", line))
    return "\n".join(out)


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    return {anchor(m.group(1)) for m in re.finditer(r"^#+\s+(.*)$", prose(page.read_text(), True),
                                                    re.MULTILINE)}


def broken_links(page: Path, root: Path = ROOT) -> list[str]:
    broken = []
    for target in LINK.findall(prose(page.read_text())):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, mailto:, ...
            continue
        path, _, frag = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(f"{page.relative_to(root)}: {target} (no such file)")
        elif frag and dest.suffix == ".md" and frag not in anchors(dest):
            broken.append(f"{page.relative_to(root)}: {target} (no such heading)")
    return broken


def test_every_relative_link_resolves():
    broken = [b for page in pages() for b in broken_links(page)]
    assert not broken, "\n".join(broken)


def test_checker_finds_a_broken_file_and_a_broken_anchor(tmp_path):
    (tmp_path / "there.md").write_text("# A heading\n")
    page = tmp_path / "page.md"
    page.write_text("[ok](there.md#a-heading) ![img](missing.png) [bad](there.md#nope)\n"
                    "`[code](not-a-link.md)`\n```\n[fenced](nor-this.md)\n```\n")
    assert broken_links(page, tmp_path) == ["page.md: missing.png (no such file)",
                     "page.md: there.md#nope (no such heading)"]


def test_config_reference_is_made_from_conf():
    """docs/reference/config.md is what tests/config_reference.py makes from conf/ (with
    PUSHAFF_WRITE_TABLE=1 the test rewrites it)."""
    import os

    from tests.config_reference import render

    page = ROOT / "docs/reference/config.md"
    if os.environ.get("PUSHAFF_WRITE_TABLE"):
        page.write_text(render())
    assert page.read_text() == render(), (
        "docs/reference/config.md is out of date: PUSHAFF_WRITE_TABLE=1 python -m pytest "
        "tests/test_docs_links.py")


def python_blocks():
    """(page, index, code) of every ```python block of the README and the guide pages."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs/guide").glob("*.md"))]
    return [(p.relative_to(ROOT), i, code) for p in pages
            for i, code in enumerate(re.findall(r"```python\n(.*?)```", p.read_text(), re.S))]


@pytest.mark.parametrize("page,index,code", python_blocks(),
                         ids=lambda v: str(v) if not isinstance(v, str) or len(v) < 40 else "")
def test_the_guides_python_examples_run(page, index, code):
    """A user copies these as they are: each runs from the project root, in a fresh
    interpreter, without an error."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, f"{page} block {index}: {r.stderr[-800:]}"
