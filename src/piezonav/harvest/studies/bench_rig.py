"""The planned bench rig (paper §6.5): synthetic records of the clamped arm, and calibration of the model to
records.

**Records.** The rig clamps one arm, drives it with the motor at a steady speed or a run-up, and samples
the patch voltage across the load (100 kΩ, 10 kHz in the paper's plan). :func:`synthetic_record` writes
what it would record, from the time-domain model (:mod:`piezonav.harvest.circuits.timedomain`) of the study's
default patch, optionally with Gaussian voltage noise. The CSV has the columns ``time_s,voltage_v,rpm``;
``#`` lines before them carry ``load_ohm``, ``sample_rate_hz``, ``study`` and ``noise_std_v``.

**Calibration.** :func:`calibrate` fits the modal damping ratio ζ (the Rayleigh fit's, on its two modes),
an excitation scale s (a factor on the imbalance force: the imbalance mass the record implies over the
study's) and, optionally, a coupling scale (a factor on d31), by weighted least squares on each record's
voltage envelope — its mean square in short windows, which the unknown shaft phase does not change —,
with the noise variance σ² as a nuisance parameter: m_i = s²·a_i(ζ) + σ². Because the voltage is linear in
the force, s² and σ² follow from ζ by a non-negative linear solve, so only ζ (and the coupling) need
simulations. Residuals are relative to the measured envelope (a run-up spans decades). Confidence
intervals (95 %) come from the Jacobian at the optimum; a parameter whose interval is wider than
:data:`IDENTIFIABLE_REL` of its value, or that is fully correlated with another, is reported as not
identified: steady speeds far from a resonance do not fix the damping.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar, nnls

from piezonav.files import atomic_write_text
from piezonav.harvest.circuits.reduced_model import reduce_arm
from piezonav.harvest.circuits.timedomain import simulate
from piezonav.harvest.coupled.arm_model import build_model
from piezonav.harvest.inputs.circuit_spec import CircuitSpec
from piezonav.harvest.inputs.excitation import harmonics
from piezonav.harvest.inputs.presets import Study
from piezonav.harvest.inputs.spec import HarvesterSpec
from piezonav.validation import require_positive, require_range, require_rpm

#: A parameter is identified when its 95 % interval is narrower than this fraction of its value.
IDENTIFIABLE_REL = 0.25
#: Envelope window [s]: long against the blade-pass period, short against a run-up's change.
WINDOW_S = 0.05
#: A record must hold this many periods of its lowest tone.
MIN_PERIODS = 10
#: The rig runs this long at the record's first speed before it records [s], in the records and in the
#: model fitted to them, so a steady record holds no start-up transient (25 decay times of the first mode
#: at ζ = 0.02; 5 at the lowest ζ the fit tries).
SETTLE_S = 3.0
COLUMNS = ("time_s", "voltage_v", "rpm")
#: Most samples of a synthetic record (2000 s at the rig's 10 kHz; 160 MB per channel).
MAX_RECORD_SAMPLES = 20_000_000


def _tones_hz(spec: HarvesterSpec, rpm: np.ndarray) -> tuple[float, float]:
    f, _, _ = harmonics(spec.excitation, [float(np.min(rpm)), float(np.max(rpm))])
    return float(f[0].min()), float(f[1].max())


def simulate_voltage(spec: HarvesterSpec, rpm: np.ndarray, sample_rate_hz: float) -> np.ndarray:
    """Patch voltage [V] across ``spec.load_ohm`` at each sample of the RPM history ``rpm`` (one value per
    sample, linear in between), after :data:`SETTLE_S` at its first speed from rest."""
    rpm = np.asarray(rpm, float)
    settle = int(round(SETTLE_S * sample_rate_hz))
    red = reduce_arm(build_model(spec))
    res = simulate(red, CircuitSpec(kind="ac", load_ohm=spec.load_ohm), np.r_[np.full(settle + 1, rpm[0]), rpm[1:]],
                   1.0 / sample_rate_hz)
    return res.voltage_v[settle - 1:, 0]


def synthetic_record(study: Study, rpm: tuple[float, float], seconds: float, sample_rate_hz: float = 10_000.0,
                     noise_std_v: float = 0.0, seed: int = 0) -> dict:
    """What the rig records: ``rpm`` = (start, end) (equal for a steady speed), ``seconds`` long."""
    require_positive("seconds", seconds)
    require_positive("sample_rate_hz", sample_rate_hz)
    require_range("noise_std_v", noise_std_v, 0.0, 1e3)
    for r in rpm:
        require_rpm("rpm", r)
    spec = study.base
    if seconds * sample_rate_hz > MAX_RECORD_SAMPLES:
        raise ValueError(f"seconds × sample_rate_hz = {seconds:g} × {sample_rate_hz:g} is {seconds * sample_rate_hz:.3g} "
                         f"samples; allowed: ≤ {MAX_RECORD_SAMPLES:,}")
    n = int(round(seconds * sample_rate_hz))
    history = np.linspace(rpm[0], rpm[1], n)
    f_low, f_high = _tones_hz(spec, np.asarray(rpm, float))     # the ends: a short record may have no sample
    if sample_rate_hz < 2.5 * f_high:
        raise ValueError(f"sample_rate_hz must be ≥ 2.5 × the highest tone ({f_high:.0f} Hz): ≥ {2.5 * f_high:.0f}, "
                         f"got {sample_rate_hz:g}")
    if seconds * f_low < MIN_PERIODS:
        raise ValueError(f"seconds must hold {MIN_PERIODS} periods of the lowest tone ({f_low:.1f} Hz): "
                         f"≥ {MIN_PERIODS / f_low:.3g} s, got {seconds:g}")
    v = simulate_voltage(spec, history, sample_rate_hz)
    v = v + np.random.default_rng(seed).normal(0.0, noise_std_v, v.shape) if noise_std_v > 0 else v
    t = np.arange(n) / sample_rate_hz
    return {"time_s": t, "voltage_v": v, "rpm": history, "load_ohm": spec.load_ohm,
            "sample_rate_hz": sample_rate_hz, "study": study.name, "noise_std_v": noise_std_v}


def write_record(record: dict, path: str | Path) -> None:
    """Write ``record`` as CSV (atomically): ``#`` header lines, then ``time_s,voltage_v,rpm``."""
    head = [f"# piezonav bench record: {record['study']}", f"# load_ohm = {record['load_ohm']:.9g}",
            f"# sample_rate_hz = {record['sample_rate_hz']:.9g}", f"# noise_std_v = {record['noise_std_v']:.9g}",
            ",".join(COLUMNS)]
    body = "\n".join(f"{t:.7f},{v:.9g},{r:.6g}" for t, v, r in zip(record["time_s"], record["voltage_v"], record["rpm"],
                                                                   strict=True))
    atomic_write_text(path, "\n".join(head) + "\n" + body + "\n")


