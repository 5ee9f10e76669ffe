"""``get_harvested_power`` lookup and the mission energy budget."""

from __future__ import annotations

import numpy as np
import pytest

from piezonav.harvest import build_lookup, build_model, get_harvested_power, preset, speed_response
from piezonav.harvest.inputs.mission_profile import FlightPhase, default_mission
from piezonav.harvest.inputs.presets import RpmGrid
from piezonav.harvest.studies.mission import PACK_J, mission_budget


@pytest.fixture(scope="module")
def lookup():
    return build_lookup(preset("paper"), "P3")


def test_lookup_matches_exact_model_between_grid_points(lookup):
    rpm = np.linspace(4003.0, 9997.0, 37)  # deliberately off the 10-RPM grid
    exact = speed_response(build_model(preset("paper").spec_for("P3")), rpm).power_w
    assert np.max(np.abs(lookup(rpm) / exact - 1)) < 5e-3


def test_lookup_is_vectorised_and_scalar_in_scalar_out(lookup):
    assert np.ndim(lookup(6000.0)) == 0
    assert lookup(np.array([[5200.0, 9000.0]])).shape == (1, 2)
    assert get_harvested_power([5200.0])[0] == pytest.approx(float(lookup(5200.0)))


def test_four_arms_is_four_times_one(lookup):
    four = build_lookup(preset("paper"), "P3", arms=4)
    assert four(7000.0) == pytest.approx(4 * lookup(7000.0))


def test_extrapolation_policy(lookup):
    with pytest.raises(ValueError, match="tabulated range"):
        lookup(3000.0)
    clamped = build_lookup(preset("paper"), "P3", rpm_grid=RpmGrid(5000, 6000, 11), extrapolate="clamp")
    assert clamped(12000.0) == pytest.approx(clamped(6000.0))
    with pytest.raises(ValueError, match="extrapolate"):
        build_lookup(extrapolate="linear")


@pytest.mark.parametrize("rpm", [0.0, -100.0, np.nan, np.inf])
def test_lookup_rejects_bad_rpm(lookup, rpm):
    with pytest.raises(ValueError, match="rpm"):
        lookup(rpm)


def test_default_mission_is_ten_minutes():
    assert sum(p.duration_s for p in default_mission()) == pytest.approx(600.0)


def test_constant_mission_energy_is_power_times_time(lookup):
    res = mission_budget(lookup, (FlightPhase("hover", 100.0, 5200.0),), arms=1)
    assert res["energy_total_j"] == pytest.approx(float(lookup(5200.0)) * 100.0, rel=1e-9)


def test_ramp_energy_is_the_integral(lookup):
    res = mission_budget(lookup, (FlightPhase("ramp", 60.0, 5000.0, 9000.0),), arms=1, dt_s=0.01)
    rpm = np.linspace(5000.0, 9000.0, 200001)
    assert res["energy_total_j"] == pytest.approx(np.mean(lookup(rpm)) * 60.0, rel=1e-4)


def test_equivalents_are_consistent(lookup):
    res = mission_budget(lookup)
    e = res["energy_total_j"]
    assert res["energy_total_j"] == pytest.approx(4 * res["energy_per_patch_j"])
    assert res["ble_transmissions"] == pytest.approx(e / 8e-6)
    assert res["altimeter_s"] == pytest.approx(e / 1e-3)
    assert res["pack_share_pct"] == pytest.approx(100 * e / PACK_J)
    assert PACK_J == pytest.approx(111_888.0)


@pytest.mark.parametrize("kwargs, field", [({"duration_s": 0}, "duration_s"), ({"rpm": -1}, "rpm"),
                                           ({"rpm_end": np.nan}, "rpm_end")])
def test_bad_phase(kwargs, field):
    args = {"name": "x", "duration_s": 10.0, "rpm": 5000.0} | kwargs
    with pytest.raises(ValueError, match=field):
        FlightPhase(**args)


def test_the_arm_table_is_a_power_table_with_one_tone_per_harmonic():
    study = preset("f450")                                        # the physical convention: several harmonics
    spec = study.spec_for(study.patches[0].name)
    table = build_lookup(study, spec.patch.name, rpm_grid=RpmGrid(5000, 6000, 11))
    model = build_model(spec)
    exact = speed_response(model, table.rpm)
    assert table.power_w.shape == (1, 1, exact.power_per_harmonic_w.shape[1], 11)
    assert table.tones[0] == "imbalance" and table.tones[1] == "thrust ripple ×1"
    direct = build_lookup(study, spec.patch.name, rpm_grid=RpmGrid(5000, 6000, 11), solver="direct").power_w[0, 0].T
    np.testing.assert_array_equal(table.power_w[0, 0].T, exact.power_per_harmonic_w)
    # the table solves in the clamped arm's modal basis, as speed_response does; the frame's direct solve of the same
    # equations agrees to the golden tolerance: P1's edges sit 0.5 mm from a node, and that sliver element costs the
    # modal basis digits (against a 40-digit solve of the same matrices direct is within 1.2e-6, modal 4.6e-6)
    np.testing.assert_allclose(table.power_w[0, 0].T, direct, rtol=1e-5)
    np.testing.assert_allclose(table(table.rpm), exact.power_w, rtol=1e-14)


def test_arms_are_independent_patches_each_on_its_own_motor(lookup):
    four = build_lookup(preset("paper"), "P3", arms=4)
    per_motor = four.per_motor()
    assert np.all(per_motor[~np.eye(4, dtype=bool)] == 0.0)        # no arm feels another's motor
    speeds = np.array([5000.0, 6000.0, 7000.0, 8000.0])
    np.testing.assert_allclose(four.harvest_w(speeds), [lookup(s) for s in speeds], rtol=1e-12)
    # one motor per patch: all in phase is the same as independent phases
    np.testing.assert_allclose(four.in_phase().power_w.sum(axis=(1, 2)), four.common_speed()["mean"], rtol=1e-12)
    assert four.patch("P3 arm 2")(6000.0) == pytest.approx(lookup(6000.0))
    with pytest.raises(ValueError, match="patch"):
        four.patch("P9")


def test_in_phase_motors_add_amplitudes_independent_ones_add_powers():
    from piezonav.harvest.coupled.power_table import PowerTable

    p = np.zeros((1, 2, 1, 2))
    p[0, :, 0, :] = [[1.0, 4.0], [4.0, 9.0]]                      # two motors on one patch, W
    table = PowerTable(np.array([1000.0, 2000.0]), p, ("a",), ("shaft",))
    np.testing.assert_allclose(table.common_speed()["mean"][0], [5.0, 13.0])
    np.testing.assert_allclose(table.common_speed()["envelope"][0], [9.0, 25.0])   # (√1 + √4)², (√4 + √9)²
    assert table(1500.0) == pytest.approx(9.0)
    np.testing.assert_allclose(table.harvest_w([1000.0, 2000.0]), [1.0 + 9.0])
