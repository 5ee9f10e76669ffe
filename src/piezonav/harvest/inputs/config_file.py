"""Load a user's own arm, patch, material, excitation and load from a TOML file (:func:`load_study`), or
a four-arm frame with its patches, rotor forcing and load (:func:`load_frame`, format in its docstring).

Every table is optional; what is absent comes from the base preset (``preset = "paper"`` or ``"f450"`` in
the file, else the one passed in). Unknown keys are errors, so a typo never passes silently::

    preset = "paper"
    n_elements = 20
    load_ohm = 75e3

    [arm]                      # metres
    length_m = 0.245
    width_m = 0.016
    thickness_m = 0.006
    [arm.material]
    name = "GFRN"
    density_kg_m3 = 1450
    youngs_modulus_pa = 18.5e9

    [patch]                    # the default patch (give start_m or center_fraction)
    name = "root"
    center_fraction = 0.15
    length_m = 0.05
    width_m = 0.015
    thickness_m = 0.0005
    surface = "upper"          # upper | lower | both (bimorph)
    [patch.material]
    d31_m_per_v = -171e-12

    [[patches]]                # the patch set of the `patches` study (replaces Table 3's)
    name = "A"
    start_m = 0.0

    [damping]
    zeta = 0.02
    modes = [1, 2]

    [excitation]
    convention = "physical"    # paper | physical
    blade_pass_coefficients = [0.02, 0.005]

    [conditions]               # name = RPM
    hover = 5200

    [sweep]                    # FRF grid
    f_min_hz = 10
    f_max_hz = 400
    n_points = 2000

    [rpm_sweep]
    rpm_min = 4000
    rpm_max = 10000

    [circuit]                  # the deployment circuit (CircuitSpec fields; kind = ac | dc | sshi | ltc3588)
    kind = "ltc3588"
    supercap_f = 0.47
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.harvest.inputs.frame_spec import FramePatch, FrameSpec, frame_preset
from piezonav.harvest.inputs.materials import PZT_5A, Material, PiezoMaterial
from piezonav.harvest.inputs.presets import FrequencyGrid, RpmGrid, Study, paper_patches, preset
from piezonav.harvest.inputs.rotors import four_root_patches
from piezonav.harvest.inputs.spec import ArmSpec, DampingSpec, ExcitationSpec, PatchSpec
from piezonav.validation import require_positive, require_range

_TOP_KEYS = {
    "preset",
    "n_elements",
    "load_ohm",
    "arm",
    "patch",
    "patches",
    "damping",
    "excitation",
    "conditions",
    "sweep",
    "rpm_sweep",
    "circuit",
}


def _check_keys(where: str, table: dict, allowed: set[str]) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        shown = ", ".join(k if k.isprintable() and k else repr(k) for k in unknown)      # a control character stays on the line
        raise ValueError(f"{where}: unknown key(s) {shown}; allowed: {', '.join(sorted(allowed))}")


def _field_names(cls) -> set[str]:
    return {f.name for f in fields(cls)}


def _build(cls, where: str, table: Any, base=None, **extra):
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table, got {type(table).__name__}")
    _check_keys(where, table, _field_names(cls) | set(extra))
    kwargs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in table.items() if k not in extra}
    try:
        return replace(base, **kwargs) if base is not None else cls(**kwargs)
    except TypeError as exc:  # wrong value types reach the dataclass checks as TypeError
        raise ValueError(f"{where}: {exc}") from None


def _patch(where: str, table: Any, arm: ArmSpec, base_material: PiezoMaterial, cls=PatchSpec) -> PatchSpec:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table, got {type(table).__name__}")
    table = dict(table)
    material = base_material
    if "material" in table:
        material = _build(PiezoMaterial, f"{where}.material", table.pop("material"), base=base_material)
    if "center_fraction" in table:
        if "start_m" in table:
            raise ValueError(f"{where}: give start_m or center_fraction, not both")
        frac = table.pop("center_fraction")
        _check_keys(where, table, _field_names(cls))
        try:
            patch = cls.centred(table.pop("name", "patch"), frac, arm.length_m, material=material, **table)
        except TypeError as exc:
            raise ValueError(f"{where}: {exc}") from None
    else:
        patch = _build(cls, where, table)
        patch = replace(patch, material=material)
    patch.check_fits(arm)
    return patch


def _read(path: str | Path) -> tuple[Path, dict]:
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"config file {str(p)!r} does not exist")
    try:
        return p, tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"config file {p.name}: malformed TOML: {exc}") from None


def _arm(data: dict, arm: ArmSpec) -> ArmSpec:
    if "arm" not in data:
        return arm
    table = dict(data["arm"]) if isinstance(data["arm"], dict) else data["arm"]
    material = arm.material
    if isinstance(table, dict) and "material" in table:
        material = _build(Material, "arm.material", table.pop("material"), base=material)
    return replace(_build(ArmSpec, "arm", table, base=arm), material=material)


def load_study(path: str | Path, base_preset: str = "paper") -> Study:
    """Read ``path`` and return the :class:`Study` it defines on top of its base preset."""
    p, data = _read(path)
    _check_keys(p.name, data, _TOP_KEYS)
    study = preset(data.get("preset", base_preset))
    base = study.base
    arm = _arm(data, base.arm)

    patch_material = base.patch.material if base.patch is not None else PZT_5A
    if "patches" in data:
        if not isinstance(data["patches"], list):
            raise ValueError("patches must be an array of tables ([[patches]])")
        patches = tuple(_patch(f"patches[{i}]", t, arm, patch_material) for i, t in enumerate(data["patches"]))
    elif "arm" in data:
        patches = paper_patches(arm)
    else:
        patches = study.patches
    if "patch" in data:
        default_patch = _patch("patch", data["patch"], arm, patch_material)
    else:
        names = [q.name for q in patches]
        default_name = base.patch.name if base.patch is not None else None
        default_patch = patches[names.index(default_name)] if default_name in names else (patches[0] if patches else None)

    damping = _build(DampingSpec, "damping", data["damping"], base=base.damping) if "damping" in data else base.damping
    excitation = (
        _build(ExcitationSpec, "excitation", data["excitation"], base=base.excitation)
        if "excitation" in data
        else base.excitation
    )
    spec = replace(
        base,
        arm=arm,
        patch=default_patch,
        damping=damping,
        excitation=excitation,
        load_ohm=data.get("load_ohm", base.load_ohm),
        n_elements=data.get("n_elements", base.n_elements),
    )
    conditions = study.conditions
    if "conditions" in data:
        if not isinstance(data["conditions"], dict) or not data["conditions"]:
            raise ValueError("conditions must be a non-empty table of name = RPM")
        conditions = {str(k): v for k, v in data["conditions"].items()}
    freq = _build(FrequencyGrid, "sweep", data["sweep"], base=study.frequency_grid) if "sweep" in data else study.frequency_grid
    rpm = _build(RpmGrid, "rpm_sweep", data["rpm_sweep"], base=study.rpm_grid) if "rpm_sweep" in data else study.rpm_grid
    circuit = _build(CircuitSpec, "circuit", data["circuit"], base=study.circuit) if "circuit" in data else study.circuit
    return Study(study.name + "+" + p.stem, spec, patches, conditions, freq, rpm, circuit)


# ── the four-arm frame ──────────────────────────────────────────────────────────────────────────────────

#: The rotor forcing each frame preset uses unless a file or ``--forcing`` says otherwise.
FRAME_FORCING = {"paper-frame": "paper", "f450-frame": "physical"}


@dataclass(frozen=True)
class FrameSetup:
    """What a frame TOML file defines: the frame (with its patches), the rotor forcing, the load per patch;
    ``name`` is the base preset, ``+`` the file's stem when one was read."""

    name: str
    spec: FrameSpec
    forcing: ExcitationSpec
    load_ohm: float
    circuit: CircuitSpec = CircuitSpec()


