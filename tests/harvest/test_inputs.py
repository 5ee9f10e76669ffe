"""Bad input raises one ``ValueError`` that names the offending field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_solvers import power_vs_load, solve_harmonic, tip_force_vector
from piezonav.harvest.inputs import config_file, excitation, presets
from piezonav.harvest.inputs.materials import PiezoMaterial
from piezonav.harvest.inputs.spec import ArmSpec, DampingSpec, ExcitationSpec, HarvesterSpec, PatchSpec

# --------------------------------------------------------------------------- geometry


@pytest.mark.parametrize("field", ["length_m", "width_m", "thickness_m"])
@pytest.mark.parametrize("value", [0.0, -0.01, math.nan])
def test_non_positive_arm_size(field, value):
    with pytest.raises(ValueError, match=rf"arm\.{field}"):
        ArmSpec(**{field: value})


def test_arm_thicker_than_long():
    with pytest.raises(ValueError, match=r"arm\.thickness_m"):
        ArmSpec(length_m=0.01, thickness_m=0.02)


@pytest.mark.parametrize("field", ["length_m", "width_m", "thickness_m"])
@pytest.mark.parametrize("value", [0.0, -1e-3, math.inf])
def test_non_positive_patch_size(field, value):
    with pytest.raises(ValueError, match=rf"patch P9: {field}"):
        PatchSpec(name="P9", **{field: value})


def test_patch_past_the_tip():
    with pytest.raises(ValueError, match=r"patch P9: .*past the arm tip.*start_m \+ length_m"):
        HarvesterSpec(patch=PatchSpec(name="P9", start_m=0.2, length_m=0.05))
    # Flush with the tip is allowed.
    HarvesterSpec(patch=PatchSpec(name="P9", start_m=0.195, length_m=0.05))


def test_patch_starting_before_the_clamp_negative_start():
    with pytest.raises(ValueError, match=r"patch P9: start_m"):
        PatchSpec(name="P9", start_m=-0.001)


def test_patch_centred_too_close_to_the_clamp():
    # Table 3's P5 (x/L = 0.05) cannot hold a 50 mm patch: it would start 12.75 mm inside the hub.
    with pytest.raises(ValueError, match=r"patch P5: .*past the clamp"):
        PatchSpec.centred("P5", 0.05, 0.245)
    with pytest.raises(ValueError, match=r"patch P5: center_fraction"):
        PatchSpec.centred("P5", 1.5, 0.245)
    assert PatchSpec.centred("P5", 0.5 * 0.05 / 0.245, 0.245).start_m == pytest.approx(0.0, abs=1e-15)


def test_patch_centred_message_names_the_real_key():
    with pytest.raises(ValueError, match=r"center_fraction"):
        PatchSpec.centred("P5", 0.05, 0.245)


def test_patch_wider_than_the_arm():
    with pytest.raises(ValueError, match=r"patch P9: width_m"):
        HarvesterSpec(patch=PatchSpec(name="P9", width_m=0.017))


def test_unknown_surface():
    with pytest.raises(ValueError, match=r"patch P9: surface"):
        PatchSpec(name="P9", surface="top")


def test_material_coupling_above_one():
    with pytest.raises(ValueError, match=r"k31"):
        PiezoMaterial(name="bad", density_kg_m3=7750.0, youngs_modulus_pa=66e9, d31_m_per_v=-2e-9)


# --------------------------------------------------------------------------- load, frequencies, speed


@pytest.mark.parametrize("load", [0.0, -100.0, math.nan, -math.inf, "1k"])
def test_load_not_positive(load):
    with pytest.raises(ValueError, match=r"load_ohm"):
        HarvesterSpec(load_ohm=load)


def test_load_infinite_is_open_circuit():
    assert HarvesterSpec(load_ohm=math.inf).load_ohm == math.inf


def test_load_bool_rejected():
    with pytest.raises(ValueError, match=r"load_ohm"):
        HarvesterSpec(load_ohm=True)


@pytest.mark.parametrize("loads", [[1e3, 0.0], [-1.0], [math.nan], [math.inf]])
def test_power_vs_load_bad_loads(loads):
    model = build_model(HarvesterSpec(patch=PatchSpec(), n_elements=4))
    with pytest.raises(ValueError, match=r"loads_ohm"):
        power_vs_load(model, [100.0], tip_force_vector(model), np.array(loads))


@pytest.mark.parametrize("freqs", [[0.0], [-10.0, 20.0], [math.nan]])
def test_harmonic_solve_bad_frequencies(freqs):
    model = build_model(HarvesterSpec(n_elements=4))
    with pytest.raises(ValueError, match=r"freqs_hz"):
        solve_harmonic(model, freqs, tip_force_vector(model))


def test_inverted_frequency_range():
    with pytest.raises(ValueError, match=r"sweep\.f_max_hz"):
        presets.FrequencyGrid(400, 10)
    with pytest.raises(ValueError, match=r"sweep\.f_max_hz"):
        presets.FrequencyGrid(100, 100)
    with pytest.raises(ValueError, match=r"rpm_sweep\.rpm_max"):
        presets.RpmGrid(9000, 4000)


@pytest.mark.parametrize("rpm", [0.0, -5200.0, math.nan, math.inf, [5200.0, 0.0], []])
@pytest.mark.parametrize("convention", ["paper", "physical"])
def test_rpm_not_positive(rpm, convention):
    with pytest.raises(ValueError, match=r"rpm"):
        excitation.harmonics(ExcitationSpec(convention=convention), rpm)


def test_unknown_preset():
    with pytest.raises(ValueError, match=r"preset must be one of paper, f450"):
        presets.preset("papr")


def test_unknown_patch_name(paper_study):
    with pytest.raises(ValueError, match=r"patch must be one of"):
        paper_study.patch("P7")


# --------------------------------------------------------------------------- damping


@pytest.mark.parametrize("modes", [(0, 2), (1, 1001), (2, 2), (1,), (1, 2, 3), (1.0, 2.0)])
def test_damping_modes_invalid(modes):
    with pytest.raises(ValueError, match=r"damping\.modes"):
        DampingSpec(0.02, modes)


def test_damping_modes_beyond_mesh():
    with pytest.raises(ValueError, match=r"damping\.modes"):
        build_model(HarvesterSpec(n_elements=1, damping=DampingSpec(0.02, (1, 3))))


@pytest.mark.parametrize("zeta", [0.0, 1.0, -0.1, math.nan])
def test_damping_ratio_out_of_range(zeta):
    with pytest.raises(ValueError, match=r"damping\.zeta"):
        DampingSpec(zeta, (1, 2))


# --------------------------------------------------------------------------- TOML study files


def _write(tmp_path, text, name="study.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_config_valid_file_round_trip(tmp_path):
    path = _write(
        tmp_path,
        'preset = "paper"\nn_elements = 20\nload_ohm = 75e3\n'
        '[patch]\nname = "root"\ncenter_fraction = 0.5\nsurface = "both"\n'
        "[damping]\nzeta = 0.03\nmodes = [1, 3]\n",
    )
    study = config_file.load_study(path)
    assert study.base.n_elements == 20 and study.base.load_ohm == 75e3
    assert study.base.patch.name == "root" and study.base.patch.surface == "both"
    assert study.base.patch.center_m == pytest.approx(0.1225)
    assert study.base.damping == DampingSpec(0.03, (1, 3))


@pytest.mark.parametrize("text", ["[arm\nlength_m = 0.2\n", "load_ohm = \n", "x = 'unterminated\n", "[arm]\n[arm]\n"])
def test_config_malformed_toml(tmp_path, text):
    with pytest.raises(ValueError, match=r"study\.toml: malformed TOML"):
        config_file.load_study(_write(tmp_path, text))


def test_config_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"does not exist"):
        config_file.load_study(tmp_path / "nope.toml")


@pytest.mark.parametrize(
    ("text", "where", "key"),
    [
        ("lenght = 1\n", r"study\.toml", "lenght"),
        ("[arm]\nlenght_m = 0.2\n", "arm", "lenght_m"),
        ("[arm.material]\nyoung = 1e9\n", r"arm\.material", "young"),
        ("[patch]\ncenter_fraction = 0.5\nwidht_m = 0.01\n", "patch", "widht_m"),
        ("[patch]\nstart_m = 0.0\ncolour = 'red'\n", "patch", "colour"),
        ("[patch.material]\nd33_m_per_v = 1e-10\n", r"patch\.material", "d33_m_per_v"),
        ("[[patches]]\nname = 'A'\nstart_m = 0.0\nsize = 1\n", r"patches\[0\]", "size"),
        ("[damping]\nratio = 0.02\n", "damping", "ratio"),
        ("[excitation]\nblades = 3\n", "excitation", "blades"),
        ("[sweep]\nf_min = 1\n", "sweep", "f_min"),
        ("[rpm_sweep]\nmax = 1\n", "rpm_sweep", "max"),
    ],
)
def test_config_unknown_keys(tmp_path, text, where, key):
    with pytest.raises(ValueError, match=rf"{where}: unknown key\(s\) {key}"):
        config_file.load_study(_write(tmp_path, text))


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("[arm]\nlength_m = 'long'\n", r"arm\.length_m"),
        ("[arm]\nwidth_m = -0.016\n", r"arm\.width_m"),
        ("n_elements = 'ten'\n", "n_elements"),
        ("n_elements = 10.0\n", "n_elements"),
        ("load_ohm = '1k'\n", "load_ohm"),
        ("load_ohm = -1.0\n", "load_ohm"),
        ("load_ohm = nan\n", "load_ohm"),
        ("[damping]\nzeta = 'x'\n", r"damping\.zeta"),
        ("[damping]\nmodes = [true, 2]\n", r"damping\.modes"),
        ("[damping]\nmodes = 5\n", "damping"),
        ("[excitation]\nconvention = 'phys'\n", r"excitation\.convention"),
        ("[excitation]\nn_blades = 2.5\n", r"excitation\.n_blades"),
        ("[conditions]\nhover = 'fast'\n", r"conditions\.hover"),
        ("[conditions]\nhover = -5200\n", r"conditions\.hover"),
        ("conditions = [5200]\n", "conditions"),
        ("[patch]\nsurface = 3\n", "surface"),
        ("[patch]\nstart_m = 0.0\ncenter_fraction = 0.5\n", "start_m or center_fraction"),
        ("[patch]\nstart_m = 0.2\n", r"start_m \+ length_m"),
        ("[patch]\ncenter_fraction = 0.01\n", "past the clamp"),
        ("[patch]\nwidth_m = 0.02\nstart_m = 0.0\n", "width_m"),
        ("arm = 5\n", "arm must be a table"),
        ("patch = [1]\n", "patch must be a table"),
        ("patches = [1, 2]\n", r"patches\[0\] must be a table"),
        ("[arm]\nmaterial = 'steel'\n", r"arm\.material must be a table"),
        ("[sweep]\nf_min_hz = 400\nf_max_hz = 10\n", r"sweep\.f_max_hz"),
        ("[sweep]\nn_points = 20.5\n", r"sweep\.n_points"),
        ("preset = 'papr'\n", "preset must be one of"),
        ("preset = 3\n", "preset must be one of"),
    ],
)
def test_config_wrong_values_and_types(tmp_path, text, field):
    with pytest.raises(ValueError, match=field):
        config_file.load_study(_write(tmp_path, text))


def test_config_preset_of_wrong_type_is_value_error(tmp_path):
    with pytest.raises(ValueError, match="preset"):
        config_file.load_study(_write(tmp_path, "preset = ['paper']\n"))


def test_config_load_bool_rejected(tmp_path):
    with pytest.raises(ValueError, match="load_ohm"):
        config_file.load_study(_write(tmp_path, "load_ohm = true\n"))


def test_frame_forcing_keys_set_the_one_excitation_spec(tmp_path):
    """A frame file's ``[forcing]`` names (U = m·r, U_d = m·r·h, thrust ripple) set the same ExcitationSpec the
    one-arm ``[excitation]`` does, and the motor's tones follow them."""
    path = tmp_path / "forcing.toml"
    path.write_text('[forcing]\nconvention = "physical"\nimbalance_kg_m = 1e-6\ndynamic_imbalance_kg_m2 = 2e-8\n'
                    "thrust_ripple = [0.03]\n")
    forcing = config_file.load_frame(path).forcing
    assert forcing.imbalance_kg_m == pytest.approx(1e-6, rel=1e-15)
    assert forcing.dynamic_imbalance_kg_m2 == pytest.approx(2e-8, rel=1e-15)
    assert forcing.blade_pass_coefficients == (0.03,) and forcing.imbalance_radius_m == ExcitationSpec().imbalance_radius_m
    tones = excitation.motor_tones(forcing, [6000.0])
    assert tones.names == ("imbalance", "thrust ripple ×1")
    assert abs(tones.force_n[0, 0, 0]) == pytest.approx(1e-6 * (2 * np.pi * 100.0) ** 2, rel=1e-12)
    assert abs(tones.moment_n_m[0, 0, 1]) == pytest.approx(2e-8 * (2 * np.pi * 100.0) ** 2, rel=1e-12)
    for bad, field in (("imbalance_kg_m = 0.0", "forcing.imbalance_kg_m"),
                       ("dynamic_imbalance_kg_m2 = 1.0", "forcing.dynamic_imbalance_kg_m2"),
                       ("thrust_ripple = 0.1", "forcing.thrust_ripple"), ("imbalance = 1.0", "unknown key")):
        path.write_text(f"[forcing]\n{bad}\n")
        with pytest.raises(ValueError, match=field):
            config_file.load_frame(path)
