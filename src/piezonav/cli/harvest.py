"""``piezonav harvest …``: the Section-2 studies from the command line."""

from __future__ import annotations

import argparse

import numpy as np

from piezonav.cli import harvest_circuit as flight
from piezonav.cli.output import format_table, print_json
from piezonav.harvest.coupled.arm_table import build_lookup
from piezonav.harvest.inputs.config_file import load_study
from piezonav.harvest.inputs.presets import PRESETS, RpmGrid, Study, preset
from piezonav.harvest.studies import section2 as studies
from piezonav.harvest.studies.mission import mission_budget
from piezonav.harvest.studies.optimise import optimise_patch
from piezonav.harvest.studies.sensitivity import one_at_a_time, sobol_indices
from piezonav.validation import MAX_MOTOR_RPM


def _study(args: argparse.Namespace) -> Study:
    return load_study(args.config, base_preset=args.preset) if args.config else preset(args.preset)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default="paper", help=f"base configuration: {' | '.join(PRESETS)} (default paper)")
    p.add_argument("--config", metavar="FILE.toml", help="a TOML file overriding the preset (arm, patch, load …)")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")


def _emit(args, payload, headers, rows, title: str = "") -> int:
    if args.json:
        print_json(payload)
    else:
        if title:
            print(title)
        print(format_table(headers, rows))
    return 0


def cmd_modal(args) -> int:
    study = _study(args)
    rows = studies.modal_table(study, n_elements=args.elements, n_modes=args.modes)
    payload = {"study": study.name, "modes": rows}
    if args.convergence:
        payload["convergence"] = studies.convergence_study(study)
    if args.json:
        print_json(payload)
        return 0
    n = args.elements or study.base.n_elements
    print(f"Natural frequencies of the bare arm, {n} elements (Table 4)")
    print(
        format_table(
            ["mode", "FE (Hz)", "closed form (Hz)", "error (%)"],
            [[r["mode"], f"{r['fe_hz']:.2f}", f"{r['closed_form_hz']:.2f}", f"{r['error_pct']:.4f}"] for r in rows],
        )
    )
    if args.convergence:
        conv = payload["convergence"]
        print("\nMesh convergence: error (%) of modes 1..4")
        print(
            format_table(
                ["elements", *[f"mode {i + 1}" for i in range(conv["n_modes"])]],
                [[r["n_elements"], *[f"{e:.2e}" for e in r["error_pct"]]] for r in conv["rows"]],
            )
        )
    return 0


def cmd_response(args) -> int:
    study = _study(args)
    rows = studies.response_table(study, with_patch=args.with_patch)
    payload = {"study": study.name, "conditions": rows}
    if args.frf:
        payload["frf"] = studies.frf(study, with_patch=True)
    return _emit(
        args,
        payload,
        ["condition", "RPM", "f_exc (Hz)", "F (mN)", "r = f/f1", "U_tip (µm)", "U(L/2) (µm)", "U(0.4L) (µm)", "U/U_static"],
        [
            [
                r["condition"],
                f"{r['rpm']:.0f}",
                f"{r['f_exc_hz']:.1f}",
                f"{r['force_n'] * 1e3:.1f}",
                f"{r['frequency_ratio']:.2f}",
                f"{r['tip_displacement_m'] * 1e6:.2f}",
                f"{r['mid_displacement_m'] * 1e6:.2f}",
                f"{r['x04_displacement_m'] * 1e6:.2f}",
                f"{r['dynamic_amplification']:.4f}",
            ]
            for r in rows
        ],
        f"Harmonic response ({'with patch' if args.with_patch else 'bare arm'}, Table 5)",
    )


def cmd_patches(args) -> int:
    study = _study(args)
    rows = studies.patch_table(study)
    conds = list(study.conditions)
    table = [
        [
            r["patch"],
            f"{r['center_fraction']:.3f}",
            r["surface"],
            *[f"{r['power_w'][c] * 1e3:.4f}" for c in conds],
            f"{r['average_power_w'] * 1e3:.4f}",
            f"{r['paper_formula_average_w'] * 1e3:.4f}",
        ]
        for r in rows
    ]
    return _emit(
        args,
        {"study": study.name, "load_ohm": study.base.load_ohm, "patches": rows},
        ["patch", "centre x/L", "surface", *[f"{c} (mW)" for c in conds], "average (mW)", "paper formula avg (mW)"],
        table,
        f"Coupled harvested power at {study.base.load_ohm / 1e3:g} kΩ (Table 6)",
    )


