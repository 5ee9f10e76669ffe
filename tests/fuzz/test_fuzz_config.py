"""Fuzzed TOML configs — the one-arm study (``harvest … --config``) and the four-arm frame (``harvest frame …
--config``): every document is either a study that runs or one line naming the field, exit 2; a refused frame
table leaves no file behind."""

from __future__ import annotations

import math
import tempfile
from dataclasses import fields
from pathlib import Path

from _fuzz import VALUES, assert_result_or_refusal, budget, files_under, run_cli, to_toml
from hypothesis import example, given
from hypothesis import strategies as st

from piezonav.files import read_json
from piezonav.harvest.coupled.power_table import PowerTable
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.harvest.inputs.config_file import FORCING_KEYS
from piezonav.harvest.inputs.frame_spec import FramePatch, FrameSpec
from piezonav.harvest.inputs.materials import PiezoMaterial
from piezonav.harvest.inputs.presets import FrequencyGrid, RpmGrid
from piezonav.harvest.inputs.spec import ArmSpec, DampingSpec, ExcitationSpec, PatchSpec


def _names(cls, *drop: str) -> list[str]:
    return [f.name for f in fields(cls) if f.name not in drop]


#: The one-arm file's fields, by table ("" the top level).
STUDY_FIELDS = {
    "": ["preset", "n_elements", "load_ohm"],
    "arm": _names(ArmSpec, "material"),
    "arm.material": ["name", "density_kg_m3", "youngs_modulus_pa"],
    "patch": [*_names(PatchSpec, "material"), "center_fraction"],
    "patch.material": _names(PiezoMaterial),
    "damping": _names(DampingSpec),
    "excitation": _names(ExcitationSpec),
    "sweep": _names(FrequencyGrid),
    "rpm_sweep": _names(RpmGrid),
    "circuit": _names(CircuitSpec),
    "conditions": ["hover", "max_throttle"],
}
#: The frame file's fields, by table.
FRAME_FIELDS = {
    "": ["preset", "load_ohm", *_names(FrameSpec, "arm", "patches")],
    "arm": _names(ArmSpec, "material"),
    "arm.material": ["name", "density_kg_m3", "youngs_modulus_pa"],
    "forcing": sorted(FORCING_KEYS),
    "circuit": _names(CircuitSpec),
    "patches": [*_names(FramePatch, "material"), "center_fraction"],
}

#: Valid documents the fuzzer starts from (the examples of ``config_file``'s docstrings).
STUDY_BASE = {"preset": "paper", "n_elements": 10, "load_ohm": 75e3,
              "arm": {"length_m": 0.245, "material": {"name": "GFRN", "density_kg_m3": 1450}},
              "patch": {"name": "root", "center_fraction": 0.15, "length_m": 0.05, "surface": "upper"},
              "damping": {"zeta": 0.02, "modes": [1, 2]}, "excitation": {"convention": "paper"},
              "conditions": {"hover": 5200}, "sweep": {"f_min_hz": 10, "f_max_hz": 400, "n_points": 50},
              "rpm_sweep": {"rpm_min": 4000, "rpm_max": 10000}, "circuit": {"kind": "ltc3588", "supercap_f": 0.47}}
FRAME_BASE = {"preset": "paper-frame", "hub": "free", "load_ohm": 100e3, "arm": {"length_m": 0.245},
              "circuit": {"kind": "ltc3588"}, "forcing": {"convention": "physical", "thrust_ripple": [0.02, 0.005]},
              "patches": [{"name": f"root{i}", "arm": i, "center_fraction": 0.15} for i in range(4)]}


def _set(doc: dict, table: str, key: str, value) -> dict:
    """A copy of ``doc`` with ``table.key = value`` (``patches``: in its first patch)."""
    doc = {k: (dict(v) if isinstance(v, dict) else list(v) if isinstance(v, list) else v) for k, v in doc.items()}
    if not table:
        doc[key] = value
        return doc
    head, _, sub = table.partition(".")
    target = doc.setdefault(head, {})
    if head == "patches":
        target[0] = target = dict(target[0])
    if sub:
        target[sub] = target = dict(target.get(sub, {}))
    target[key] = value
    return doc


#: Fields whose value bounds another's: a refusal may name the other (two arms leave patch ``root2`` no ``arm``).
PARTNERS = {"arm_angles_deg": ("arm",), "youngs_modulus_pa": ("elastic mode",), "n_elements": ("fit",),
            "center_fraction": ("start_m",),
            "length_m": ("start_m", "center_fraction", "fit")}


def _named(table: str, key: str) -> tuple[str, ...]:
    return (key, table.rpartition(".")[2] or key, *PARTNERS.get(key, ()))


