"""Package data: the paper's published numbers (``paper_values.json``), each tagged with its table."""

from __future__ import annotations

import json
from importlib import resources


def paper_values() -> dict:
    """The seed paper's published values, keyed by table/section (units as printed in the paper)."""
    return json.loads(resources.files(__package__).joinpath("paper_values.json").read_text())
