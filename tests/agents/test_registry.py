"""The algorithm registry: every algorithm provides what the training driver asks of it (the ``Algorithm``
protocol), both presets, and static fields that are fields of its config."""

from __future__ import annotations

import dataclasses

import pytest

from piezonav.agents.registry import ALGORITHM_MEMBERS, ALGORITHMS, PRESET_NAMES, Algorithm, get_algorithm, make_config


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
def test_each_algorithm_provides_the_protocol(name):
    mod = get_algorithm(name)
    missing = [m for m in ALGORITHM_MEMBERS if not hasattr(mod, m)]
    assert not missing, f"{name} lacks {missing}"
    assert set(mod.PRESETS) == set(PRESET_NAMES)
    fields = {f.name for f in dataclasses.fields(mod.Config)}
    assert set(mod.STATIC_FIELDS) <= fields
    for preset in PRESET_NAMES:
        assert set(mod.PRESETS[preset]) <= fields
        assert isinstance(make_config(name, preset=preset), mod.Config)
    from piezonav.agents.policy import ONNX_HEADS

    assert isinstance(mod.LABEL, str) and isinstance(mod.DISCRETE, bool) and mod.ACTOR_HEAD in ONNX_HEADS
    for sweep in ("lr", "batch_size", "buffer_size"):          # every override is of config fields
        assert set(mod.sweep_override(sweep, 64) or {}) <= fields


def test_what_the_protocol_says_of_the_three():
    assert [(get_algorithm(a).LABEL, get_algorithm(a).DISCRETE, get_algorithm(a).ACTOR_HEAD) for a in ALGORITHMS] == [
        ("SAC", False, "tanh_first_half"), ("PPO", False, "tanh"), ("DQN", True, "argmax")]
    assert [get_algorithm(a).sweep_override("batch_size", 64) for a in ALGORITHMS] == [
        {"batch_size": 64}, {"num_minibatches": 32}, {"batch_size": 64}]
    assert [get_algorithm(a).sweep_override("buffer_size", 10_000) for a in ALGORITHMS] == [
        {"buffer_size": 10_000}, None, {"buffer_size": 10_000}]
    assert all(get_algorithm(a).sweep_override("lr", 1e-3) == {"lr": 1e-3} for a in ALGORITHMS)


def test_the_member_list_is_the_protocol():
    declared = {n for n in vars(Algorithm) if not n.startswith("_")} | set(Algorithm.__annotations__)
    assert declared == set(ALGORITHM_MEMBERS)


def test_unknown_names_are_one_line_errors():
    with pytest.raises(ValueError, match="algo = 'a2c' is invalid; allowed: sac, ppo, dqn"):
        get_algorithm("a2c")
    with pytest.raises(ValueError, match="preset = 'fast' is invalid"):
        make_config("sac", preset="fast")


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
def test_vehicle_defaults_change_only_the_default_preset_and_yield_to_overrides(name):
    mod = get_algorithm(name)
    for dynamics, changes in mod.DYNAMICS_DEFAULTS.items():
        on, off = make_config(name, dynamics=dynamics), make_config(name)
        assert dynamics != "point-mass" and changes
        assert {k: getattr(on, k) for k in changes} == changes
        differ = {f for f in on.__dataclass_fields__ if getattr(on, f) != getattr(off, f)}
        assert differ <= set(changes)
        assert make_config(name, preset="paper", dynamics=dynamics) == make_config(name, preset="paper")
        field, value = next(iter(changes.items()))
        assert getattr(make_config(name, {field: getattr(off, field)}, dynamics=dynamics), field) == getattr(off, field)
    assert make_config(name, dynamics="point-mass") == make_config(name)


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
def test_default_budgets_are_the_papers_on_the_point_mass_and_whole_iterations_within_300k_on_the_quadrotor(name):
    from piezonav.agents.registry import PAPER_STEPS, default_steps

    mod = get_algorithm(name)
    assert default_steps(name) == PAPER_STEPS == 200_000
    assert default_steps(name, "quadrotor", preset="paper") == PAPER_STEPS
    quad = default_steps(name, "quadrotor")
    assert PAPER_STEPS <= quad <= 300_000                       # issue 20's budget for the quadrotor
    assert quad % mod.steps_per_iteration(make_config(name, dynamics="quadrotor")) == 0
    from piezonav.experiments.matrix import experiment_matrix
    cells = {c.name: c for c in experiment_matrix("full", dynamics="quadrotor")}
    assert cells[f"quadrotor-main/{name}"].steps == quad       # the full matrix trains what `train` does
