"""The paper's own decoupled power formula (§2.1, §2.5), kept as a separate, named model.

As stated in the paper:

1. U_tip from the bare-arm FE harmonic response at the blade-pass frequency;
2. curvature at the patch centre x: κ = U_tip · 6(L − x)/L³, strain ε = (h/2)·κ;
3. charge Q = |d31|·E_p·ε·A_patch, open-circuit voltage V_oc = Q / C_p with C_p = ε33^T·A_patch/t_p;
4. P = V_oc² · R_L / (R_L + |Z_p|)², |Z_p| = 1/(2π f C_p).

Its known departures from the physics (reported, not corrected, here): the static curvature of a
tip-loaded cantilever is 3·U_tip·(L − x)/L³, not 6·U_tip·(L − x)/L³; the dynamic strain field between
modes 1 and 2 is not the static one; the patch neither stiffens the arm nor draws energy from it; the
resistor and capacitor impedances are added as magnitudes instead of in quadrature; V² / R is a peak
power, twice the time average of a sinusoid. The coupled model in :mod:`piezonav.harvest.coupled.arm_solvers` has
none of these.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.coupled.arm_response import speed_response
from piezonav.harvest.inputs.spec import HarvesterSpec


@dataclass(frozen=True)
class PaperPowerResult:
    rpm: np.ndarray
    freq_hz: np.ndarray
    tip_displacement_m: np.ndarray
    strain: np.ndarray
    open_circuit_voltage_v: np.ndarray
    power_w: np.ndarray


def paper_formula_power(spec: HarvesterSpec, rpm: np.ndarray) -> PaperPowerResult:
    """Power [W] by the paper's decoupled formula for ``spec.patch`` at each of ``rpm``.

    The formula belongs to the paper's excitation model, so U_tip always comes from the ``paper``
    convention (one tone at blade pass), whatever ``spec.excitation.convention`` says.
    """
    if spec.patch is None:
        raise ValueError("patch is required for the paper's power formula")
    bare_spec = replace(spec.with_patch(None), excitation=replace(spec.excitation, convention="paper"))
    bare = build_model(bare_spec)
    resp = speed_response(bare, rpm)
    u_tip = resp.dof_amplitude(bare.tip_dof)
    freq = resp.harmonic_freqs_hz[:, 0]
    strain, v_oc, power = paper_formula_from_tip(spec, u_tip, freq)
    return PaperPowerResult(resp.rpm, freq, u_tip, strain, v_oc, power)


def paper_formula_from_tip(
    spec: HarvesterSpec, u_tip_m: np.ndarray, freq_hz: np.ndarray, thickness_m=None, load_ohm=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(strain, V_oc [V], P [W]) of the paper's formula from tip displacement amplitudes [m] at ``freq_hz``.

    ``thickness_m`` and ``load_ohm`` override the patch thickness and load; they broadcast against
    ``u_tip_m`` (used to scan them).
    """
    patch, arm = spec.patch, spec.arm
    t_p = patch.thickness_m if thickness_m is None else np.asarray(thickness_m, float)
    r = spec.load_ohm if load_ohm is None else np.asarray(load_ohm, float)
    length = arm.length_m
    curvature = np.asarray(u_tip_m) * 6.0 * (length - patch.center_m) / length**3
    strain = 0.5 * arm.thickness_m * curvature
    area = patch.length_m * patch.width_m
    charge = abs(patch.material.d31_m_per_v) * patch.material.youngs_modulus_pa * strain * area
    cp = patch.material.permittivity_t_f_m * area / t_p
    v_oc = charge / cp
    z_p = 1.0 / (2 * np.pi * np.asarray(freq_hz) * cp)
    power = v_oc**2 * r / (r + z_p) ** 2
    return strain, v_oc, power
