"""Rotor tones on the X-frame: directions, the 1-D model's response, footprint strain, tone superposition, the
coupled patches (through the library's path: :func:`frame_system` and :meth:`CoupledSystem.solve_direct`)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from piezonav.harvest.coupled import frame_coupled as rsp
from piezonav.harvest.coupled.power_table import PowerTable
from piezonav.harvest.inputs.frame_spec import FramePatch, FrameSpec, frame_preset
from piezonav.harvest.inputs.rotors import F450_SPINS, Rotor, four_root_patches
from piezonav.harvest.inputs.spec import ArmSpec, ExcitationSpec
from piezonav.harvest.structure import frame as fr
from piezonav.harvest.structure.arm_mesh import assemble, build_mesh
from piezonav.harvest.structure.damping import damping_ratios, rayleigh_coefficients
from piezonav.harvest.studies.mission import MISSION_RPM, frame_mission

ARM = ArmSpec()
ROTORS = [Rotor(6000.0, 0.3 * i, (-1) ** i) for i in range(4)]
PHYSICAL, PAPER = ExcitationSpec(convention="physical"), ExcitationSpec(convention="paper")
NO_DYNAMIC_IMBALANCE = ExcitationSpec(convention="physical", imbalance_height_m=0.0)


def _steady_state(frame, tone, alpha, beta):
    """The bare frame's steady state under ``tone`` (no patch: the structure alone), every node's six DOFs."""
    w = 2 * math.pi * tone.freq_hz
    dyn = frame.stiffness * (1 + 1j * w * beta) - frame.mass * (w**2 - 1j * w * alpha)
    return frame.full(np.linalg.solve(dyn, rsp.tone_force(frame, tone)))


def _tip(frame, shape, arm):
    """An arm tip's displacement in its own axes: (along the arm, across it in plane, out of plane)."""
    ids = frame.arm_nodes[arm]
    return fr.local_axes(frame.nodes_m[ids[0]], frame.nodes_m[ids[-1]]) @ shape[ids[-1], :3]


def _coupled(frame, patches, tone, alpha, beta, loads_ohm, circuit="separate", neutral_axis=False):
    """One tone's two-way coupled steady state: the frame's coupled system, solved directly."""
    system = rsp.frame_system(frame, patches, alpha, beta, neutral_axis)
    return system.solve_direct(tone.freq_hz, rsp.tone_force(frame, tone)[:, None], loads_ohm, circuit)


def test_thrust_ripple_on_a_clamped_arm_gives_the_one_arm_models_response():
    frame = fr.build_frame(frame_preset("paper-frame"))
    alpha, beta = rayleigh_coefficients(0.02, 57.68, 361.47)
    tone = next(t for t in rsp.rotor_tones(frame, ROTORS) if t.motor == 0 and t.source == "thrust ripple ×1")
    shape = _steady_state(frame, tone, alpha, beta)
    # 1-D: the same Hermite arm, same Rayleigh damping, the same vertical tip force
    k, m = assemble(build_mesh(ARM, None, 10))
    w = 2 * math.pi * tone.freq_hz
    f = np.zeros(k.shape[0], complex)
    f[-2] = tone.load[frame.arm_nodes[0][-1], 2]
    u = np.linalg.solve(k * (1 + 1j * w * beta) - m * (w**2 - 1j * w * alpha), f)
    tip = _tip(frame, shape, 0)
    assert tip[2] == pytest.approx(u[-2], rel=1e-9)
    assert abs(tip[0]) + abs(tip[1]) < 1e-12 * abs(tip[2])
    for arm in (1, 2, 3):                                   # a clamped hub decouples the arms
        assert np.abs(_tip(frame, shape, arm)).max() == 0.0


