"""griffe extension: the docstrings' Sphinx markup, which mkdocstrings would print as it is, in Markdown.

- A role, ``:mod:`piezonav.nav.env``` or ``:func:`~piezonav.agents.runner.train```, becomes inline code of its
  target (after ``~``, its last component, as Sphinx shows it).
- A paragraph ending in ``::`` (a literal block follows, indented) ends in ``:``.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:mod|func|class|meth|attr|data|obj|exc|const|ref|term):`(~?)([^`]+)`")
LITERAL_BLOCK_MARKER = re.compile(r"(?<=\S)::$", re.MULTILINE)


def _role(match: re.Match) -> str:
    target = match.group(2)
    return f"`{target.rsplit('.', 1)[-1] if match.group(1) else target}`"


def markdown(text: str) -> str:
    return LITERAL_BLOCK_MARKER.sub(":", ROLE.sub(_role, text))


class SphinxMarkup(griffe.Extension):
    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown(obj.docstring.value)