def read_record(path: str | Path) -> dict:
    """A bench CSV: ``time_s,voltage_v,rpm`` (uniformly sampled) and ``# load_ohm = …`` in its header.
    Anything else is a one-line ``ValueError`` naming the file and what is wrong."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"record {str(p)!r} does not exist")
    meta, rows, header = {}, [], None
    for n, line in enumerate(p.read_text(errors="replace").splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        if line.startswith("#"):
            key, _, value = line[1:].partition("=")
            if value:
                try:
                    meta[key.strip()] = float(value)
                except ValueError:
                    raise ValueError(f"record {p.name}: line {n}: {key.strip()} is not a number") from None
            continue
        if header is None:
            header = [h.strip() for h in line.split(",")]
            missing = [c for c in COLUMNS if c not in header]
            if missing:
                raise ValueError(f"record {p.name}: missing column(s) {', '.join(missing)}; needs {','.join(COLUMNS)}")
            cols = [header.index(c) for c in COLUMNS]
            continue
        cells = line.split(",")
        try:
            rows.append([float(cells[c]) for c in cols])
        except (ValueError, IndexError):
            raise ValueError(f"record {p.name}: line {n} is not numeric: {line[:60]!r}") from None
    if header is None or len(rows) < 3:
        raise ValueError(f"record {p.name}: needs the header {','.join(COLUMNS)} and at least 3 rows")
    data = np.array(rows)
    if not np.all(np.isfinite(data)):
        raise ValueError(f"record {p.name}: values must be finite")
    dt = np.diff(data[:, 0])
    if np.any(dt <= 0) or np.ptp(dt) > 1e-3 * np.mean(dt):
        raise ValueError(f"record {p.name}: time_s must be uniformly sampled and increasing")
    if data[:, 2].min() <= 0:
        raise ValueError(f"record {p.name}: rpm must be > 0")
    if "load_ohm" not in meta or not meta["load_ohm"] > 0:
        raise ValueError(f"record {p.name}: needs '# load_ohm = R' (> 0) in its header")
    return {"time_s": data[:, 0], "voltage_v": data[:, 1], "rpm": data[:, 2], "load_ohm": meta["load_ohm"],
            "sample_rate_hz": 1.0 / float(np.mean(dt)), "name": p.name}


def envelope(voltage_v: np.ndarray, sample_rate_hz: float, window_s: float = WINDOW_S) -> np.ndarray:
    """Mean square of the voltage [V²] in consecutive windows of ``window_s``."""
    k = max(1, int(round(window_s * sample_rate_hz)))
    n = len(voltage_v) // k
    return np.mean(voltage_v[: n * k].reshape(n, k) ** 2, axis=1)


def _with_params(spec: HarvesterSpec, zeta: float, coupling: float) -> HarvesterSpec:
    material = replace(spec.patch.material, d31_m_per_v=spec.patch.material.d31_m_per_v * coupling)
    return replace(spec, damping=replace(spec.damping, zeta=zeta), patch=replace(spec.patch, material=material))


def _check_records(spec: HarvesterSpec, records: list[dict]) -> None:
    """``ValueError`` naming the record that is too short for its lowest tone or sampled too slowly for its
    highest."""
    for rec in records:
        f_low, f_high = _tones_hz(spec, rec["rpm"])
        if rec["time_s"][-1] - rec["time_s"][0] < MIN_PERIODS / f_low:
            raise ValueError(f"record {rec['name']}: too short for its lowest tone ({f_low:.1f} Hz): needs ≥ "
                             f"{MIN_PERIODS / f_low:.3g} s")
        if rec["sample_rate_hz"] < 2.5 * f_high:
            raise ValueError(f"record {rec['name']}: sampled at {rec['sample_rate_hz']:.0f} Hz, needs ≥ 2.5 × its highest "
                             f"tone ({f_high:.0f} Hz)")


def _parameters(names: list[str], values: list[float], jac: np.ndarray, r: np.ndarray) -> dict:
    """Each fitted parameter's value, 95 % interval (from the covariance σ²(JᵀJ)⁺ of the weighted residuals ``r``
    with Jacobian ``jac`` at the optimum) and whether the records identify it (and why not)."""
    dof = max(len(r) - len(names), 1)
    sigma2 = float(r @ r) / dof
    cov = sigma2 * np.linalg.pinv(jac.T @ jac)
    half = 1.96 * np.sqrt(np.clip(np.diag(cov), 0.0, None))
    corr = cov / np.outer(np.sqrt(np.diag(cov)) + 1e-300, np.sqrt(np.diag(cov)) + 1e-300)
    params = {}
    for i, (name, value) in enumerate(zip(names, values, strict=True)):
        others = [abs(corr[i, j]) for j in range(len(names)) if j != i and names[j] != "noise_var_v2"]
        rel = half[i] / abs(value) if value else math.inf
        identified = bool(rel < IDENTIFIABLE_REL and max(others, default=0.0) < 0.98)
        reason = None
        if not identified:
            reason = (f"the records do not constrain it: its 95 % interval is ±{100 * rel:.0f} % of its value"
                      if rel >= IDENTIFIABLE_REL else "fully correlated with another parameter")
            if name == "damping_ratio":
                reason += " (steady speeds far from a resonance do not fix the damping; add a run-up through it)"
        params[name] = {"value": value, "ci95": [value - half[i], value + half[i]], "identified": identified,
                        "why_not": reason}
    params["noise_var_v2"]["identified"] = True
    params["noise_var_v2"]["why_not"] = None
    return params


def calibrate(study: Study, records: list[dict], fit_coupling: bool = False) -> dict:
    """Fit ζ, the excitation scale (and, with ``fit_coupling``, the coupling scale) of the study's default
    patch model to ``records`` (from :func:`read_record`); see the module docstring."""
    if not records:
        raise ValueError("calibrate needs at least one record")
    spec = study.base
    _check_records(spec, records)
    measured = [envelope(r["voltage_v"], r["sample_rate_hz"]) for r in records]
    m = np.concatenate(measured)
    weight = 1.0 / np.maximum(m, 1e-30)

    def unit_envelope(zeta, coupling):
        s = _with_params(spec, zeta, coupling)
        out = []
        for rec, meas in zip(records, measured, strict=True):
            v = simulate_voltage(replace(s, load_ohm=rec["load_ohm"]), rec["rpm"], rec["sample_rate_hz"])
            out.append(envelope(v, rec["sample_rate_hz"])[: len(meas)])
        return np.concatenate(out)

    def inner(zeta, coupling):
        """(residuals, s², σ², a) at ζ and coupling: the linear parameters solved non-negatively."""
        a = unit_envelope(zeta, coupling)
        design = np.stack([a, np.ones_like(a)], axis=1) * weight[:, None]
        (s2, noise), _ = nnls(design, m * weight)
        return (s2 * a + noise - m) * weight, s2, noise, a

    zeta0 = spec.damping.zeta
    best = minimize_scalar(lambda z: np.sum(inner(z, 1.0)[0] ** 2), bounds=(0.2 * zeta0, 5.0 * zeta0), method="bounded",
                           options={"xatol": 1e-4 * zeta0})
    zeta, coupling = float(best.x), 1.0
    if fit_coupling:
        from scipy.optimize import minimize

        res = minimize(lambda x: np.sum(inner(x[0], x[1])[0] ** 2), [zeta, 1.0], method="Nelder-Mead",
                       bounds=[(0.2 * zeta0, 5 * zeta0), (0.1, 10.0)], options={"xatol": 1e-4, "fatol": 1e-12})
        zeta, coupling = map(float, res.x)
    r, s2, noise, a = inner(zeta, coupling)
    names = ["damping_ratio", "excitation_scale", "noise_var_v2"] + (["coupling_scale"] if fit_coupling else [])
    values = [zeta, math.sqrt(s2), noise] + ([coupling] if fit_coupling else [])
    # Jacobian of the weighted residuals in (ζ, s, σ² [, c]) at the optimum
    h = 1e-3 * zeta
    cols = [(s2 * (unit_envelope(zeta + h, coupling) - unit_envelope(zeta - h, coupling)) / (2 * h)) * weight,
            2 * math.sqrt(s2) * a * weight, weight]
    if fit_coupling:
        hc = 1e-3 * coupling
        cols.append(s2 * (unit_envelope(zeta, coupling + hc) - unit_envelope(zeta, coupling - hc)) / (2 * hc) * weight)
    params = _parameters(names, values, np.stack(cols, axis=1), r)
    return {"study": study.name, "records": [rec["name"] for rec in records], "parameters": params,
            "implied_imbalance_mass_kg": values[1] * spec.excitation.imbalance_mass_kg,
            "residual_rms_rel": float(np.sqrt(np.mean(r**2))), "n_windows": len(m), "window_s": WINDOW_S}


def parse_ramp(text: str) -> tuple[float, float]:
    """``R0,R1`` → (R0, R1) [RPM]."""
    parts = text.split(",")
    if len(parts) != 2:
        raise ValueError(f"--rpm-ramp must be R0,R1 (two speeds), got {text!r}")
    try:
        r0, r1 = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"--rpm-ramp must be two numbers R0,R1, got {text!r}") from None
    require_rpm("--rpm-ramp R0", r0)
    require_rpm("--rpm-ramp R1", r1)
    return r0, r1

