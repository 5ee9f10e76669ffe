"""griffe extension: the docstrings' Sphinx markup, which mkdocstrings would print as it is, in Markdown.

- A role, ``:mod:`piezonav.nav.env``` or ``:func:`~piezonav.agents.runner.train```, becomes inline code of its
  target (after ``~``, its last component, as Sphinx shows it).
- A paragraph ending in ``::`` (a literal block follows, indented) ends in ``:``.
- A simple table (rows between ``=====  ====`` borders) becomes a fenced text block, its columns kept as written:
  Markdown would run its rows together into one paragraph.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:mod|func|class|meth|attr|data|obj|exc|const|ref|term):`(~?)([^`]+)`")
LITERAL_BLOCK_MARKER = re.compile(r"(?<=\S)::$", re.MULTILINE)
TABLE_BORDER = re.compile(r"^\s*=+(\s+=+)+\s*$")


def _role(match: re.Match) -> str:
    target = match.group(2)
    return f"`{target.rsplit('.', 1)[-1] if match.group(1) else target}`"


def _fence_tables(text: str) -> str:
    """Fence each simple table: from its top border to the border after its header's, the one a blank line or the
    end of the text follows."""
    lines, out, borders = text.split("\n"), [], 0
    for i, line in enumerate(lines):
        if TABLE_BORDER.match(line):
            if borders == 0:
                out.append("```text")
            borders += 1
            out.append(line)
            if borders >= 3 and (i + 1 == len(lines) or not lines[i + 1].strip()):
                out.append("```")
                borders = 0
        else:
            out.append(line)
    return "\n".join(out)


def markdown(text: str) -> str:
    return _fence_tables(LITERAL_BLOCK_MARKER.sub(":", ROLE.sub(_role, text)))


class SphinxMarkup(griffe.Extension):
    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown(obj.docstring.value)
