"""The navigation env's default harvest table (package data, ``piezonav/data/harvest_table.json``) is the harvest
model's ``get_harvested_power`` table: the env reads the numbers without importing the model.

Rewrite the data file after a change to the model: ``python tests/harvest/test_env_harvest_table.py``.
"""

from __future__ import annotations

import json
from importlib import resources

import numpy as np

from piezonav.data import harvest_table
from piezonav.harvest.coupled.arm_table import build_lookup


def model_table() -> dict:
    """What the data file holds, computed: the paper preset's P3 patch on one arm (:func:`build_lookup`)."""
    t = build_lookup()
    return {"source": "piezonav.harvest.get_harvested_power: coupled FE, paper preset, P3 patch, one arm, "
                      "100 kΩ; written by tests/harvest/test_env_harvest_table.py",
            "patch": t.patches[0], "study": t.source, "arms": 1, "rpm": t.rpm.tolist(), "power_w": t(t.rpm).tolist()}


def test_packaged_table_is_the_models():
    data, model = harvest_table(), model_table()
    # the tolerances of tests/golden/_golden.py: a grid at round-off, a response at 1e-5 (round-off moves a
    # patch's power by ≤ 2.4e-7, a 1 % stiffer arm by ≥ 1e-2)
    np.testing.assert_allclose(data["rpm"], model["rpm"], rtol=1e-9, atol=0)
    np.testing.assert_allclose(data["power_w"], model["power_w"], rtol=1e-5, atol=0)
    assert (data["patch"], data["study"], data["arms"]) == ("P3", "paper", 1)


def test_packaged_table_is_read_only_and_fresh():
    a = harvest_table()
    assert not a["power_w"].flags.writeable
    assert harvest_table()["power_w"] is not a["power_w"]          # no shared module state


if __name__ == "__main__":
    path = resources.files("piezonav.data").joinpath("harvest_table.json")
    with open(str(path), "w") as f:
        json.dump(model_table(), f, indent=0)
        f.write("\n")
    print(f"wrote {path}")
