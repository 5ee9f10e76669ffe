"""The Section-2 studies: modal table, convergence, response table, FRFs, patch comparison, RPM sweep.

Each function takes a :class:`~piezonav.harvest.inputs.presets.Study` and returns plain dicts/arrays in SI
units (keys carry the unit), ready for the CLI's tables and JSON and for the report.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_response import speed_response
from piezonav.harvest.coupled.arm_solvers import along_arm, open_circuit_frequencies_hz, solve_harmonic, tip_force_vector
from piezonav.harvest.inputs.presets import PAPER_RPM_TABLE, Study
from piezonav.harvest.structure.closed_form import cantilever_frequencies_hz
from piezonav.harvest.studies.paper_model import paper_formula_power
from piezonav.validation import require_int_range


def modal_table(study: Study, n_elements: int | None = None, n_modes: int = 6) -> list[dict]:
    """FE vs closed-form natural frequencies of the bare arm (Table 4)."""
    spec = study.base.with_patch(None)
    if n_elements is not None:
        require_int_range("n_elements", n_elements, 1, 2000)
        spec = replace(spec, n_elements=n_elements)
    n_dofs = 2 * spec.n_elements
    require_int_range(f"n_modes (2 per element, n_elements = {spec.n_elements})", n_modes, 1, n_dofs)
    model = build_model(spec)
    arm = spec.arm
    exact = cantilever_frequencies_hz(arm.flexural_rigidity_n_m2, arm.mass_per_length_kg_m, arm.length_m, n_modes)
    fe = model.freqs_hz[:n_modes]
    return [
        {
            "mode": r + 1,
            "fe_hz": float(fe[r]),
            "closed_form_hz": float(exact[r]),
            "error_pct": float(100 * (fe[r] - exact[r]) / exact[r]),
        }
        for r in range(n_modes)
    ]


def convergence_study(study: Study, element_counts=(1, 2, 4, 8, 16, 32, 64), n_modes: int = 4) -> dict:
    """Relative error of the first ``n_modes`` FE frequencies vs the closed form for each mesh, beside the
    round-off bound of each FE frequency, ``round_off_pct`` = 100·ε·λ_max/(2λ_r) (a symmetric eigen solve
    resolves λ_r to ε·‖K‖·‖M⁻¹‖ ≈ ε·λ_max; the frequency to half that, relatively). A fine mesh's stiffest mode
    grows as n⁴, so below some error the table shows round-off, not the mesh: on the paper arm mode 1 at 32
    elements (9.6e-7 % against a bound of 3.4e-6 %), which a 1e-12 change of the inputs moves by 30 %."""
    rows = []
    for n in element_counts:
        table = modal_table(study, n_elements=int(n), n_modes=min(n_modes, 2 * int(n)))
        w = build_model(replace(study.base.with_patch(None), n_elements=int(n))).omegas_rad_s
        bound = [50.0 * np.finfo(float).eps * (w[-1] / w[r]) ** 2 for r in range(len(table))]
        rows.append({"n_elements": int(n), "error_pct": [row["error_pct"] for row in table], "round_off_pct": bound})
    return {"n_modes": n_modes, "rows": rows}


def response_table(study: Study, with_patch: bool = False) -> list[dict]:
    """Table 5: tip and along-arm displacement at each operating condition (bare arm by default).

    ``dynamic_amplification`` = U_tip / U_static with U_static = F·L³/(3EI) of the same force;
    ``sdof_daf`` = 1/|1 − r²| with r = f_exc/f₁ is the single-mode formula the paper's DAF column uses.
    ``mid_displacement_m`` is at x = L/2; ``x04_displacement_m`` at x = 0.4·L (the paper's "U_mid").
    """
    spec = study.base if with_patch else study.base.with_patch(None)
    model = build_model(spec)
    rpm = np.array(list(study.conditions.values()))
    resp = speed_response(model, rpm)
    length = spec.arm.length_m
    x = np.array([0.4 * length, 0.5 * length])
    fields = along_arm(model, resp.harmonic, x)
    per_h = np.abs(fields.displacement_m).reshape(*resp.harmonic_freqs_hz.shape, 2)
    amp = np.sqrt((per_h**2).sum(axis=1))
    f1 = model.freqs_hz[0]
    ei = spec.arm.flexural_rigidity_n_m2
    rows = []
    for i, (name, r) in enumerate(study.conditions.items()):
        f_exc = resp.harmonic_freqs_hz[i, 0] if spec.excitation.convention == "paper" else resp.harmonic_freqs_hz[i, 1]
        force = float(np.sqrt((resp.harmonic_forces_n[i] ** 2).sum()))
        tip = float(resp.dof_amplitude(model.tip_dof)[i])
        ratio = f_exc / f1
        rows.append(
            {
                "condition": name,
                "rpm": float(r),
                "f_exc_hz": float(f_exc),
                "force_n": force,
                "tip_displacement_m": tip,
                "mid_displacement_m": float(amp[i, 1]),
                "x04_displacement_m": float(amp[i, 0]),
                "frequency_ratio": float(ratio),
                "dynamic_amplification": tip / (force * length**3 / (3 * ei)),
                "sdof_daf": float(1.0 / abs(1.0 - ratio**2)),
            }
        )
    return rows


def frf(study: Study, with_patch: bool = True) -> dict:
    """Unit-force tip FRF over the study's grid: tip receptance [m/N], voltage [V/N], power [W/N²]."""
    spec = study.base if with_patch else study.base.with_patch(None)
    model = build_model(spec)
    freqs = study.frequency_grid.values()
    res = solve_harmonic(model, freqs, tip_force_vector(model, 1.0))
    return {
        "freq_hz": freqs,
        "tip_receptance_m_per_n": np.abs(res.displacement[:, model.tip_dof]),
        "voltage_v_per_n": np.abs(res.voltage_v),
        "power_w_per_n2": res.power_w,
        "natural_freqs_hz": model.freqs_hz[:4],
        "energy_balance_error_max": float(res.energy_balance_error.max()),
    }


def strain_along_arm(study: Study, n_points: int = 200, with_patch: bool = False) -> dict:
    """Surface-strain amplitude along the arm at each operating condition (bare arm by default)."""
    spec = study.base if with_patch else study.base.with_patch(None)
    model = build_model(spec)
    rpm = np.array(list(study.conditions.values()))
    resp = speed_response(model, rpm)
    x = np.linspace(0.0, spec.arm.length_m, n_points)
    f = along_arm(model, resp.harmonic, x)
    shape = (*resp.harmonic_freqs_hz.shape, n_points)
    strain = np.sqrt((np.abs(f.surface_strain).reshape(shape) ** 2).sum(axis=1))
    disp = np.sqrt((np.abs(f.displacement_m).reshape(shape) ** 2).sum(axis=1))
    return {"x_m": x, "conditions": list(study.conditions), "surface_strain": strain, "displacement_m": disp}


def patch_table(study: Study) -> list[dict]:
    """Table 6: coupled power at every patch × condition, with the paper-formula power beside it."""
    rpm = np.array(list(study.conditions.values()))
    rows = []
    for patch in study.patches:
        spec = study.spec_for(patch)
        model = build_model(spec)
        resp = speed_response(model, rpm)
        row = {
            "patch": patch.name,
            "description": patch.description,
            "start_m": patch.start_m,
            "end_m": patch.end_m,
            "center_fraction": patch.center_m / spec.arm.length_m,
            "surface": patch.surface,
            "power_w": {},
            "voltage_v": {},
            "paper_formula_power_w": {},
            "energy_balance_error_max": float(resp.energy_balance_error.max()),
        }
        paper = paper_formula_power(spec, rpm)
        for i, name in enumerate(study.conditions):
            row["power_w"][name] = float(resp.power_w[i])
            row["voltage_v"][name] = float(resp.voltage_amplitude_v[i])
            row["paper_formula_power_w"][name] = float(paper.power_w[i])
        row["average_power_w"] = float(np.mean(resp.power_w))
        row["paper_formula_average_w"] = float(np.mean(paper.power_w))
        rows.append(row)
    return rows


def rpm_sweep(study: Study, patch: str | None = None, rpm: np.ndarray | None = None) -> dict:
    """Coupled power, voltage and tip displacement vs RPM for one patch (default: the study's patch)."""
    spec = study.spec_for(patch) if patch is not None else study.base
    model = build_model(spec)
    rpm = study.rpm_grid.values() if rpm is None else np.asarray(rpm, float)
    resp = speed_response(model, rpm)
    return {
        "patch": spec.patch.name if spec.patch else None,
        "rpm": resp.rpm,
        "f_exc_hz": resp.harmonic_freqs_hz[:, 0],
        "power_w": resp.power_w,
        "voltage_v": resp.voltage_amplitude_v,
        "tip_displacement_m": resp.dof_amplitude(model.tip_dof),
        "energy_balance_error_max": float(resp.energy_balance_error.max()),
    }


def table7(study: Study, patch: str = "P1") -> list[dict]:
    """Table 7: power at ``patch`` (the paper: P1) at the paper's seven speeds; bare-arm tip displacement."""
    rpm = np.array(PAPER_RPM_TABLE)
    spec = study.spec_for(patch)
    coupled = rpm_sweep(study, patch, rpm)
    bare = build_model(spec.with_patch(None))
    bare_resp = speed_response(bare, rpm)
    paper = paper_formula_power(spec, rpm)
    f1 = bare.freqs_hz[0]
    rows = []
    for i, r in enumerate(rpm):
        rows.append(
            {
                "rpm": float(r),
                "f_exc_hz": float(bare_resp.harmonic_freqs_hz[i, 0]),
                "force_n": float(np.sqrt((bare_resp.harmonic_forces_n[i] ** 2).sum())),
                "tip_displacement_m": float(bare_resp.dof_amplitude(bare.tip_dof)[i]),
                "frequency_ratio": float(bare_resp.harmonic_freqs_hz[i, 0] / f1),
                "power_w": float(coupled["power_w"][i]),
                "paper_formula_power_w": float(paper.power_w[i]),
            }
        )
    return rows


def circuit_summary(study: Study) -> dict:
    """Short- and open-circuit resonances, capacitance and the optimal load at each condition."""
    from piezonav.harvest.coupled.optimal_load import optimal_load_curve, optimal_load_ohm

    model = build_model(study.base)
    if not model.has_patch:
        raise ValueError("circuit summary needs a patch")
    rows = {name: optimal_load_ohm(study.base, rpm) for name, rpm in study.conditions.items()}
    return {
        "capacitance_f": model.capacitance_f,
        "short_circuit_hz": model.freqs_hz[:3],
        "open_circuit_hz": open_circuit_frequencies_hz(model, 3),
        "k31_implied": study.base.patch.material.k31,
        "k31_nominal": study.base.patch.material.k31_nominal,
        "optimal_load": rows,
        "optimal_load_vs_frequency": optimal_load_curve(study.base, np.linspace(*study.frequency_grid.values()[[0, -1]], 200)),
    }