def cmd_rpm_sweep(args) -> int:
    study = _study(args)
    patch = args.patch or (study.base.patch.name if study.base.patch else None)
    grid = RpmGrid(args.rpm_min, args.rpm_max, args.points)
    sweep = studies.rpm_sweep(study, patch, grid.values())
    payload = {"study": study.name, "patch": patch, "sweep": sweep}
    names = [p.name for p in study.patches]
    if "P1" in names:
        payload["table7"] = studies.table7(study, "P1")
    if args.rpm:
        lookup = build_lookup(study, patch, rpm_grid=grid, extrapolate="error")
        payload["lookup"] = {"rpm": args.rpm, "power_w": lookup(np.array(args.rpm))}
    if args.json:
        print_json(payload)
        return 0
    if "table7" in payload:
        print("Power at P1 vs motor speed (Table 7)")
        print(
            format_table(
                ["RPM", "f_exc (Hz)", "F (mN)", "U_tip bare (µm)", "r", "P1 coupled (mW)", "P1 paper formula (mW)"],
                [
                    [
                        f"{r['rpm']:.0f}",
                        f"{r['f_exc_hz']:.1f}",
                        f"{r['force_n'] * 1e3:.1f}",
                        f"{r['tip_displacement_m'] * 1e6:.2f}",
                        f"{r['frequency_ratio']:.2f}",
                        f"{r['power_w'] * 1e3:.4f}",
                        f"{r['paper_formula_power_w'] * 1e3:.4f}",
                    ]
                    for r in payload["table7"]
                ],
            )
        )
    idx = np.linspace(0, len(sweep["rpm"]) - 1, min(13, len(sweep["rpm"]))).astype(int)
    print(f"\nDense sweep at {patch} ({len(sweep['rpm'])} speeds, {len(idx)} shown)")
    print(
        format_table(
            ["RPM", "power (mW)", "voltage (V)", "U_tip (µm)"],
            [
                [
                    f"{sweep['rpm'][i]:.0f}",
                    f"{sweep['power_w'][i] * 1e3:.4f}",
                    f"{sweep['voltage_v'][i]:.3f}",
                    f"{sweep['tip_displacement_m'][i] * 1e6:.2f}",
                ]
                for i in idx
            ],
        )
    )
    if args.rpm:
        print("\nget_harvested_power")
        pairs = zip(args.rpm, payload["lookup"]["power_w"], strict=True)
        print(format_table(["RPM", "power (mW)"], [[f"{r:g}", f"{p * 1e3:.5f}"] for r, p in pairs]))
    return 0


def cmd_optimise(args) -> int:
    study = _study(args)
    res = optimise_patch(study, condition=args.condition)
    if args.json:
        print_json(res)
        return 0
    print(f"Patch length × load optimisation at {res['patch']}, {res['condition']} ({res['rpm']:.0f} RPM) — §2.10")
    rows = [
        [k, f"{res[k]['length_m'] * 1e3:.1f}", f"{res[k]['load_ohm'] / 1e3:.1f}", f"{res[k]['power_w'] * 1e3:.4f}"]
        for k in ("baseline", "grid_optimum", "optimum")
    ]
    print(format_table(["point", "length (mm)", "load (kΩ)", "power (mW)"], rows))
    return 0


def cmd_sensitivity(args) -> int:
    study = _study(args)
    oat = one_at_a_time(study, condition=args.condition, delta=args.delta)
    sob = sobol_indices(study, condition=args.condition, delta=args.delta, n_base=args.sobol_n)
    if args.json:
        print_json({"one_at_a_time": oat, "sobol": sob})
        return 0
    print(f"One-at-a-time ±{args.delta * 100:g} % at {study.base.patch.name}, {args.condition} — §2.11")
    print(
        format_table(
            ["parameter", "−δ change (%)", "+δ change (%)"],
            [[r["parameter"], f"{r['low_change_pct']:+.2f}", f"{r['high_change_pct']:+.2f}"] for r in oat["rows"]],
        )
    )
    print(f"\nSobol indices ({sob['n_evaluations']} model evaluations)")
    print(
        format_table(
            ["parameter", "S1", "±", "ST", "±"],
            [[r["parameter"], *(f"{r[k]:.3f}" for k in ("S1", "S1_conf", "ST", "ST_conf"))] for r in sob["rows"]],
        )
    )
    return 0