def _one_field(spec: dict[str, list[str]]):
    return st.sampled_from([(t, k) for t, keys in spec.items() for k in keys])


def _run_config(tmp: Path, doc: dict | str, argv: list[str]) -> tuple[int, str]:
    cfg = tmp / "in" / "my_arm.toml"
    cfg.parent.mkdir(exist_ok=True)
    cfg.write_text(doc if isinstance(doc, str) else to_toml(doc), encoding="utf-8")
    code, _, err = run_cli([*argv, "--config", str(cfg)])
    return code, err


@budget(30)
@given(field=_one_field(STUDY_FIELDS), value=VALUES)
@example(field=("patch", "name"), value="P\nQ")
@example(field=("arm.material", "name"), value="two\nlines")
@example(field=("conditions", "hover"), value=math.inf)
@example(field=("arm", "width_m"), value=1e300)                  # OverflowError in the FE
@example(field=("arm", "length_m"), value=1e300)                 # "array must not contain infs or NaNs"
def test_one_arm_config_one_bad_field(field, value):
    table, key = field
    with tempfile.TemporaryDirectory() as d:
        code, err = _run_config(Path(d), _set(STUDY_BASE, table, key, value), ["harvest", "patches", "--json"])
    assert_result_or_refusal(code, err, _named(table, key))


#: Top-level keys of either file, and a few no file has.
ANY_KEY = st.sampled_from([*STUDY_FIELDS, *FRAME_FIELDS, "patches", "bogus", "n_elements", "hub", "Arm"])


@budget(25)
@example(doc={"patch": {"name": "a\nb", "length_m": -1}})      # the name printed raw: a two-line refusal
@example(doc={"arm": {"\x1e": {}}})                              # a key with a line separator, printed raw
@example(doc={"conditions": {"two\nlines": -5}, "arm": {"material": {"name": "x\ny", "density_kg_m3": 0}}})
@given(doc=st.dictionaries(ANY_KEY, st.one_of(VALUES, st.dictionaries(st.text(max_size=6), VALUES, max_size=3),
                                              st.lists(st.dictionaries(st.text(max_size=6), VALUES, max_size=2),
                                                       min_size=1, max_size=2)), max_size=4))
def test_any_document_is_a_study_or_one_line(doc):
    with tempfile.TemporaryDirectory() as d:
        code, err = _run_config(Path(d), doc, ["harvest", "modal", "--json", "--modes", "2"])
        assert_result_or_refusal(code, err)
        code, err = _run_config(Path(d), doc, ["harvest", "frame", "modal", "--json", "--modes", "2"])
    assert_result_or_refusal(code, err)


@budget(15)
@given(text=st.one_of(st.text(max_size=40), st.binary(max_size=40).map(lambda b: b.decode("latin-1"))))
@example(text="[arm]\nlength_m = ")
@example(text="\udcff")
def test_malformed_toml_is_one_line(text):
    with tempfile.TemporaryDirectory() as d:
        cfg = Path(d) / "bad.toml"
        cfg.write_bytes(text.encode("utf-8", "surrogateescape"))
        code, _, err = run_cli(["harvest", "modal", "--json", "--config", str(cfg)])
    assert_result_or_refusal(code, err)


@budget(30)
@given(field=_one_field(FRAME_FIELDS), value=VALUES)
@example(field=("patches", "arm"), value=4)
@example(field=("patches", "center_fraction"), value=1)           # past the tip: named as start_m + length_m
@example(field=("", "arm_angles_deg"), value=[0.0, 90.0])
@example(field=("", "hub_inertia_kg_m2"), value=0.0)
@example(field=("", "stations_m"), value=0.1)
@example(field=("arm.material", "density_kg_m3"), value=2408328952.0)
@example(field=("arm.material", "youngs_modulus_pa"), value=1.0)
@example(field=("patches", "offset_m"), value={})
@example(field=("arm", "width_m"), value=613860.0)               # LinAlgError: "B is not positive definite"
@example(field=("arm", "width_m"), value=0.2)                    # RuntimeError: energy balance violated
def test_frame_config_one_bad_field_leaves_no_partial_table(field, value):
    table, key = field
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "out"
        code, err = _run_config(Path(d), _set(FRAME_BASE, table, key, value),
                                ["harvest", "frame", "table", "--points", "2", "--out", str(out / "pij.json")])
        written = files_under(out) if out.exists() else []
        assert_result_or_refusal(code, err, _named(table, key))
        if code == 2:
            assert written == [], f"refused, yet left {written}"
        else:
            assert written == ["pij.json"]
            assert PowerTable.from_json(read_json(out / "pij.json")).power_w.shape[3] == 2
