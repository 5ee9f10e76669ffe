"""Synthetic bench records and calibration: known parameters come back from noisy records; what the
records cannot fix is said; bad records are refused."""

from __future__ import annotations

from dataclasses import replace

import pytest

from piezonav.harvest import preset
from piezonav.harvest.studies.bench_rig import calibrate, read_record, synthetic_record, write_record


def _true_study(zeta=0.03, imbalance_kg=1.5e-4):
    study = preset("paper")
    base = replace(study.base, damping=replace(study.base.damping, zeta=zeta),
                   excitation=replace(study.base.excitation, imbalance_mass_kg=imbalance_kg))
    return replace(study, base=base)


@pytest.fixture(scope="module")
def ramp_record(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "ramp.csv"
    write_record(synthetic_record(_true_study(), (1500.0, 9000.0), 10.0, noise_std_v=0.2, seed=3), path)
    return read_record(path)


def test_a_noisy_run_up_through_the_resonance_gives_back_damping_and_excitation(ramp_record):
    out = calibrate(preset("paper"), [ramp_record])
    p = out["parameters"]
    assert p["damping_ratio"]["value"] == pytest.approx(0.03, rel=0.05) and p["damping_ratio"]["identified"]
    assert p["excitation_scale"]["value"] == pytest.approx(1.5, rel=0.05) and p["excitation_scale"]["identified"]
    for name in ("damping_ratio", "excitation_scale"):
        lo, hi = p[name]["ci95"]
        assert lo < p[name]["value"] < hi
    assert out["implied_imbalance_mass_kg"] == pytest.approx(1.5e-4, rel=0.05)
    assert p["noise_var_v2"]["value"] == pytest.approx(0.2**2, rel=0.5)       # the noise is seen as noise


def test_a_steady_speed_far_from_resonance_does_not_fix_the_damping(tmp_path):
    path = tmp_path / "steady.csv"
    write_record(synthetic_record(_true_study(), (5200.0, 5200.0), 3.0, noise_std_v=0.05, seed=1), path)
    out = calibrate(preset("paper"), [read_record(path)])
    zeta = out["parameters"]["damping_ratio"]
    assert not zeta["identified"] and "do not fix the damping" in zeta["why_not"]
    # the excitation is still fixed: off resonance the amplitude hardly depends on ζ
    assert out["parameters"]["excitation_scale"]["value"] == pytest.approx(1.5, rel=0.05)


def test_record_round_trip_and_header(tmp_path):
    rec = synthetic_record(preset("paper"), (6000.0, 6000.0), 0.5, sample_rate_hz=5000.0)
    write_record(rec, tmp_path / "r.csv")
    back = read_record(tmp_path / "r.csv")
    assert back["load_ohm"] == pytest.approx(rec["load_ohm"], rel=1e-9) and back["sample_rate_hz"] == pytest.approx(5000.0)
    assert back["voltage_v"] == pytest.approx(rec["voltage_v"], rel=1e-8, abs=1e-9)


@pytest.mark.parametrize("text, match", [
    ("# load_ohm = 1e5\ntime_s,rpm\n0,5200\n1,5200\n2,5200\n", "missing column.*voltage_v"),
    ("time_s,voltage_v,rpm\n0,1,5200\n0.001,1,5200\n0.002,1,5200\n", "load_ohm"),
    ("# load_ohm = 1e5\ntime_s,voltage_v,rpm\n0,1,5200\n0.001,x,5200\n0.002,1,5200\n", "line 4 is not numeric"),
    ("# load_ohm = 1e5\ntime_s,voltage_v,rpm\n0,1,5200\n0.001,1,5200\n0.003,1,5200\n", "uniformly sampled"),
    ("# load_ohm = 1e5\ntime_s,voltage_v,rpm\n0,1,5200\n0.001,1,-5\n0.002,1,5200\n", "rpm must be > 0"),
])
def test_bad_records_are_refused_with_the_reason(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        read_record(path)


def test_records_too_short_or_too_coarse_for_their_tones(tmp_path):
    with pytest.raises(ValueError, match="seconds must hold 10 periods"):
        synthetic_record(preset("paper"), (1500.0, 1500.0), 0.05)
    with pytest.raises(ValueError, match="sample_rate_hz must be ≥ 2.5"):
        synthetic_record(preset("paper"), (9000.0, 9000.0), 1.0, sample_rate_hz=500.0)
    with pytest.raises(ValueError, match="sample_rate_hz must be > 0"):
        synthetic_record(preset("paper"), (9000.0, 9000.0), 1.0, sample_rate_hz=0.0)
    path = tmp_path / "short.csv"
    path.write_text("# load_ohm = 1e5\ntime_s,voltage_v,rpm\n" + "".join(f"{i / 1e4},0.1,1500\n" for i in range(100)))
    with pytest.raises(ValueError, match="too short for its lowest tone"):
        calibrate(preset("paper"), [read_record(path)])