def cmd_mission(args) -> int:
    study = _study(args)
    if flight.wants_flight(args):
        return flight.cmd_mission_flight(args, study)
    lookup = build_lookup(study, args.patch, extrapolate="error")
    res = mission_budget(lookup, arms=args.arms)
    if args.json:
        print_json(res)
        return 0
    print(f"Mission energy budget, {res['duration_s']:.0f} s, patch {lookup.patches[0]} — §2.12")
    print(
        format_table(
            ["phase", "duration (s)", "RPM", "energy/patch (mJ)"],
            [
                [
                    p["name"],
                    f"{p['duration_s']:g}",
                    f"{p['rpm']:g}" + (f"→{p['rpm_end']:g}" if p["rpm_end"] else ""),
                    f"{p['energy_per_patch_j'] * 1e3:.3f}",
                ]
                for p in res["phases"]
            ],
        )
    )
    print()
    print(
        format_table(
            ["quantity", "value"],
            [
                ["energy per patch (mJ)", f"{res['energy_per_patch_j'] * 1e3:.2f}"],
                [f"energy, {res['arms']} arms (mJ)", f"{res['energy_total_j'] * 1e3:.2f}"],
                ["BLE transmissions (8 µJ)", f"{res['ble_transmissions']:.0f}"],
                ["altimeter seconds (1 mW)", f"{res['altimeter_s']:.1f}"],
                ["BLE-node hours (16 µW)", f"{res['ble_node_h']:.2f}"],
                ["share of 11.1 V × 2.8 Ah pack (%)", f"{res['pack_share_pct']:.2e}"],
                ["sensor load (5 mW) covered, mission mean (%)", f"{res['sensor_load_covered_pct']:.2f}"],
                ["sensor load covered at max throttle (%)", f"{res['sensor_load_covered_at_max_pct']:.2f}"],
            ],
        )
    )
    return 0


def cmd_report(args) -> int:
    from piezonav.harvest.report.document import write_report

    study = _study(args)
    path = write_report(study, args.out, sobol_n=args.sobol_n, frame=args.frame, circuit=args.circuit)
    if args.json:
        print_json({"report": str(path)})
    else:
        print(f"report written to {path}")
    return 0


def _frame_setup(args, with_patches: bool = True):
    """The frame of ``--preset`` / ``--config``, with ``--hub``, ``--beam``, ``--elements``, ``--forcing``
    and ``--load`` applied on top (``with_patches=False``: the bare frame, for modal analysis)."""
    from dataclasses import replace

    from piezonav.harvest.inputs.config_file import frame_setup, load_frame

    setup = load_frame(args.config, args.preset) if args.config else frame_setup(args.preset)
    changes = {k: v for k, v in (("hub", args.hub), ("beam", args.beam), ("n_elements", args.elements)) if v is not None}
    spec = replace(setup.spec, **changes, **({} if with_patches else {"patches": ()}))
    forcing = replace(setup.forcing, convention=args.forcing) if getattr(args, "forcing", None) else setup.forcing
    load = args.load if getattr(args, "load", None) is not None else setup.load_ohm
    return replace(setup, spec=spec, forcing=forcing, load_ohm=load)


def _frame_table(args, rpm):
    from piezonav.harvest.coupled.frame_coupled import power_table
    from piezonav.harvest.structure.frame import build_frame

    setup = _frame_setup(args)
    return setup, power_table(build_frame(setup.spec), setup.spec.patches, rpm, setup.forcing, loads_ohm=setup.load_ohm)


