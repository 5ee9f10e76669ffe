"""Package data: the paper's published numbers (``paper_values.json``), each tagged with its table, and the harvest
model's default power table for the navigation env (``harvest_table.json``)."""

from __future__ import annotations

import json
from importlib import resources


def paper_values() -> dict:
    """The seed paper's published values, keyed by table/section (units as printed in the paper)."""
    return json.loads(resources.files(__package__).joinpath("paper_values.json").read_text())


def paper_seeds() -> tuple[int, ...]:
    """The seeds of the paper's Table 11 (every experiment's seeds; the side experiments use the first three)."""
    return tuple(int(s) for s in paper_values()["table11"]["seeds"])


def paper_algorithms() -> tuple[str, ...]:
    """The algorithms the paper compares, in its order: the columns of its Table 11 (``sac_sr``, … → ``sac``, …)."""
    return tuple(k.removesuffix("_sr") for k in paper_values()["table11"] if k.endswith("_sr"))


def harvest_table() -> dict:
    """The harvest model's power table for the navigation env (``harvest_table.json``): ``rpm`` [RPM] and
    ``power_w`` [W] (read-only arrays), one P3 patch on one arm of the paper preset, as
    ``piezonav.harvest.get_harvested_power`` tabulates it (a harvest test checks the two agree)."""
    import numpy as np

    raw = json.loads(resources.files(__package__).joinpath("harvest_table.json").read_text())
    out = dict(raw)
    for k in ("rpm", "power_w"):
        out[k] = np.asarray(raw[k], dtype=float)
        out[k].setflags(write=False)
    return out