def test_static_imbalance_bends_the_arm_in_plane_and_a_centred_patch_sees_none_of_it():
    spec = replace(frame_preset("paper-frame"), motor_mass_kg=0.069, stations_m=(0.01, 0.06))
    frame = fr.build_frame(spec)
    tone = next(t for t in rsp.rotor_tones(frame, ROTORS, NO_DYNAMIC_IMBALANCE) if t.motor == 0 and t.source == "imbalance")
    shape = _steady_state(frame, tone, *rsp.default_damping(frame))
    tip = _tip(frame, shape, 0)
    assert abs(tip[2]) < 1e-9 * abs(tip[1])                 # nothing out of plane
    centred = rsp.footprint_strain_operator(frame, 0, 0.01, 0.06) @ shape.reshape(-1)
    offset = rsp.footprint_strain_operator(frame, 0, 0.01, 0.06, offset_m=0.004) @ shape.reshape(-1)
    in_plane_only = rsp.footprint_strain_operator(frame, 0, 0.01, 0.06, offset_m=0.004) - \
        rsp.footprint_strain_operator(frame, 0, 0.01, 0.06)
    assert abs(in_plane_only @ shape.reshape(-1)) > 10 * abs(centred) and abs(offset) > 10 * abs(centred)
    # what a centred footprint sees is the axial stretch alone: quasi-static F_along/EA (axial mode ≈ 1.6 kHz)
    ids = frame.arm_nodes[0]
    along = fr.local_axes(frame.nodes_m[ids[0]], frame.nodes_m[ids[-1]])[0] @ tone.load[ids[-1], :3]
    assert abs(centred) == pytest.approx(abs(along) / frame.sections[0].ea_n, rel=0.01)
    # a dynamic imbalance moment does bend it out of plane
    tone_d = next(t for t in rsp.rotor_tones(frame, ROTORS) if t.motor == 0 and t.source == "imbalance")
    assert abs(_tip(frame, _steady_state(frame, tone_d, *rsp.default_damping(frame)), 0)[2]) > 0


def test_rotating_force_turns_with_the_spin():
    frame = fr.build_frame(FrameSpec(n_elements=2))
    ccw, cw = (rsp.rotor_tones(frame, [Rotor(6000.0, 0.0, s)] * 4)[0].load for s in (1, -1))
    tip = frame.arm_nodes[0][-1]
    t = np.linspace(0, 1 / 100.0, 7)
    w = 2 * math.pi * 100.0
    for load, sense in ((ccw, 1), (cw, -1)):
        fx, fy = (np.real(load[tip, j] * np.exp(1j * w * t)) for j in (0, 1))
        angle = np.unwrap(np.arctan2(fy, fx))
        assert np.all(np.sign(np.diff(angle)) == sense)      # counter-clockwise: the angle grows


def test_footprint_strain_of_a_static_tip_load_matches_beam_theory():
    spec = FrameSpec(arm_angles_deg=(45.0,), n_elements=5, stations_m=(0.02, 0.07))
    frame = fr.build_frame(spec)
    force = 1.5
    shape = fr.static_deflection(frame, frame.arm_nodes[0][-1], np.array([0.0, 0.0, force]))
    eps = rsp.footprint_strain_operator(frame, 0, 0.02, 0.07) @ shape.reshape(-1)
    ei = ARM.flexural_rigidity_n_m2
    expected = -(ARM.thickness_m / 2) * force * (ARM.length_m - 0.045) / ei   # upper surface in compression
    assert eps == pytest.approx(expected, rel=1e-9)
    lower = rsp.footprint_strain_operator(frame, 0, 0.02, 0.07, surface="lower") @ shape.reshape(-1)
    assert lower == pytest.approx(-expected, rel=1e-9)


def test_tones_at_one_frequency_depend_on_phase_and_distinct_ones_add():
    """The table's phase rule: motors at one frequency average over independent uniform phases (Σ½|a|², the
    cross terms average out) and peak in phase ((Σ√P)²); a motor's tones at distinct frequencies add."""
    rpm = np.array([5000.0, 6000.0])
    opposed = PowerTable(rpm, np.full((1, 2, 1, 2), 0.5), ("p",), ("tone",)).common_speed()   # two |a| = 1
    np.testing.assert_allclose(opposed["mean"], 1.0)
    np.testing.assert_allclose(opposed["envelope"], 2.0)
    distinct = PowerTable(rpm, np.full((1, 1, 2, 2), 0.5), ("p",), ("a", "b")).common_speed()
    np.testing.assert_allclose(distinct["mean"], 1.0)
    np.testing.assert_allclose(distinct["envelope"], 1.0)
    rng = np.random.default_rng(0)                             # the mean is the average over random phases
    amps = np.array([1.0, 0.5, 0.25])
    phases = rng.uniform(0, 2 * np.pi, (20000, 3))
    mc = np.mean(0.5 * np.abs(np.sum(amps * np.exp(1j * phases), axis=1)) ** 2)
    table = PowerTable(rpm, np.broadcast_to(0.5 * amps[None, :, None, None] ** 2, (1, 3, 1, 2)), ("p",), ("tone",))
    assert mc == pytest.approx(table.common_speed()["mean"][0], rel=0.02)