def cmd_frame_response(args) -> int:
    setup, table = _frame_table(args, args.rpm)
    spec, forcing = setup.spec, setup.forcing
    cs, per_motor = table.common_speed(), table.per_motor()
    rows = [{"rpm": float(r), "patch": p, "mean_w": float(cs["mean"][i, k]), "envelope_w": float(cs["envelope"][i, k]),
             "per_motor_w": per_motor[i, :, k].tolist()}
            for k, r in enumerate(table.rpm) for i, p in enumerate(table.patches)]
    payload = {"preset": setup.name, "config": args.config, "hub": spec.hub, "beam": spec.beam,
               "forcing": forcing.convention, "load_ohm": setup.load_ohm, "tones": list(table.tones), "rows": rows}
    return _emit(args, payload, ["RPM", "patch", "mean (mW)", "envelope (mW)", "per motor 1..4 (mW)"],
                 [[f"{r['rpm']:.0f}", r["patch"], f"{r['mean_w'] * 1e3:.4f}", f"{r['envelope_w'] * 1e3:.4f}",
                   " / ".join(f"{v * 1e3:.4f}" for v in r["per_motor_w"])] for r in rows],
                 f"Patch power on the {setup.name} frame (hub {spec.hub}, {forcing.convention} forcing, "
                 f"{setup.load_ohm / 1e3:g} kΩ each; mean: motors at random phases, envelope: all in phase)")


def cmd_frame_mission(args) -> int:
    if flight.wants_flight(args):
        return flight.cmd_frame_mission_flight(args, _frame_setup(args))
    from piezonav.data import paper_values
    from piezonav.harvest.studies.mission import MISSION_RPM, frame_mission

    setup, table = _frame_table(args, MISSION_RPM)
    spec, forcing = setup.spec, setup.forcing
    mission = frame_mission(table)
    shortcut = mission_budget(build_lookup(), arms=4)["energy_total_j"]
    paper = paper_values()["section2_12"]
    payload = {"preset": setup.name, "config": args.config, "hub": spec.hub, "beam": spec.beam,
               "forcing": forcing.convention, "load_ohm": setup.load_ohm,
               "mean_energy_j": mission["mean"]["energy_total_j"], "envelope_energy_j": mission["envelope"]["energy_total_j"],
               "per_patch_j": mission["per_patch_j"], "single_arm_times_four_j": shortcut,
               "paper_four_arm_j": paper["energy_four_arm_mj"] * 1e-3, "duration_s": mission["mean"]["duration_s"]}
    rows = [["frame, motors at random phases (mean)", f"{payload['mean_energy_j'] * 1e3:.2f}"],
            ["frame, motors in phase (envelope)", f"{payload['envelope_energy_j'] * 1e3:.2f}"],
            ["one arm × 4 (paper preset, P3)", f"{shortcut * 1e3:.2f}"],
            ["paper §2.12", f"{paper['energy_four_arm_mj']:g}"]]
    return _emit(args, payload, ["four root patches, 10-min mission", "energy (mJ)"], rows,
                 f"Four-arm budget on the {setup.name} frame (hub {spec.hub}, {forcing.convention} forcing)")


def cmd_frame_table(args) -> int:
    from piezonav.files import atomic_write_json

    if args.points < 2 or not (0 < args.rpm_min < args.rpm_max <= MAX_MOTOR_RPM):
        raise ValueError(f"rpm grid: need 0 < --rpm-min < --rpm-max ≤ {MAX_MOTOR_RPM:g} and --points ≥ 2, got "
                         f"{args.rpm_min}, {args.rpm_max}, {args.points}")
    setup, table = _frame_table(args, np.linspace(args.rpm_min, args.rpm_max, args.points))
    spec = setup.spec
    atomic_write_json(args.out, table.to_json(preset=setup.name, hub=spec.hub, beam=spec.beam,
                                              forcing=setup.forcing.convention, load_ohm=setup.load_ohm,
                                              units="power_w: W per patch load, patch × motor × tone × rpm"))
    per_motor = table.per_motor()
    rows = [[p, *(f"{per_motor[i, j].max() * 1e3:.4f}" for j in range(per_motor.shape[1]))]
            for i, p in enumerate(table.patches)]
    payload = {"out": args.out, "patches": list(table.patches), "rpm_points": len(table.rpm),
               "peak_per_motor_w": per_motor.max(axis=2).tolist()}
    return _emit(args, payload, ["patch", *(f"motor {j + 1} peak (mW)" for j in range(per_motor.shape[1]))], rows,
                 f"P_ij(rpm) of the {setup.name} frame on {args.rpm_min:g}–{args.rpm_max:g} RPM "
                 f"({args.points} points) written to {args.out}")