#: The frame file's ``[forcing]`` names of :class:`ExcitationSpec` quantities: the same spec as the one-arm
#: ``[excitation]``, by the names of what the frame applies (U = m·r, U_d = m·r·h, the thrust-ripple coefficients).
FORCING_KEYS = {"convention", "imbalance_kg_m", "dynamic_imbalance_kg_m2", "n_blades", "thrust_ripple", "hover_rpm",
                "hover_thrust_n"}


def _forcing(table: Any, base: ExcitationSpec) -> ExcitationSpec:
    """A ``[forcing]`` table on top of ``base``: ``imbalance_kg_m`` sets the imbalance mass at ``base``'s radius,
    ``dynamic_imbalance_kg_m2`` its height U_d/U, ``thrust_ripple`` the blade-pass coefficients."""
    if not isinstance(table, dict):
        raise ValueError(f"forcing must be a table, got {type(table).__name__}")
    _check_keys("forcing", table, FORCING_KEYS)
    t = dict(table)
    if "thrust_ripple" in t:
        ripple = t.pop("thrust_ripple")
        if not isinstance(ripple, list):
            raise ValueError(f"forcing.thrust_ripple must be a list of numbers in [0, 1], got {ripple!r}")
        for c in ripple:
            require_range("forcing.thrust_ripple", c, 0.0, 1.0)
        t["blade_pass_coefficients"] = ripple
    if "imbalance_kg_m" in t or "dynamic_imbalance_kg_m2" in t:
        u = t.pop("imbalance_kg_m", base.imbalance_kg_m)
        u_d = t.pop("dynamic_imbalance_kg_m2", base.dynamic_imbalance_kg_m2)
        require_range("forcing.imbalance_kg_m", u, 0.0, 1.0, closed=False)
        require_range("forcing.dynamic_imbalance_kg_m2", u_d, 0.0, u)      # a height h = U_d/U ≤ 1 m
        t.update(imbalance_mass_kg=u / base.imbalance_radius_m, imbalance_height_m=u_d / u)
    return _build(ExcitationSpec, "forcing", t, base=base)


