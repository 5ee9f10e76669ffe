"""The ``piezonav harvest`` CLI: every study runs, JSON is valid, bad input → one line and exit 2."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from piezonav.cli import main

STUDIES = ["modal", "response", "patches", "rpm-sweep", "optimise", "mission"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("study", STUDIES)
def test_every_study_prints_a_table_and_json(capsys, study):
    code, out, _ = run(capsys, "harvest", study)
    assert code == 0 and "---" in out
    code, out, _ = run(capsys, "harvest", study, "--json")
    assert code == 0
    assert isinstance(json.loads(out), dict)


def test_sensitivity_json_has_both_analyses(capsys):
    code, out, _ = run(capsys, "harvest", "sensitivity", "--sobol-n", "16", "--json")
    data = json.loads(out)
    assert code == 0 and {"one_at_a_time", "sobol"} <= set(data)
    assert len(data["sobol"]["rows"]) == len(data["one_at_a_time"]["rows"])


def test_modal_json_reproduces_table4_first_mode(capsys):
    _, out, _ = run(capsys, "harvest", "modal", "--json", "--elements", "10")
    assert round(json.loads(out)["modes"][0]["fe_hz"], 2) == 57.68


def test_rpm_sweep_lookup_values_match_sweep(capsys):
    _, out, _ = run(capsys, "harvest", "rpm-sweep", "--json", "--rpm", "5200", "9000")
    data = json.loads(out)
    sweep = dict(zip(data["sweep"]["rpm"], data["sweep"]["power_w"], strict=True))
    assert data["lookup"]["power_w"][0] == pytest.approx(sweep[5200.0], rel=1e-9)
    assert data["lookup"]["power_w"][1] == pytest.approx(sweep[9000.0], rel=1e-9)


def test_report_writes_markdown_and_figures(capsys, tmp_path):
    code, out, _ = run(capsys, "harvest", "report", "--out", str(tmp_path / "rep"), "--sobol-n", "16", "--frame")
    assert code == 0
    md = (tmp_path / "rep" / "harvest_report.md").read_text()
    for heading in ("Table 4", "Table 5", "Table 6", "Table 7", "§2.10", "§2.11", "§2.12", "Four-arm frame", "Audit"):
        assert heading in md
    figures = sorted(p.name for p in (tmp_path / "rep" / "figures").glob("*.png"))
    assert len(figures) == 9 and "frame_modes.png" in figures
    assert not list((tmp_path / "rep").rglob(".*.tmp")), "no temporary files left behind"


def test_config_file_changes_the_model(capsys, tmp_path):
    cfg = tmp_path / "stiff.toml"
    cfg.write_text("[arm.material]\nyoungs_modulus_pa = 74e9\n")
    _, out, _ = run(capsys, "harvest", "modal", "--json", "--config", str(cfg))
    f1 = json.loads(out)["modes"][0]["fe_hz"]
    assert f1 == pytest.approx(2 * 57.6768, rel=1e-4)  # f ∝ √E: 4× E → 2× f


@pytest.mark.parametrize(
    "argv, field",
    [
        (["harvest", "modal", "--preset", "nope"], "preset"),
        (["harvest", "modal", "--elements", "0"], "n_elements"),
        (["harvest", "rpm-sweep", "--rpm", "-5"], "rpm"),
        (["harvest", "rpm-sweep", "--rpm-min", "9000", "--rpm-max", "4000"], "rpm_sweep.rpm_max"),
        (["harvest", "rpm-sweep", "--rpm", "20000"], "rpm"),
        (["harvest", "optimise", "--condition", "cruise"], "condition"),
        (["harvest", "sensitivity", "--delta", "2"], "delta"),
        (["harvest", "sensitivity", "--sobol-n", "100"], "n_base"),
        (["harvest", "mission", "--arms", "0"], "arms"),
        (["harvest", "mission", "--patch", "P9"], "patch"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv, field):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("piezonav: error:")
    assert field in err


@pytest.mark.parametrize(
    "text, field",
    [
        ("[arm\nlength_m = 1", "malformed TOML"),
        ("[arm]\nlenght_m = 0.2\n", "lenght_m"),
        ("[arm]\nlength_m = -0.2\n", "arm.length_m"),
        ("[patch]\nstart_m = 0.22\n", "past the arm tip"),
        ("[patch]\ncenter_fraction = 0.01\n", "past the clamp"),
        ("load_ohm = 0\n", "load_ohm"),
        ("[sweep]\nf_min_hz = 400\nf_max_hz = 10\n", "sweep.f_max_hz"),
        ('[excitation]\nconvention = "magic"\n', "excitation.convention"),
        ('[arm]\nlength_m = "long"\n', "arm.length_m"),
    ],
)
def test_bad_config_is_one_line_and_exit_2(capsys, tmp_path, text, field):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    code, _, err = run(capsys, "harvest", "modal", "--config", str(cfg))
    assert code == 2 and err.count("\n") == 1
    assert field in err


def test_missing_config_file(capsys, tmp_path):
    code, _, err = run(capsys, "harvest", "patches", "--config", str(tmp_path / "none.toml"))
    assert code == 2 and "does not exist" in err


def test_frame_modal_json_matches_the_one_arm_model(capsys):
    code, out, _ = run(capsys, "harvest", "frame", "modal", "--preset", "paper-frame", "--hub", "clamped", "--json")
    assert code == 0
    first = json.loads(out)["clusters"][0]
    assert first["modes"] == [1, 4] and first["multiplicity"] == 4 and first["arm_pattern"] == "each arm independently"
    code, out, _ = run(capsys, "harvest", "modal", "--json")
    assert abs(first["freq_hz"] / json.loads(out)["modes"][0]["fe_hz"] - 1) < 1e-4
    code, out, _ = run(capsys, "harvest", "frame", "modal", "--hub", "free", "--json")
    payload = json.loads(out)
    assert sum(f < 1.0 for f in payload["freq_hz"]) == 6 and payload["clusters"][0]["family"] == "rigid body"
    code, _, err = run(capsys, "harvest", "frame", "modal", "--elements", "0")
    assert code == 2 and "frame.n_elements" in err and len(err.strip().splitlines()) == 1


def test_frame_modal_table_prints_one_row_per_repeated_frequency(capsys):
    code, out, _ = run(capsys, "harvest", "frame", "modal", "--modes", "5")
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert code == 0 and [r[0] for r in rows] == ["1–4", "5–8"]       # mode 5's cluster is completed
    assert all("independently" in r for r in rows)


def test_frame_response_and_mission(capsys):
    code, out, _ = run(capsys, "harvest", "frame", "response", "--hub", "free", "--rpm", "5200", "--json")
    rows = json.loads(out)["rows"]
    assert code == 0 and len(rows) == 4
    for r in rows:                               # mean over random phases ≤ all-in-phase envelope; Σ per motor = mean
        assert r["mean_w"] <= r["envelope_w"] and abs(sum(r["per_motor_w"]) / r["mean_w"] - 1) < 1e-9
    code, out, _ = run(capsys, "harvest", "frame", "mission", "--json")
    m = json.loads(out)
    assert code == 0 and m["hub"] == "clamped" and m["forcing"] == "paper"
    # clamped paper frame = four one-arm models, less the few % the patches' own stretch costs
    assert 0.9 < m["mean_energy_j"] / m["single_arm_times_four_j"] < 1.0
    assert abs(sum(m["per_patch_j"].values()) / m["mean_energy_j"] - 1) < 1e-9


@pytest.mark.parametrize("argv, field", [
    (("response", "--rpm", "-5"), "rotor.rpm"), (("response", "--load", "0"), "loads_ohm"),
    (("mission", "--elements", "0"), "frame.n_elements"),
])
def test_frame_bad_input_one_line_exit_2(capsys, argv, field):
    code, _, err = run(capsys, "harvest", "frame", *argv)
    assert code == 2 and field in err and len(err.strip().splitlines()) == 1


def test_usage_errors_are_one_line_with_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["harvest", "frame", "modal", "--hub", "floating"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--hub" in err and "clamped" in err and err.count("\n") == 1


def _write(tmp_path, text, name="frame.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_frame_config_file_sets_the_frame_patches_forcing_and_load(capsys, tmp_path):
    # the file restating the paper frame's own values gives the preset's modes exactly
    same = _write(tmp_path, 'preset = "paper-frame"\nhub = "clamped"\narm_angles_deg = [45, 135, 225, 315]\n'
                            '[arm]\nlength_m = 0.245\n', "same.toml")
    _, ref, _ = run(capsys, "harvest", "frame", "modal", "--json")
    code, out, _ = run(capsys, "harvest", "frame", "modal", "--config", same, "--json")
    assert code == 0 and json.loads(out)["clusters"] == json.loads(ref)["clusters"]
    # heavier motors and Timoshenko beams both lower the first frequency
    heavy = _write(tmp_path, 'motor_mass_kg = 0.05\nbeam = "timoshenko"\n', "heavy.toml")
    _, out, _ = run(capsys, "harvest", "frame", "modal", "--config", heavy, "--json")
    heavy_modes = json.loads(out)
    assert heavy_modes["freq_hz"][0] < json.loads(ref)["freq_hz"][0] and heavy_modes["beam"] == "timoshenko"
    # patches on two arms, their own load, a stronger thrust ripple: clamped, each patch hears only its motor
    two = _write(tmp_path, 'load_ohm = 47e3\n[forcing]\nconvention = "physical"\nthrust_ripple = [0.04]\n'
                           '[[patches]]\nname = "a"\narm = 0\ncenter_fraction = 0.15\n'
                           '[[patches]]\nname = "b"\narm = 2\nstart_m = 0.1\nwidth_m = 0.006\noffset_m = 0.004\n', "two.toml")
    code, out, _ = run(capsys, "harvest", "frame", "response", "--config", two, "--rpm", "6000", "--json")
    payload = json.loads(out)
    assert code == 0 and payload["load_ohm"] == 47e3 and payload["tones"] == ["imbalance", "thrust ripple ×1"]
    rows = {r["patch"]: r["per_motor_w"] for r in payload["rows"]}
    assert rows["a"][0] > 0 and rows["a"][1:] == [0.0, 0.0, 0.0]
    assert rows["b"][2] > 0 and rows["b"][0] == rows["b"][1] == rows["b"][3] == 0.0


@pytest.mark.parametrize("text, field", [
    ('[[patches]]\nname = "x"\narm = 0\nstart_m = 0.23\n', "past the arm tip"),
    ("hub_mass_kg = -1.0\n", "frame.hub_mass_kg"),
    ('hub = "floating"\n', "frame.hub"),
    ("hub_mas_kg = 1.0\n", "unknown key(s) hub_mas_kg"),
    ('[[patches]]\nname = "x"\narm = 7\nstart_m = 0.0\n', "patch x: arm"),
    ('[forcing]\nthrust_ripple = [-0.1]\n', "forcing.thrust_ripple"),
    ("load_ohm = 0\n", "load_ohm"),
    ("hub = [\n", "malformed TOML"),
])
def test_frame_config_bad_input_one_line_exit_2(capsys, tmp_path, text, field):
    code, _, err = run(capsys, "harvest", "frame", "modal", "--config", _write(tmp_path, text))
    assert code == 2 and field in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "harvest", "frame", "modal", "--config", str(tmp_path / "missing.toml"))
    assert code == 2 and "does not exist" in err


def test_frame_table_export_is_the_envs_per_patch_per_motor_table(capsys, tmp_path):
    from piezonav.harvest.coupled.power_table import PowerTable

    out = tmp_path / "pij.json"
    code, stdout, _ = run(capsys, "harvest", "frame", "table", "--hub", "free", "--elements", "6", "--points", "7",
                          "--out", str(out), "--json")
    data = json.loads(out.read_text())
    table = PowerTable.from_json(data)
    assert code == 0 and data["hub"] == "free" and len(table.rpm) == 7 and table.per_motor().shape == (4, 4, 7)
    assert json.loads(stdout)["peak_per_motor_w"] == table.per_motor().max(axis=2).tolist()
    # a free hub: every motor feeds every root patch; by symmetry each patch's own motor gives the same
    own = np.diagonal(table.per_motor()[:, :, 3])
    assert np.all(table.per_motor()[:, :, 3] > 0) and np.allclose(own, own[0], rtol=1e-6)
    code, _, err = run(capsys, "harvest", "frame", "table", "--points", "1", "--out", str(tmp_path / "x.json"))
    assert code == 2 and "--points" in err and not (tmp_path / "x.json").exists()


def test_circuit_json_bridge_is_two_over_pi_of_the_resistor_and_the_chain_needs_its_uvlo(capsys):
    code, out, _ = run(capsys, "harvest", "circuit", "--condition", "hover", "max_throttle", "--json")
    payload = json.loads(out)
    assert code == 0 and [r["condition"] for r in payload["rows"]] == ["hover", "max_throttle"]
    for r in payload["rows"]:
        assert abs(r["dc_ideal_over_ac"] / payload["two_over_pi"] - 1) < 0.03      # the textbook 2/π
        assert r["dc_power_w"] < r["dc_ideal_power_w"] < r["ac_power_w"] < r["sshi_power_w"]
        assert abs(r["dc_ideal_analytic_power_w"] / r["dc_ideal_power_w"] - 1) < 0.05   # weak-coupling estimate
    hover, top = payload["rows"]
    # the LTC3588's UVLO (5.05 V + bridge) is beyond the patch's open-circuit swing at hover, not at max throttle
    assert hover["open_circuit_v"] < 5.45 < top["open_circuit_v"]
    assert hover["ltc3588_power_w"] == 0.0 < top["ltc3588_power_w"] < top["dc_power_w"]


def test_mission_through_the_chain_from_a_profile_csv(capsys, tmp_path):
    profile = tmp_path / "flight.csv"
    profile.write_text("# a climb and a hover\ntime_s,rpm_1,rpm_2\n0,9000,9000\n20,9000,8800\n40,5200,5200\n")
    code, out, _ = run(capsys, "harvest", "mission", "--profile", str(profile), "--json")
    res = json.loads(out)
    assert code == 0 and res["circuit"] == "ltc3588" and res["arms"] == 2 and res["duration_s"] == pytest.approx(40.0)
    assert res["delivered_j"] > 0 and res["final_supercap_v"] > 0 and res["balance_error"] < 1e-2
    assert res["stored_j"] <= res["delivered_j"]                                 # the supercapacitor leaks
    code, out, _ = run(capsys, "harvest", "mission", "--profile", str(profile), "--circuit", "ac", "--json")
    assert code == 0 and json.loads(out)["delivered_j"] > res["delivered_j"]      # no UVLO, no bridge drop


@pytest.mark.parametrize("text, match", [
    ("time,rpm\n0,5200\n1,5200\n", "needs columns time_s and rpm"),
    ("time_s,rpm\n0,5200\n0,5200\n1,5200\n", "time_s must increase"),
    ("time_s,rpm\n0,5200\n1,-3\n2,5200\n", "rpm must be ≥ 0"),
    ("time_s,rpm\n0,5200\n1,fast\n2,5200\n", "row 3 is not numeric"),
])
def test_bad_profiles_one_line_exit_2(capsys, tmp_path, text, match):
    path = tmp_path / "p.csv"
    path.write_text(text)
    code, _, err = run(capsys, "harvest", "mission", "--profile", str(path))
    assert code == 2 and re.search(match, err) and len(err.strip().splitlines()) == 1


def test_simulate_then_calibrate_from_the_cli(capsys, tmp_path):
    true = _write(tmp_path, "[damping]\nzeta = 0.025\n[excitation]\nimbalance_mass_kg = 0.8e-4\n", "true.toml")
    rec = tmp_path / "rec.csv"
    code, out, _ = run(capsys, "harvest", "simulate", "--rpm-ramp", "1500,6000", "--seconds", "6", "--config", true,
                       "--noise-std", "0.05", "--out", str(rec), "--json")
    assert code == 0 and json.loads(out)["samples"] == 60000 and rec.read_text().startswith("# piezonav bench record")
    code, out, _ = run(capsys, "harvest", "calibrate", str(rec), "--json")
    p = json.loads(out)["parameters"]
    assert code == 0 and abs(p["damping_ratio"]["value"] / 0.025 - 1) < 0.05
    assert abs(p["excitation_scale"]["value"] / 0.8 - 1) < 0.05


@pytest.mark.parametrize("argv, field", [
    (("simulate", "--rpm", "5200", "--sample-rate", "0", "--out", "x.csv"), "sample_rate_hz must be > 0"),
    (("simulate", "--rpm", "5200", "--rpm-ramp", "1,2", "--out", "x.csv"), "give one of --rpm"),
    (("simulate", "--rpm-ramp", "1500", "--out", "x.csv"), "--rpm-ramp must be R0,R1"),
    (("circuit", "--condition", "cruise"), "--condition must be among"),
])
def test_bench_and_circuit_bad_input_one_line_exit_2(capsys, tmp_path, monkeypatch, argv, field):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "harvest", *argv)
    assert code == 2 and field in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "x.csv").exists()


def test_circuit_config_bad_values_name_the_field(capsys, tmp_path):
    bad = _write(tmp_path, "[circuit]\nsupercap_f = -0.47\n", "bad.toml")
    code, _, err = run(capsys, "harvest", "circuit", "--config", bad)
    assert code == 2 and "circuit.supercap_f" in err and len(err.strip().splitlines()) == 1
    rec = tmp_path / "novolt.csv"
    rec.write_text("# load_ohm = 1e5\ntime_s,rpm\n0,5200\n0.001,5200\n0.002,5200\n")
    code, _, err = run(capsys, "harvest", "calibrate", str(rec))
    assert code == 2 and "voltage_v" in err
