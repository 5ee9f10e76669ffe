"""The documentation: every Python snippet of ``docs/**/*.md`` and ``README.md`` runs, and the README stays one screen
with its two set-up commands unchanged.

Each ```` ```python ```` block runs on its own, in a fresh namespace, in a temporary working directory (a snippet
may write files), with its line numbers those of the page, so a traceback points at the page's line. A snippet that
raises fails its test. ``mkdocs build --strict`` (``.ci/run``) checks the site's links, anchors and references.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
PAGES = [*sorted((REPO / "docs").rglob("*.md")), README]
PYTHON_BLOCK = re.compile(r"^```python\n(.*?)^```$", re.DOTALL | re.MULTILINE)
# The README's two commands: install and run the main job; install and run the tests (``.ci/run`` runs the second).
SETUP_COMMANDS = (
    "python -m pip install -e . && piezonav reproduce --quick --out results",
    'python -m pip install -q -e ".[test]" && python -m pytest -n 2',
)
README_MAX_LINES = 200
# A Markdown link or image with a relative target: (text, target without its #anchor).
RELATIVE_LINK = re.compile(r"!?\[([^\]]*)\]\((?!https?://|#)([^)#\s]+)(?:#[^)]*)?\)")


def _snippets() -> list:
    params = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for match in PYTHON_BLOCK.finditer(text):
            first_line = text.count("\n", 0, match.start(1)) + 1
            name = f"{page.relative_to(REPO)}:{first_line}"
            params.append(pytest.param(page, first_line, match.group(1), id=name))
    return params


SNIPPETS = _snippets()


def test_every_python_block_is_found():
    """A ```python block the pattern misses (indented, say, inside a list item) would never run: there is none."""
    opened = sum(page.read_text(encoding="utf-8").count("```python") for page in PAGES)
    assert opened == len(SNIPPETS) > 0


@pytest.mark.parametrize(("page", "first_line", "code"), SNIPPETS)
def test_snippet_runs(page: Path, first_line: int, code: str, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    program = compile("\n" * (first_line - 1) + code, str(page), "exec")
    exec(program, {"__name__": "__docs_snippet__"})


def test_readme_fits_on_a_screen_with_its_two_commands():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) < README_MAX_LINES
    for command in SETUP_COMMANDS:
        assert f"```\n{command}\n```" in text, f"the README no longer has, as a block of its own: {command}"
    assert SETUP_COMMANDS[1] in (REPO / ".ci" / "run").read_text(encoding="utf-8")


def test_the_readmes_links_and_picture_exist():
    """GitHub shows the README outside the docs site, whose build checks only the pages under docs/."""
    targets = [target for _, target in RELATIVE_LINK.findall(README.read_text(encoding="utf-8"))]
    assert any(target.endswith(".png") for target in targets)
    missing = [target for target in targets if not (REPO / target).exists()]
    assert not missing, f"the README links to files that do not exist: {missing}"


def test_every_study_is_in_the_sites_navigation():
    """Each ``benchmarks/<topic>/README.md`` becomes the page ``studies/<topic>.md`` (``docs/_hooks/pages.py``);
    a page missing from ``mkdocs.yml``'s nav fails ``mkdocs build --strict`` in CI, so it is caught here first."""
    nav = (REPO / "mkdocs.yml").read_text()
    topics = sorted(p.parent.name for p in (REPO / "benchmarks").glob("*/README.md"))
    assert topics and not [t for t in topics if f"studies/{t}.md" not in nav]
