"""``piezonav harvest circuit | simulate | calibrate`` and the time-domain ``mission --circuit/--profile``:
the deployment chain of §6.5 and the bench rig, from the command line."""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

import numpy as np

from piezonav.cli.output import format_table, print_json
from piezonav.harvest.inputs.circuit_spec import CIRCUIT_KINDS
from piezonav.validation import require_int_range


def add_flight_options(p: argparse.ArgumentParser, frame: bool = False) -> None:
    """``--circuit`` and ``--profile``: either one turns a mission into a time-domain flight."""
    if frame:
        from piezonav.harvest.circuits.sensor_chain import MOTOR_SPREAD

        p.add_argument("--motor-spread", type=float, default=MOTOR_SPREAD,
                       help=f"relative speed spread of the motors on a one-column profile (default {MOTOR_SPREAD:g})")
    p.add_argument("--circuit", choices=CIRCUIT_KINDS,
                   help="fly the mission in the time domain through this circuit (default with --profile: the "
                        "config's circuit if it sets one, else ltc3588)")
    p.add_argument("--profile", metavar="FILE.csv",
                   help="RPM history: columns time_s and rpm (all motors) or rpm_1 … rpm_N (default: §2.12's mission)")


def wants_flight(args) -> bool:
    return bool(getattr(args, "circuit", None) or getattr(args, "profile", None))


def _flight_circuit(args, base, load_ohm: float):
    """The circuit to fly: ``--circuit``, else the config's if it is not the resistor, else the chain; a
    resistor is the model's own load."""
    kind = args.circuit or (base.kind if base.kind != "ac" else "ltc3588")
    return replace(base, kind=kind, load_ohm=load_ohm)


def _history(args):
    from piezonav.harvest.circuits.sensor_chain import HISTORY_INTERVAL_S, mission_history, read_profile_csv

    if args.profile:
        return read_profile_csv(args.profile)
    return HISTORY_INTERVAL_S, mission_history()[:, None]


def _emit_flight(args, title: str, payload: dict) -> int:
    if args.json:
        print_json({k: v for k, v in payload.items() if k != "curve"} | {"curve": payload.get("curve")})
        return 0
    rows = [["circuit", payload["circuit"]], ["flight (s)", f"{payload['duration_s']:.1f}"],
            ["energy delivered (mJ)", f"{payload['delivered_j'] * 1e3:.3f}"],
            ["mean power delivered (µW)", f"{payload['mean_power_w'] * 1e6:.2f}"]]
    if payload["circuit"] == "ltc3588":
        t_reach = payload["time_to_sensor_v_s"]
        rows += [["supercapacitor at the end (V)", f"{payload['final_supercap_v']:.3f}"],
                 ["energy left in it (mJ)", f"{payload['stored_j'] * 1e3:.3f}"],
                 ["time to the sensors' 2.6 V (s)", f"{t_reach:.0f}" if t_reach is not None else
                  f"not reached (≈ {payload['time_to_sensor_v_extrapolated_s']:.3g} s at the mean power)"]]
    rows += [["8 × VL53L1X demand covered (%)", f"{payload['sensor_share_pct']:.3g}"],
             ["the paper's 5 mW 'sensor load' covered (%)", f"{payload['paper_sensor_share_pct']:.3g}"],
             ["energy balance residual", f"{payload['balance_error']:.1e}"],
             ["wall time (s)", f"{payload['wall_s']:.1f}"]]
    print(title)
    print(format_table(["quantity", "value"], rows))
    return 0


def cmd_mission_flight(args, study) -> int:
    """One-arm model on every motor of the history (arms independent, as on a clamped hub), each patch on
    its own circuit, all into one supercapacitor."""
    from piezonav.harvest.circuits.reduced_model import reduce_arm
    from piezonav.harvest.circuits.sensor_chain import fly_through_circuit
    from piezonav.harvest.coupled.arm_model import build_model

    require_int_range("arms", args.arms, 1, 16)         # as the budget without a flight
    interval, rpm = _history(args)
    if rpm.shape[1] == 1:
        rpm = np.repeat(rpm, args.arms, axis=1)
    circuit = _flight_circuit(args, study.circuit, study.base.load_ohm)
    red = reduce_arm(build_model(study.spec_for(args.patch))).replicated(rpm.shape[1])
    t0 = time.perf_counter()
    out = fly_through_circuit(red, rpm, interval, circuit)
    out |= {"study": study.name, "patch": args.patch, "arms": rpm.shape[1], "profile": args.profile,
            "wall_s": time.perf_counter() - t0}
    return _emit_flight(args, f"Mission through the {circuit.kind} circuit, {rpm.shape[1]} arms with patch {args.patch} "
                              f"({study.name}; each arm its own circuit)", out)


