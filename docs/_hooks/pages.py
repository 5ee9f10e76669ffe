"""mkdocs hook: the pages whose text lives elsewhere, generated at build time so nothing is typed twice.

- ``reference/cli.md``: every ``piezonav`` command's ``--help``, from :func:`piezonav.cli.build_parser`.
- ``reference/api/<package>.md``: one ``::: module`` block (mkdocstrings) per public module of the package.
- ``studies/*.md``: ``benchmarks/README.md`` and each ``benchmarks/<topic>/README.md``, which stay in ``benchmarks/``
  beside their scripts and result files; their links to each other are rewritten to the generated pages.
- ``architecture.md`` and ``changelog.md``: ``ARCHITECTURE.md`` and ``CHANGELOG.md`` from the repository root.
"""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

from mkdocs.structure.files import File, Files

API_PACKAGES = ["harvest", "nav", "agents", "experiments", "deploy"]
# Rank-0/1 modules of the package root (ARCHITECTURE.md's layer table), on the "core" API page.
CORE_MODULES = ["data", "episodes", "files", "pytrees", "reporting", "validation", "xla"]
HELP_COLUMNS = "100"      # argparse wraps --help at $COLUMNS: fixed, so the page does not depend on the terminal


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _cli_sections(parser: argparse.ArgumentParser, level: int) -> list[str]:
    out = [f"{'#' * level} `{parser.prog}`", "", "```text", parser.format_help().rstrip(), "```", ""]
    for child in _subcommands(parser).values():
        out += _cli_sections(child, min(level + 1, 6))
    return out


def cli_page() -> str:
    from piezonav.cli import build_parser

    previous = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = HELP_COLUMNS
    try:
        sections = _cli_sections(build_parser(), 2)
    finally:
        if previous is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = previous
    intro = [
        "# CLI reference",
        "",
        "Every command's `--help`, generated from the argument parsers of `piezonav.cli` when the site is built. "
        "A bad argument or input value prints one line on stderr and exits with code 2.",
        "",
    ]
    return "\n".join(intro + sections)


def _docstring_only(dotted: str) -> str:
    """A package's own docstring, without its members (its modules have blocks of their own)."""
    return f"::: {dotted}\n    options:\n      members: false\n"


def api_page(src: Path, package: str) -> str:
    """The package's docstring, then each subpackage's docstring and each public module, in path order (a
    subpackage's ``__init__`` sorts before its modules)."""
    package_dir = src / "piezonav" / package
    blocks = [f"# `piezonav.{package}`\n"]
    for path in sorted(package_dir.rglob("*.py")):
        parts = path.relative_to(package_dir).with_suffix("").parts
        if parts[-1] == "__init__":
            blocks.append(_docstring_only(".".join(("piezonav", package, *parts[:-1]))))
        elif not any(part.startswith("_") for part in parts):
            blocks.append(f"::: {'.'.join(('piezonav', package, *parts))}\n")
    return "\n".join(blocks)


def core_page() -> str:
    blocks = ["# `piezonav` (core modules)\n", _docstring_only("piezonav")]
    blocks += [f"::: piezonav.{name}\n" for name in CORE_MODULES]
    return "\n".join(blocks)


def _topic_link(match: re.Match) -> str:
    return f"]({match.group(1)}.md)"


def copied_page(path: Path, repo_path: str, links_to_topics: bool = False) -> str:
    text = path.read_text(encoding="utf-8")
    if links_to_topics:
        text = re.sub(r"\]\(([\w-]+)/README\.md\)", _topic_link, text)
    title, _, body = text.partition("\n")
    note = f"\n\n*This page is `{repo_path}` of the repository, copied when the site is built.*\n"
    return title + note + body


def generated_pages(root: Path) -> dict[str, str]:
    src = root / "src"
    pages = {"reference/cli.md": cli_page(), "reference/api/core.md": core_page()}
    pages.update({f"reference/api/{package}.md": api_page(src, package) for package in API_PACKAGES})
    benchmarks = root / "benchmarks"
    pages["studies/index.md"] = copied_page(benchmarks / "README.md", "benchmarks/README.md", links_to_topics=True)
    for readme in sorted(benchmarks.glob("*/README.md")):
        topic = readme.parent.name
        pages[f"studies/{topic}.md"] = copied_page(readme, f"benchmarks/{topic}/README.md")
    pages["architecture.md"] = copied_page(root / "ARCHITECTURE.md", "ARCHITECTURE.md")
    pages["changelog.md"] = copied_page(root / "CHANGELOG.md", "CHANGELOG.md")
    return pages


def on_files(files: Files, config) -> Files:
    root = Path(config.config_file_path).parent
    for uri, content in generated_pages(root).items():
        files.append(File.generated(config, uri, content=content))
    return files