def cmd_frame_modal(args) -> int:
    from piezonav.harvest.structure.frame import modal_summary, mode_numbers

    setup = _frame_setup(args, with_patches=False)
    spec = setup.spec
    payload = {"preset": setup.name, "config": args.config, **modal_summary(spec, args.modes)}
    return _emit(args, payload, ["modes", "f (Hz)", "family", "arms", "energy share (out / in / torsion / axial)"],
                 [[mode_numbers(c["modes"]), f"{c['freq_hz']:.2f}", c["family"], c["arm_pattern"],
                   " / ".join(f"{v:.2f}" for v in c["energy_share"].values())] for c in payload["clusters"]],
                 f"Modes of the {setup.name} X-frame, hub {spec.hub}, {spec.beam}, {spec.n_elements} elements per arm "
                 f"(a repeated frequency's modes as one row: energy summed over them, the arm motions they span)")


def _register_frame(hs) -> None:
    """``piezonav harvest frame modal|response|table|mission``."""
    frame = hs.add_parser("frame", help="the four-arm X-frame (3-D beam FE, hub clamped or free)")
    fs = frame.add_subparsers(dest="frame_command", required=True, metavar="STUDY")

    def frame_common(p, patches: bool):
        p.add_argument("--preset", default="paper-frame", choices=("paper-frame", "f450-frame"),
                       help="paper-frame: four of the paper's arms, no masses (default); f450-frame: a flying F450")
        p.add_argument("--config", metavar="FILE.toml", help="a frame TOML file over the preset (format: "
                       "piezonav.harvest.inputs.config_file.load_frame)")
        p.add_argument("--hub", choices=("clamped", "free"), help="hub boundary condition (default: the preset's)")
        p.add_argument("--beam", choices=("euler-bernoulli", "timoshenko"), help="beam theory (default: the preset's)")
        p.add_argument("--elements", type=int, help="elements per arm (default: the preset's)")
        p.add_argument("--json", action="store_true", help="print machine-readable JSON")
        if patches:
            p.add_argument("--forcing", choices=("physical", "paper"),
                           help="rotor forces: physical (rotating imbalance, thrust ripple) or the paper's vertical "
                                "blade-pass force (default: paper for paper-frame, physical for f450-frame)")
            p.add_argument("--load", type=float, help="load per patch, ohm (default: the file's, else 100k)")

    p = fs.add_parser("modal", help="modes of the frame, each frequency classified (family, how the arms move together)")
    frame_common(p, patches=False)
    p.add_argument("--modes", type=int, default=16, help="at least this many modes (a repeated frequency is completed)")
    p.set_defaults(handler=cmd_frame_modal)
    p = fs.add_parser("response", help="power of a P3 patch at each arm root, per motor, mean and envelope")
    frame_common(p, patches=True)
    p.add_argument("--rpm", type=float, nargs="+", default=[5200.0, 7100.0, 9000.0], help="motor speeds (all motors)")
    p.set_defaults(handler=cmd_frame_response)
    p = fs.add_parser("table", help="export the per-patch × per-motor power table P_ij(rpm) for the env (JSON)")
    frame_common(p, patches=True)
    p.add_argument("--out", required=True, help="output JSON file")
    p.add_argument("--rpm-min", type=float, default=4000.0)
    p.add_argument("--rpm-max", type=float, default=10000.0)
    p.add_argument("--points", type=int, default=61)
    p.set_defaults(handler=cmd_frame_table)
    p = fs.add_parser("mission", help="§2.12's four-arm budget recomputed on the frame (or flown through a circuit)")
    frame_common(p, patches=True)
    flight.add_flight_options(p, frame=True)
    p.set_defaults(handler=cmd_frame_mission)