def cmd_frame_mission_flight(args, setup) -> int:
    from piezonav.harvest.circuits.reduced_model import reduce_frame
    from piezonav.harvest.circuits.sensor_chain import fly_through_circuit, spread_motors
    from piezonav.harvest.coupled.frame_coupled import default_damping
    from piezonav.harvest.structure.frame import build_frame

    interval, rpm = _history(args)
    n_arms = setup.spec.n_arms
    if rpm.shape[1] == 1:
        rpm, phases = spread_motors(rpm[:, 0], n_arms, args.motor_spread)
    else:
        _, phases = spread_motors(rpm[:, 0], n_arms, 0.0)
    if rpm.shape[1] != n_arms:
        raise ValueError(f"profile: needs one rpm column or one per motor ({n_arms}), got {rpm.shape[1]}")
    circuit = _flight_circuit(args, setup.circuit, setup.load_ohm)
    frame = build_frame(setup.spec)
    red = reduce_frame(frame, setup.spec.patches, setup.forcing, default_damping(frame))
    t0 = time.perf_counter()
    out = fly_through_circuit(red, rpm, interval, circuit, phases_rad=phases)
    out |= {"preset": setup.name, "hub": setup.spec.hub, "forcing": setup.forcing.convention, "profile": args.profile,
            "motor_phases_rad": phases.tolist(), "motor_spread": args.motor_spread, "wall_s": time.perf_counter() - t0}
    return _emit_flight(args, f"Mission through the {circuit.kind} circuit on the {setup.name} frame (hub {setup.spec.hub}, "
                              f"{setup.forcing.convention} forcing, {len(setup.spec.patches)} patches)", out)


def cmd_circuit(args, study) -> int:
    from piezonav.harvest.circuits.sensor_chain import circuit_comparison

    unknown = sorted(set(args.condition or ()) - set(study.conditions))
    if unknown:
        raise ValueError(f"--condition must be among {', '.join(study.conditions)}; got {', '.join(unknown)}")
    conditions = study.conditions if not args.condition else {c: study.conditions[c] for c in args.condition}
    rows = circuit_comparison(study.spec_for(args.patch), conditions, study.circuit)
    payload = {"study": study.name, "patch": args.patch, "bridge_drop_v": study.circuit.bridge_drop_v,
               "inversion_factor": study.circuit.inversion_factor, "two_over_pi": 2 / math.pi, "rows": rows}
    if args.json:
        print_json(payload)
        return 0
    print(f"Patch {args.patch} ({study.name}) through each circuit at steady speed, µW. Bridge: ideal diodes and "
          f"{study.circuit.bridge_drop_v:g} V drop; SSHI γ = {study.circuit.inversion_factor:.2f}; storage voltages "
          "optimised in the time domain")
    print(format_table(
        ["condition", "RPM", "resistor opt", "bridge ideal", "ideal / resistor", "bridge", "SSHI", "LTC3588 chain"],
        [[r["condition"], f"{r['rpm']:.0f}", f"{r['ac_power_w'] * 1e6:.2f} @ {r['ac_load_ohm'] / 1e3:.0f} kΩ",
          f"{r['dc_ideal_power_w'] * 1e6:.2f} @ {r['dc_ideal_storage_v']:.2f} V", f"{r['dc_ideal_over_ac']:.3f}",
          f"{r['dc_power_w'] * 1e6:.2f} @ {r['dc_storage_v']:.2f} V",
          f"{r['sshi_power_w'] * 1e6:.2f} @ {r['sshi_storage_v']:.1f} V",
          f"{r['ltc3588_power_w'] * 1e6:.2f}"] for r in rows]))
    print(f"2/π = {2 / math.pi:.3f} (the textbook bridge / resistor ratio with ideal diodes)")
    return 0


def cmd_simulate(args, study) -> int:
    from piezonav.harvest.studies.bench_rig import parse_ramp, synthetic_record, write_record

    if (args.rpm is None) == (args.rpm_ramp is None):
        raise ValueError("give one of --rpm R (steady) or --rpm-ramp R0,R1 (run-up)")
    rpm = (args.rpm, args.rpm) if args.rpm is not None else parse_ramp(args.rpm_ramp)
    record = synthetic_record(study, rpm, args.seconds, args.sample_rate, args.noise_std, args.seed)
    write_record(record, args.out)
    v = record["voltage_v"]
    payload = {"out": args.out, "study": study.name, "rpm": list(rpm), "seconds": args.seconds,
               "sample_rate_hz": args.sample_rate, "samples": len(v), "load_ohm": record["load_ohm"],
               "noise_std_v": args.noise_std, "voltage_peak_v": float(np.abs(v).max()),
               "voltage_rms_v": float(np.sqrt(np.mean(v**2)))}
    if args.json:
        print_json(payload)
        return 0
    print(f"Bench record of {study.name} ({len(v)} samples at {args.sample_rate:g} Hz across "
          f"{record['load_ohm'] / 1e3:g} kΩ, RPM {rpm[0]:g} → {rpm[1]:g}) written to {args.out}")
    print(format_table(["quantity", "value"], [["peak voltage (V)", f"{payload['voltage_peak_v']:.4g}"],
                                               ["RMS voltage (V)", f"{payload['voltage_rms_v']:.4g}"]]))
    return 0


def cmd_calibrate(args, study) -> int:
    from piezonav.harvest.studies.bench_rig import calibrate, read_record

    result = calibrate(study, [read_record(p) for p in args.records], fit_coupling=args.fit_coupling)
    if args.json:
        print_json(result)
        return 0
    print(f"Calibration of {study.name} to {', '.join(result['records'])} ({result['n_windows']} envelope windows of "
          f"{result['window_s'] * 1e3:g} ms; residual {100 * result['residual_rms_rel']:.2f} % RMS)")
    rows = []
    for name, p in result["parameters"].items():
        lo, hi = p["ci95"]
        rows.append([name, f"{p['value']:.5g}", f"[{lo:.5g}, {hi:.5g}]", "yes" if p["identified"] else "NO"])
    print(format_table(["parameter", "value", "95 % interval", "identified"], rows))
    for name, p in result["parameters"].items():
        if p["why_not"]:
            print(f"{name}: {p['why_not']}")
    print(f"implied imbalance mass: {result['implied_imbalance_mass_kg'] * 1e3:.4g} g")
    return 0