@pytest.mark.parametrize("build, match", [
    (lambda: Rotor(0.0), "rotor.rpm"), (lambda: Rotor(5000.0, spin=2), "rotor.spin"),
    (lambda: ExcitationSpec(blade_pass_coefficients=(-0.1,)), "excitation.blade_pass_coefficients"),
    (lambda: rsp.rotor_tones(fr.build_frame(FrameSpec(n_elements=2)), ROTORS[:3]), "one motor per arm"),
    (lambda: rsp.footprint_strain_operator(fr.build_frame(FrameSpec(n_elements=5)), 0, 0.1, 0.3), "on the arm"),
    (lambda: rsp.footprint_strain_operator(fr.build_frame(FrameSpec(n_elements=5)), 0, 0.0, 0.049, 0.02), "offset_m"),
    (lambda: FrameSpec(stations_m=(0.3,)), "frame.stations_m"),
])
def test_bad_inputs_name_the_field(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def _tip_tone(frame, arms, force=1.0, freq=173.33) -> rsp.Tone:
    load = np.zeros((len(frame.nodes_m), 6), complex)
    for a in arms:
        load[frame.arm_nodes[a][-1], 2] = force
    return rsp.Tone(freq, 0, "tip force", load)


@pytest.mark.parametrize("load_ohm", [1e3, 1e5, 1e9])
def test_coupled_patch_reproduces_the_one_arm_model_under_its_assumption(load_ohm):
    from piezonav.harvest import build_model, preset
    from piezonav.harvest.coupled.arm_solvers import solve_harmonic, tip_force_vector

    model = build_model(replace(preset("paper").spec_for("P3"), load_ohm=load_ohm))
    patch = FramePatch()                                   # P3: 50 × 15 × 0.5 mm at x/L = 0.15, upper
    frame = fr.build_frame(FrameSpec(patches=(patch,)))
    one_arm = solve_harmonic(model, [173.33], tip_force_vector(model, 1.0))
    na = _coupled(frame, (patch,), _tip_tone(frame, [0]), model.alpha, model.beta, [load_ohm], neutral_axis=True)
    assert abs(na.voltages_v[0, 0]) == pytest.approx(abs(one_arm.voltage_v[0]), rel=1e-3)
    assert na.load_power_w[0, 0] == pytest.approx(one_arm.power_w[0], rel=2e-3)
    # with the stretch the patch's own stress induces (axial DOF free) the voltage is lower, by a few % once
    # the load is large enough for the voltage to act back on the structure
    full = _coupled(frame, (patch,), _tip_tone(frame, [0]), model.alpha, model.beta, [load_ohm])
    ratio = abs(full.voltages_v[0, 0]) / abs(one_arm.voltage_v[0])
    assert 0.95 < ratio < (0.99 if load_ohm >= 1e5 else 1.0)
    for r in (na, full):
        assert r.energy_balance_error[0] < 1e-7


def test_wiring_identities_for_two_identical_independent_patches():
    """Clamped hub: two identical arms are independent sources; in parallel into R each sees 2R, in series
    each sees R/2."""
    patches = (FramePatch(arm=0, name="a"), FramePatch(arm=2, name="b"))
    frame = fr.build_frame(FrameSpec(patches=patches))
    tone = _tip_tone(frame, [0, 2])
    ab = rayleigh_coefficients(0.02, 60.0, 380.0)
    r = 50e3
    sep_2r = _coupled(frame, patches, tone, *ab, [2 * r, 2 * r])
    sep_half = _coupled(frame, patches, tone, *ab, [r / 2, r / 2])
    par = _coupled(frame, patches, tone, *ab, r, circuit="parallel")
    ser = _coupled(frame, patches, tone, *ab, r, circuit="series")
    assert par.load_power_w[0, 0] == pytest.approx(sep_2r.load_power_w.sum(), rel=1e-9)
    assert ser.load_power_w[0, 0] == pytest.approx(sep_half.load_power_w.sum(), rel=1e-9)
    for res in (sep_2r, sep_half, par, ser):
        assert res.energy_balance_error[0] < 1e-7


def test_a_centred_patch_misses_in_plane_bending_an_offset_one_collects_it():
    centred, offset = FramePatch(name="c"), FramePatch(name="o", width_m=0.006, offset_m=0.005)
    powers = {}
    for patch in (centred, offset):
        frame = fr.build_frame(replace(frame_preset("paper-frame"), motor_mass_kg=0.069, patches=(patch,)))
        tone = next(t for t in rsp.rotor_tones(frame, ROTORS, NO_DYNAMIC_IMBALANCE)
                    if t.motor == 0 and t.source == "imbalance")
        res = _coupled(frame, (patch,), tone, *rsp.default_damping(frame), [100e3])
        assert res.energy_balance_error[0] < 1e-7
        powers[patch.name] = res.load_power_w[0, 0]
    assert powers["o"] > 50 * powers["c"]


@pytest.mark.parametrize("build, match", [
    (lambda: FrameSpec(patches=(FramePatch(start_m=0.2),)), "past the arm tip"),
    (lambda: FrameSpec(patches=(FramePatch(offset_m=0.002),)), "overhangs"),
    (lambda: FrameSpec(patches=(FramePatch(arm=4),)), "arm"),
    (lambda: FrameSpec(patches=(FramePatch(name="a"), FramePatch(name="b", start_m=0.03))), "overlap"),
    (lambda: FramePatch(surface="both"), "surface"),
])
def test_bad_patches_are_refused(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_bad_circuits_are_refused():
    patch = FramePatch()
    frame = fr.build_frame(FrameSpec(patches=(patch,)))
    with pytest.raises(ValueError, match="circuit"):
        _coupled(frame, (patch,), _tip_tone(frame, [0]), 1.0, 1e-5, [1e5], circuit="bridge")
    with pytest.raises(ValueError, match="loads_ohm"):
        _coupled(frame, (patch,), _tip_tone(frame, [0]), 1.0, 1e-5, [1e5, 1e5])
    with pytest.raises(ValueError, match="loads_ohm"):
        _coupled(frame, (patch,), _tip_tone(frame, [0]), 1.0, 1e-5, [-1.0])


RPMS = np.array([4600.0, 5200.0, 7100.0, 9000.0])


def test_paper_frame_table_and_mission_are_the_one_arm_model_times_four_under_its_assumptions():
    from piezonav.harvest import build_model, preset, speed_response
    from piezonav.harvest.coupled.arm_table import build_lookup
    from piezonav.harvest.studies.mission import mission_budget

    spec = replace(frame_preset("paper-frame"), patches=four_root_patches())
    frame = fr.build_frame(spec)
    one_arm_model = build_model(preset("paper").spec_for("P3"))       # its Rayleigh fit (modes 1–2 of the arm)
    table = rsp.power_table(frame, spec.patches, np.linspace(4000, 10000, 61), PAPER,
                            neutral_axis=True, damping=(one_arm_model.alpha, one_arm_model.beta))
    per_motor = table.per_motor()
    exact = speed_response(one_arm_model, table.rpm).power_w  # paper preset, P3, 100 kΩ, every harmonic
    # < 0.5 %: the frame keeps the axial inertia through which a composite section bends about its neutral
    # axis (it shifts the second mode by ~1e-5, which the ζ = 0.02 response near 370 Hz amplifies)
    np.testing.assert_allclose(per_motor[0, 0], exact, rtol=5e-3)
    np.testing.assert_allclose(per_motor[0, 0][table.rpm <= 7100], exact[table.rpm <= 7100], rtol=1e-3)
    off_diagonal = per_motor[~np.eye(4, dtype=bool)]
    assert np.all(off_diagonal == 0.0)                        # a clamped hub decouples the arms
    mission = frame_mission(table)
    four = mission_budget(build_lookup(), arms=4)["energy_total_j"]           # the single-arm × 4 shortcut
    assert mission["mean"]["energy_total_j"] == pytest.approx(four, rel=5e-3)   # both tables interpolated
    assert mission["envelope"]["energy_total_j"] == pytest.approx(mission["mean"]["energy_total_j"], rel=1e-12)


def test_one_arm_physical_convention_is_the_frames_out_of_plane_forcing_on_a_clamped_arm():
    """The one-arm ``physical`` preset (dynamic-imbalance moment at shaft, thrust ripple at blade pass) is
    what the frame's rotating forces do to a centred root patch on a clamped arm: the static imbalance's
    in-plane bending cancels across the patch and, under the one-arm model's neutral-axis assumption, its
    axial pull is not seen either."""
    from piezonav.harvest import build_model, preset, speed_response

    study = preset("f450")
    model = build_model(replace(study.spec_for("P3"), n_elements=10))
    spec = replace(frame_preset("paper-frame"), patches=(FramePatch(name="P3"),))
    frame = fr.build_frame(spec)
    rpm = np.array([5200.0, 7100.0, 9000.0])
    table = rsp.power_table(frame, spec.patches, rpm, PHYSICAL, neutral_axis=True,
                            damping=(model.alpha, model.beta))
    one_arm = speed_response(model, rpm)
    np.testing.assert_allclose(table.per_motor()[0, 0], one_arm.power_w, rtol=5e-3)
    # and source by source: shaft-frequency moment, then each blade-pass harmonic (≤ 1.5 %: the frame's
    # composite section keeps its axial inertia, which matters most for the 600 Hz harmonic past mode 2)
    per_h = one_arm.harmonic.power_w.reshape(one_arm.harmonic_freqs_hz.shape)
    np.testing.assert_allclose(table.power_w[0, 0].T, per_h, rtol=1.5e-2)
    assert not one_arm.harmonic_forces_n[:, 0].any() and one_arm.harmonic_moments_n_m[:, 0].all()


def test_a_free_hub_couples_the_arms_and_phases_then_matter():
    spec = replace(frame_preset("paper-frame"), hub="free", patches=four_root_patches())
    frame = fr.build_frame(spec)
    table = rsp.power_table(frame, spec.patches, RPMS, PAPER)
    per_motor = table.per_motor()
    assert np.all(per_motor[0, 1:] > 0)                       # every motor now feeds patch 1
    cs = table.common_speed()
    assert np.all(cs["envelope"] >= cs["mean"] * (1 - 1e-12)) and np.any(cs["envelope"] > 1.5 * cs["mean"])
    # linearity: two motors together at given phases = the sum of their separate voltages (|Σ V|²/2)
    alpha, beta = rsp.default_damping(frame)
    rotors = [Rotor(6000.0, ph, s) for ph, s in zip((0.0, 1.0, 2.0, 3.0), F450_SPINS, strict=True)]
    tones = [t for t in rsp.rotor_tones(frame, rotors, PAPER) if t.motor in (0, 1)]
    alone = [_coupled(frame, spec.patches, t, alpha, beta, [100e3] * 4).voltages_v[0, 0] for t in tones]
    both = _coupled(frame, spec.patches, rsp.Tone(tones[0].freq_hz, -1, "both", tones[0].load + tones[1].load),
                    alpha, beta, [100e3] * 4)
    given = 0.5 * abs(sum(alone)) ** 2
    assert 0.5 * abs(both.voltages_v[0, 0]) ** 2 == pytest.approx(given, rel=1e-9)


def test_power_table_gives_each_patch_its_harvest_with_four_motors_at_four_speeds():
    """The env's use of P_ij: motors at different speeds excite distinct frequencies, so patch i harvests
    Σ_j P_ij(rpm_j) whatever their phases — checked against one solve of all four rotors' tones together."""
    spec = replace(frame_preset("f450-frame"), n_elements=8, patches=four_root_patches())
    frame = fr.build_frame(spec)
    speeds = [5200.0, 5600.0, 4800.0, 6000.0]
    table = rsp.power_table(frame, spec.patches, np.arange(4800.0, 6001.0, 400.0))
    rng = np.random.default_rng(3)
    rotors = [Rotor(r, rng.uniform(0, 2 * math.pi), F450_SPINS[a]) for a, r in enumerate(speeds)]
    damping = rsp.default_damping(frame)
    direct = np.zeros(4)
    for tone in rsp.rotor_tones(frame, rotors):             # every tone has its own frequency: powers add
        res = _coupled(frame, spec.patches, tone, *damping, [100e3] * 4)
        assert res.energy_balance_error[0] < 1e-9
        direct += res.load_power_w[0]
    np.testing.assert_allclose(table.harvest_w(speeds), direct, rtol=1e-9)
    assert table.harvest_w(np.array([speeds, speeds])).shape == (2, 4)
    # off the grid: linear interpolation between tabulated speeds; outside it: an error naming the range
    mid = table.harvest_w([5000.0] * 4)
    assert np.all(mid <= np.maximum(table.harvest_w([4800.0] * 4), table.harvest_w([5200.0] * 4)))
    with pytest.raises(ValueError, match=r"tabulated range \[4800, 6000\]"):
        table.harvest_w([4000.0, 5200.0, 5200.0, 5200.0])
    with pytest.raises(ValueError, match="one speed per motor"):
        table.harvest_w([5200.0, 5200.0])


def test_power_table_json_round_trip_and_foreign_files():
    spec = replace(frame_preset("paper-frame"), n_elements=6, patches=four_root_patches())
    table = rsp.power_table(fr.build_frame(spec), spec.patches, [5000.0, 6000.0, 7000.0])
    back = PowerTable.from_json(table.to_json(preset="paper-frame"))
    np.testing.assert_array_equal(back.power_w, table.power_w)
    assert back.patches == table.patches and back.tones == table.tones
    good = table.to_json()
    for bad, match in (({"format": "x"}, "not a piezonav frame power table"),
                       ({**good, "rpm": [7000.0, 6000.0, 5000.0]}, "increasing"),
                       ({**good, "power_w": [[[[1.0]]]]}, "patches × motors × tones × rpm"),
                       ({k: v for k, v in good.items() if k != "tones"}, "missing or malformed"),
                       ({**good, "power_w": (-table.power_w).tolist()}, "finite and ≥ 0")):
        with pytest.raises(ValueError, match=match):
            PowerTable.from_json(bad)


def test_mission_grid_holds_every_steady_phase_speed_and_the_mission_converges_on_it():
    from piezonav.harvest.inputs.mission_profile import default_mission

    for phase in default_mission():
        assert np.min(np.abs(MISSION_RPM - phase.rpm)) < 1e-9
    spec = replace(frame_preset("paper-frame"), hub="free", n_elements=6, patches=four_root_patches())
    frame = fr.build_frame(spec)
    paper = PAPER
    coarse = frame_mission(rsp.power_table(frame, spec.patches, MISSION_RPM, paper))
    fine = frame_mission(rsp.power_table(frame, spec.patches, np.arange(4400.0, 9201.0, 25.0), paper))
    # only the landing ramp (5,200 → 4,600 RPM, 10 s) is interpolated
    assert coarse["mean"]["energy_total_j"] == pytest.approx(fine["mean"]["energy_total_j"], rel=1e-4)


@pytest.mark.parametrize("f1, f2", [(57.68, 361.47), (60.0, 60.0), (10.0, 1000.0)])
def test_the_rayleigh_fit_meets_zeta_at_both_frequencies_and_stays_below_it_between(f1, f2):
    alpha, beta = rayleigh_coefficients(0.02, f1, f2)
    w = 2 * math.pi * np.array([f1, f2, math.sqrt(f1 * f2), 0.5 * f1, 2 * f2])
    z = damping_ratios(alpha, beta, w)
    assert z[:2] == pytest.approx([0.02, 0.02], rel=1e-12)
    if f1 != f2:
        assert z[2] < 0.02 and z[3] > 0.02 and z[4] > 0.02             # ζ(ω) is convex with its minimum between
    with pytest.raises(ValueError, match="damping.zeta"):
        rayleigh_coefficients(1.0, f1, f2)