def _register_circuit_and_bench(hs) -> None:
    """``piezonav harvest circuit|simulate|calibrate``: the circuits at steady speeds and the bench rig."""
    p = hs.add_parser("circuit", help="AC, DC bridge, SSHI and LTC3588-like chain side by side (steady speeds)")
    _common(p)
    p.add_argument("--patch", default="P3")
    p.add_argument("--condition", nargs="+", help="operating conditions (default: all of the study's)")
    p.set_defaults(handler=lambda args: flight.cmd_circuit(args, _study(args)))

    p = hs.add_parser("simulate", help="write a synthetic bench record (clamped arm, voltage across the load, CSV)")
    _common(p)
    p.add_argument("--rpm", type=float, help="a steady speed")
    p.add_argument("--rpm-ramp", metavar="R0,R1", help="a linear run-up from R0 to R1 RPM")
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--sample-rate", type=float, default=10_000.0, help="Hz (default 10,000, the paper's plan)")
    p.add_argument("--noise-std", type=float, default=0.0, help="Gaussian voltage noise, V (default 0)")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument("--out", required=True, help="output CSV (time_s,voltage_v,rpm; load_ohm in a # header)")
    p.set_defaults(handler=lambda args: flight.cmd_simulate(args, _study(args)))

    p = hs.add_parser("calibrate", help="fit damping ratio and excitation scale (and coupling) to bench records")
    _common(p)
    p.add_argument("records", nargs="+", metavar="REC.csv")
    p.add_argument("--fit-coupling", action="store_true", help="also fit a factor on d31")
    p.set_defaults(handler=lambda args: flight.cmd_calibrate(args, _study(args)))


def register(sub: argparse._SubParsersAction) -> None:
    harvest = sub.add_parser("harvest", help="piezoelectric harvesting model of the arm (Section 2)")
    hs = harvest.add_subparsers(dest="harvest_command", required=True, metavar="STUDY")

    p = hs.add_parser("modal", help="natural frequencies: FE vs closed form (Table 4)")
    _common(p)
    p.add_argument("--elements", type=int, help="number of elements (default: the preset's)")
    p.add_argument("--modes", type=int, default=6)
    p.add_argument("--convergence", action="store_true", help="also run the mesh-convergence study")
    p.set_defaults(handler=cmd_modal)

    _register_frame(hs)

    p = hs.add_parser("response", help="harmonic response to motor excitation (Table 5) and FRFs")
    _common(p)
    p.add_argument("--with-patch", action="store_true", help="include the default patch in the structure")
    p.add_argument("--frf", action="store_true", help="include the unit-force FRF over the frequency grid (JSON)")
    p.set_defaults(handler=cmd_response)

    p = hs.add_parser("patches", help="harvested power at each patch and condition (Table 6)")
    _common(p)
    p.set_defaults(handler=cmd_patches)

    p = hs.add_parser("rpm-sweep", help="power vs motor speed (Table 7), dense sweep, harvest lookup")
    _common(p)
    p.add_argument("--patch", help="patch name (default: the preset's default patch, P3)")
    p.add_argument("--rpm-min", type=float, default=4000.0)
    p.add_argument("--rpm-max", type=float, default=10000.0)
    p.add_argument("--points", type=int, default=601)
    p.add_argument("--rpm", type=float, nargs="+", help="evaluate get_harvested_power at these speeds")
    p.set_defaults(handler=cmd_rpm_sweep)

    p = hs.add_parser("optimise", help="patch length × load optimisation (§2.10)")
    _common(p)
    p.add_argument("--condition", default="max_throttle")
    p.set_defaults(handler=cmd_optimise)

    p = hs.add_parser("sensitivity", help="one-at-a-time and Sobol sensitivity (§2.11)")
    _common(p)
    p.add_argument("--condition", default="hover")
    p.add_argument("--delta", type=float, default=0.10, help="relative variation (default 0.10)")
    p.add_argument("--sobol-n", type=int, default=128, help="Sobol base sample size (power of 2)")
    p.set_defaults(handler=cmd_sensitivity)

    p = hs.add_parser("mission", help="mission energy budget (§2.12), or a flight through a circuit")
    _common(p)
    p.add_argument("--patch", default="P3")
    p.add_argument("--arms", type=int, default=4)
    flight.add_flight_options(p)
    p.set_defaults(handler=cmd_mission)

    _register_circuit_and_bench(hs)

    p = hs.add_parser("report", help="Markdown report with figures, paper values beside ours")
    _common(p)
    p.add_argument("--out", default="report", help="output directory (default report/)")
    p.add_argument("--sobol-n", type=int, default=128)
    p.add_argument("--frame", action="store_true", help="add the four-arm frame section (≈ 10 s more)")
    p.add_argument("--circuit", action="store_true", help="add the deployment-circuit section (≈ 1 min more)")
    p.set_defaults(handler=cmd_report)
