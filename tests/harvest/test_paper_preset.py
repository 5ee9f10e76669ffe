"""The ``paper`` preset reproduces the paper's Section-2 Tables 2, 4 and 5 to the printed digits."""

from __future__ import annotations

import numpy as np
import pytest

from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.studies import section2 as studies

TABLE4_FE_HZ = (57.68, 361.47, 1012.34, 1985.17, 3286.77, 4923.95)
# Table 5 (and Table 2's force column): condition, f_exc [Hz], F [mN], r, U_tip [µm], "U_mid" [µm].
TABLE5 = {
    "hover": (173.3, 593.1, 3.00, 45.89, 26.14),
    "climb": (236.7, 1105.6, 4.10, 13.84, 42.49),
    "max_throttle": (300.0, 1776.5, 5.20, 76.88, 99.04),
}


def test_paper_preset_is_as_specified(paper_study):
    base = paper_study.base
    assert base.n_elements == 10
    assert base.damping.zeta == pytest.approx(0.02, rel=1e-9) and tuple(base.damping.modes) == (1, 2)
    assert base.excitation.convention == "paper"
    assert paper_study.conditions == pytest.approx({"hover": 5200.0, "climb": 7100.0, "max_throttle": 9000.0}, rel=1e-9)


def test_table4_fe_frequencies(paper_study):
    table = studies.modal_table(paper_study)
    assert [row["mode"] for row in table] == [1, 2, 3, 4, 5, 6]
    assert [round(row["fe_hz"], 2) for row in table] == list(TABLE4_FE_HZ)
    # The FE column is above the exact Euler-Bernoulli frequencies (error grows with mode number).
    errors = [row["error_pct"] for row in table]
    assert all(e > 0 for e in errors)
    assert errors == sorted(errors)


def test_table2_forces_and_frequencies(paper_study):
    rpm = np.array(list(paper_study.conditions.values()))
    freqs, forces, moments = harmonics(paper_study.base.excitation, rpm)
    assert freqs.shape == forces.shape == (3, 1)
    assert not moments.any()
    for i, (f_exc, force_mn, *_rest) in enumerate(TABLE5.values()):
        assert round(freqs[i, 0], 1) == f_exc
        assert round(1e3 * forces[i, 0], 1) == force_mn
    # F ∝ RPM²: max throttle / hover = (9000/5200)².
    assert forces[2, 0] / forces[0, 0] == pytest.approx((9000 / 5200) ** 2, rel=1e-12)


def test_table5_displacements(paper_study):
    rows = studies.response_table(paper_study)
    assert [row["condition"] for row in rows] == list(TABLE5)
    for row, (f_exc, force_mn, ratio, u_tip, u_mid) in zip(rows, TABLE5.values(), strict=True):
        assert round(row["f_exc_hz"], 1) == f_exc
        assert round(1e3 * row["force_n"], 1) == force_mn
        # The paper divides its rounded f_exc by f₁ (hover: 173.3/57.68 = 3.004 → "3.00"; exact 3.005).
        assert abs(row["frequency_ratio"] - ratio) < 0.006
        assert round(1e6 * row["tip_displacement_m"], 2) == u_tip
        # The paper's "U_mid" is reproduced at x = 0.4·L, not at mid-span.
        assert round(1e6 * row["x04_displacement_m"], 2) == u_mid
        assert round(1e6 * row["mid_displacement_m"], 2) != u_mid


def test_table5_uses_the_bare_arm(paper_study):
    """Table 5 is a bare-arm result: the default patch would stiffen the arm and change it."""
    bare = studies.response_table(paper_study)
    patched = studies.response_table(paper_study, with_patch=True)
    for b, p in zip(bare, patched, strict=True):
        assert b["force_n"] == p["force_n"]
        assert abs(p["tip_displacement_m"] / b["tip_displacement_m"] - 1) > 1e-3
