"""§2.11: sensitivity of harvested power to the model's inputs.

One-at-a-time (tornado): each parameter scaled by 1 ± ``delta`` with the others at nominal. Global:
Sobol first-order and total indices (SALib, Saltelli/Sobol' sampling) with every parameter uniform in
[1 − delta, 1 + delta] × nominal. The quantity is the coupled power at one patch and one condition.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from SALib.analyze import sobol as sobol_analyze
from SALib.sample import sobol as sobol_sample

from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_response import speed_response
from piezonav.harvest.inputs.presets import Study
from piezonav.harvest.inputs.spec import HarvesterSpec
from piezonav.validation import require_int_range, require_range

PARAMETERS = {
    "d31": "patch d31",
    "E_pzt": "patch Young's modulus",
    "eps_r": "patch permittivity ε33ᵀ/ε0",
    "t_pzt": "patch thickness",
    "E_arm": "arm Young's modulus",
    "rho_arm": "arm density",
    "h_arm": "arm thickness",
    "zeta": "damping ratio",
    "R_load": "load resistance",
}


def scaled_spec(spec: HarvesterSpec, factors: dict[str, float]) -> HarvesterSpec:
    """``spec`` with each named parameter multiplied by its factor."""
    unknown = set(factors) - set(PARAMETERS)
    if unknown:
        raise ValueError(f"sensitivity parameters must be among {', '.join(PARAMETERS)}; got {sorted(unknown)}")
    g = {k: 1.0 for k in PARAMETERS} | factors
    patch = spec.patch
    pm = patch.material
    material = replace(
        pm,
        d31_m_per_v=pm.d31_m_per_v * g["d31"],
        youngs_modulus_pa=pm.youngs_modulus_pa * g["E_pzt"],
        relative_permittivity_t=pm.relative_permittivity_t * g["eps_r"],
    )
    patch = replace(patch, material=material, thickness_m=patch.thickness_m * g["t_pzt"])
    am = spec.arm.material
    arm = replace(
        spec.arm,
        thickness_m=spec.arm.thickness_m * g["h_arm"],
        material=replace(am, youngs_modulus_pa=am.youngs_modulus_pa * g["E_arm"], density_kg_m3=am.density_kg_m3 * g["rho_arm"]),
    )
    return replace(
        spec,
        arm=arm,
        patch=patch,
        damping=replace(spec.damping, zeta=spec.damping.zeta * g["zeta"]),
        load_ohm=spec.load_ohm * g["R_load"],
    )


def _power(spec: HarvesterSpec, rpm: float) -> float:
    return float(speed_response(build_model(spec), [rpm]).power_w[0])


def _setup(study: Study, condition: str, delta: float) -> tuple[HarvesterSpec, float]:
    if condition not in study.conditions:
        raise ValueError(f"condition must be one of {', '.join(study.conditions)}; got {condition!r}")
    require_range("delta", delta, 0.0, 0.5, closed=False)
    if study.base.patch is None:
        raise ValueError("sensitivity needs a patch")
    return study.base, study.conditions[condition]


def one_at_a_time(study: Study, condition: str = "hover", delta: float = 0.10) -> dict:
    """Tornado data: % change of power for each parameter at 1 − delta and 1 + delta."""
    spec, rpm = _setup(study, condition, delta)
    nominal = _power(spec, rpm)
    rows = []
    for name, label in PARAMETERS.items():
        low = _power(scaled_spec(spec, {name: 1 - delta}), rpm)
        high = _power(scaled_spec(spec, {name: 1 + delta}), rpm)
        rows.append(
            {
                "parameter": name,
                "label": label,
                "low_change_pct": 100 * (low / nominal - 1),
                "high_change_pct": 100 * (high / nominal - 1),
            }
        )
    rows.sort(key=lambda r: -max(abs(r["low_change_pct"]), abs(r["high_change_pct"])))
    return {"condition": condition, "rpm": rpm, "delta": delta, "nominal_power_w": nominal, "rows": rows}


def sobol_indices(study: Study, condition: str = "hover", delta: float = 0.10, n_base: int = 128, seed: int = 0) -> dict:
    """First-order (S1) and total (ST) Sobol indices with their 95 % confidence half-widths (bootstrap); the same
    ``seed`` (≥ 0) gives the same indices and intervals."""
    spec, rpm = _setup(study, condition, delta)
    require_int_range("n_base", n_base, 8, 1 << 16)
    require_int_range("seed", seed, 0, 2**31 - 2)
    if n_base & (n_base - 1):
        raise ValueError(f"n_base must be a power of 2 for Sobol' sampling, got {n_base}")
    names = list(PARAMETERS)
    problem = {"num_vars": len(names), "names": names, "bounds": [[1 - delta, 1 + delta]] * len(names)}
    x = sobol_sample.sample(problem, n_base, calc_second_order=False, seed=seed)
    y = np.array([_power(scaled_spec(spec, dict(zip(names, row, strict=True))), rpm) for row in x])
    # the bootstrap of the confidence intervals gets its own seed, never 0: SALib skips a falsy seed (``if seed:``)
    # and would draw the intervals from an unseeded generator
    si = sobol_analyze.analyze(problem, y, calc_second_order=False, seed=seed + 1)
    rows = [
        {
            "parameter": n,
            "label": PARAMETERS[n],
            "S1": float(si["S1"][i]),
            "S1_conf": float(si["S1_conf"][i]),
            "ST": float(si["ST"][i]),
            "ST_conf": float(si["ST_conf"][i]),
        }
        for i, n in enumerate(names)
    ]
    rows.sort(key=lambda r: -r["ST"])
    return {"condition": condition, "rpm": rpm, "delta": delta, "n_evaluations": int(len(y)), "rows": rows}