def frame_setup(base_preset: str = "paper-frame") -> FrameSetup:
    """The named frame preset with a P3 patch at each arm root (§6.5), its forcing and a 100 kΩ load."""
    spec = frame_preset(base_preset)
    return FrameSetup(base_preset, replace(spec, patches=four_root_patches(spec.n_arms)),
                      ExcitationSpec(convention=FRAME_FORCING[base_preset]), 100e3)


def load_frame(path: str | Path, base_preset: str = "paper-frame") -> FrameSetup:
    """Read a frame TOML file: what is absent comes from the base frame preset (``preset = "f450-frame"``
    in the file, else ``base_preset``); ``[[patches]]`` replace the four root patches. Example::

        preset = "f450-frame"
        hub = "free"                      # clamped | free
        beam = "timoshenko"               # euler-bernoulli | timoshenko
        arm_angles_deg = [45, 135, 225, 315]
        hub_mass_kg = 0.44
        hub_inertia_kg_m2 = [1.3e-3, 1.3e-3, 2.4e-3]
        motor_mass_kg = 0.069
        load_ohm = 100e3                  # each patch on its own load

        [arm]                             # as in the one-arm file, [arm.material] too
        length_m = 0.185

        [circuit]                         # the deployment circuit of every patch (CircuitSpec fields)
        kind = "ltc3588"

        [forcing]                         # the motor forcing (an ExcitationSpec, by the names below)
        convention = "physical"           # physical | paper
        thrust_ripple = [0.02, 0.005]     # also imbalance_kg_m, dynamic_imbalance_kg_m2, n_blades,
                                          # hover_rpm, hover_thrust_n

        [[patches]]                       # FramePatch fields, or center_fraction instead of start_m
        name = "root1"
        arm = 0
        center_fraction = 0.15
        offset_m = 0.0
        [patches.material]
        d31_m_per_v = -171e-12
    """
    p, data = _read(path)
    scalar = _field_names(FrameSpec) - {"arm", "patches"}
    _check_keys(p.name, data, scalar | {"preset", "arm", "patches", "forcing", "load_ohm", "circuit"})
    base = frame_setup(data.get("preset", base_preset))
    arm = _arm(data, base.spec.arm)
    changes = {k: (tuple(v) if isinstance(v, list) else v) for k, v in data.items() if k in scalar}
    if "patches" in data:
        if not isinstance(data["patches"], list) or not data["patches"]:
            raise ValueError("patches must be a non-empty array of tables ([[patches]])")
        patches = tuple(_patch(f"patches[{i}]", t, arm, PZT_5A, FramePatch) for i, t in enumerate(data["patches"]))
    else:
        patches = four_root_patches(len(changes.get("arm_angles_deg", base.spec.arm_angles_deg)))
    try:
        spec = replace(base.spec, arm=arm, patches=patches, **changes)
    except TypeError as exc:
        raise ValueError(f"{p.name}: {exc}") from None
    forcing = _forcing(data["forcing"], base.forcing) if "forcing" in data else base.forcing
    load = data.get("load_ohm", base.load_ohm)
    require_positive("load_ohm", load)
    circuit = _build(CircuitSpec, "circuit", data["circuit"], base=base.circuit) if "circuit" in data else base.circuit
    return FrameSetup(f"{base.name}+{p.stem}", spec, forcing, float(load), circuit)
