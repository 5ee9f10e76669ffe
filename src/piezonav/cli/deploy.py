"""``piezonav fly`` (a policy on a MAVLink vehicle) and ``piezonav sitl`` (the project's vehicle as one)."""

from __future__ import annotations

import argparse
import sys

from piezonav.cli.output import print_json


def _triple(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected X,Y,Z in metres, got {text!r}")
    return values


def register(subparsers) -> None:
    _register_fly(subparsers)
    _register_sitl(subparsers)


def _register_fly(subparsers) -> None:
    f = subparsers.add_parser(
        "fly", help="fly a trained policy on a MAVLink vehicle (PX4 offboard / ArduPilot guided) at 20 Hz",
        description="From the ground and back: connect, pre-flight checks, arm, OFFBOARD (ArduPilot: GUIDED), take "
                    "off to the episode's start altitude (PX4: by set-points; ArduPilot: NAV_TAKEOFF), fly the "
                    "policy's acceleration set-points toward the goal, land at the goal or after --seconds, disarm. "
                    "Failsafes (stale telemetry, a geofence breach predicted one stopping distance ahead, the floor, "
                    "low battery, a bad action, Ctrl-C, an exception) hold, land, disarm and exit 1; a lost link "
                    "(the autopilot's own failsafe takes over) or the pilot taking over (we stop commanding) exit 1 "
                    "without landing. Each phase is logged (--log, --json).")
    f.add_argument("policy", metavar="RUN_DIR|policy.onnx")
    f.add_argument("--connect", default="udp:127.0.0.1:14540",
                   help="pymavlink connection: udp:HOST:PORT listens where the vehicle sends (default "
                        "udp:127.0.0.1:14540, PX4 SITL's offboard port)")
    f.add_argument("--goal", type=_triple, help="goal X,Y,Z [m] in the env frame (x East, y North, z up; origin the "
                                                "arena's centre); default: the goal of --world/--episode")
    f.add_argument("--origin", type=_triple,
                   help="X,Y,Z [m]: where the EKF's local origin (home, on the ground; LOCAL_POSITION_NED is relative "
                        "to it) lies in the env frame; default: the floor point below the start of --world/--episode "
                        "(where `piezonav sitl` puts the vehicle)")
    f.add_argument("--world", type=int, default=0, help="the sitl world SEED whose goal, start altitude and home to "
                                                        "use (default 0)")
    f.add_argument("--episode", type=int, default=0, help="that world's evaluation episode (default 0)")
    f.add_argument("--seed", type=int, help="which of a run's seeds flies (default its first)")
    f.add_argument("--seconds", type=float, default=30.0, help="flight time before landing (default 30 s)")
    f.add_argument("--log", metavar="FLIGHT.csv", help="write the flight log (time, position, set-point, battery, "
                                                       "supercapacitor voltage, harvest)")
    f.add_argument("--min-battery", type=float, default=10.0, help="land below this battery %% (default 10)")
    f.add_argument("--stale", type=float, default=0.5, help="telemetry older than this [s] is lost (default 0.5)")
    f.add_argument("--fence", type=float, help="geofence: largest |x|, |y| and z [m, env frame] of the stopping point "
                                               "p + v·τ + v·|v|/(2·max_accel) (default: the arena's half-size; below, the "
                                               "floor: home + 0.3 m)")
    f.add_argument("--brake-lag", type=float, help="the vehicle's lag [s] before its position hold brakes at the "
                   "full acceleration, added to the stopping point's reaction time (default: the sitl model's, point "
                   "mass 0.1 s, quadrotor 0.4 s; benchmarks/env/hold_stops.py measures it)")
    f.add_argument("--time-scale", type=float, default=1.0,
                   help="a simulated vehicle's speed-up over real time (sitl --time-scale; default 1)")
    f.add_argument("--target-system", type=int, help="fly only with this MAVLink system's autopilot (default: the "
                   "first autopilot heard; every other sender is ignored and counted)")
    f.add_argument("--json", action="store_true", help="print the flight's summary as JSON")
    f.set_defaults(handler=cmd_fly)


def _register_sitl(subparsers) -> None:
    s = subparsers.add_parser(
        "sitl", help="serve the project's quadrotor or point mass as a MAVLink vehicle over UDP",
        description="A PX4-like vehicle that starts landed and disarmed on the arena floor below the episode's start "
                    "(home; LOCAL_POSITION_NED is relative to it): heartbeat, LOCAL_POSITION_NED, HOME_POSITION, "
                    "ATTITUDE, 8 DISTANCE_SENSOR, BATTERY_STATUS (id 1: the harvest supercapacitor), HARV_PWR, "
                    "GENERATOR_STATUS, SYS_STATUS, EXTENDED_SYS_STATE; takes SET_POSITION_TARGET_LOCAL_NED, arm, "
                    "take-off, OFFBOARD (with a set-point stream) / hold / land (then it disarms itself). Its world is "
                    "an evaluation episode of `piezonav evaluate`.")
    s.add_argument("--dynamics", choices=("point-mass", "quadrotor"), default="point-mass")
    s.add_argument("--sensors", choices=("paper", "body"), default="paper",
                   help="the proximity sensors it reports, the layout the policy was trained with (`piezonav train "
                        "--sensors`): paper (default: 6 fixed rays + the steered goal and velocity rays, custom "
                        "orientation) or body (8 body-fixed VL53L1X in standard orientations, what a real frame "
                        "carries); `fly` refuses a vehicle whose sensors are not its policy's")
    s.add_argument("--host", default="127.0.0.1", help="where the offboard computer listens (default 127.0.0.1)")
    s.add_argument("--port", type=int, default=14540, help="its UDP port (default 14540)")
    s.add_argument("--world", type=int, default=0, help="evaluation seed of the world (default 0)")
    s.add_argument("--episode", type=int, default=0, help="which of its evaluation episodes (default 0)")
    s.add_argument("--latency-ms", type=float, default=0.0, help="one-way delay of every message (default 0)")
    s.add_argument("--jitter-ms", type=float, default=0.0, help="uniform ± jitter on that delay (default 0)")
    s.add_argument("--loss", type=float, default=0.0, help="probability a message is lost, each way (default 0)")
    s.add_argument("--time-scale", type=float, default=1.0, help="simulated seconds per wall second (default 1)")
    s.add_argument("--seconds", type=float, help="stop after this long (default: until interrupted)")
    s.add_argument("--lockstep", action="store_true",
                   help="advance one env step per set-point or command received (simulated time = steps × 50 ms, "
                        "a flight independent of the machine's load); takes no latency, jitter or loss")
    s.add_argument("--listen-port", type=int, default=14580,
                   help="the UDP port it sends from and a ground station can send to; every peer that sends is "
                        "answered (default 14580, PX4 SITL's)")
    s.set_defaults(handler=cmd_sitl)


def cmd_sitl(args: argparse.Namespace) -> int:
    from piezonav.deploy.link import Impairment
    from piezonav.deploy.sitl import Sitl, SitlSettings

    imp = Impairment(args.latency_ms / 1e3, args.jitter_ms / 1e3, args.loss)
    settings = SitlSettings(args.host, args.port, args.dynamics, args.world, args.episode, args.time_scale,
                            args.seconds, imp, args.lockstep, args.listen_port, args.sensors)
    sitl = Sitl(settings)
    goal, home = sitl.vehicle.goal, sitl.vehicle.home
    print(f"piezonav sitl: {args.dynamics} vehicle with {args.sensors} sensors on the ground at home "
          f"{home[0]:.2f},{home[1]:.2f},{home[2]:.2f} m, "
          f"world {args.world} episode {args.episode} (goal {goal[0]:.2f},{goal[1]:.2f},{goal[2]:.2f} m, env frame), "
          f"sending to udp {args.host}:{args.port} from port {args.listen_port}"
          f"{', lockstep' if args.lockstep else ''}; Ctrl-C stops", flush=True)
    sitl.run()
    return 0


def _fly_summary(result, log) -> dict:
    return {"outcome": result.outcome, "reason": result.reason, "setpoints": result.steps,
            "flight_s": result.flight_s, "goal_distance_m": result.goal_distance_m, "landed": result.landed,
            "disarmed": result.disarmed, "bytes_sent": result.bytes_sent, "bytes_received": result.bytes_received,
            "ignored_messages": result.ignored, "phases": result.phases, "log": log}


def cmd_fly(args: argparse.Namespace) -> int:
    from piezonav.deploy.flight_policy import load_flight_policy
    from piezonav.deploy.fly import FlightError, FlySettings, fly, world_start
    from piezonav.deploy.safety import Limits
    from piezonav.deploy.vehicle import world_goal, world_home

    policy = load_flight_policy(args.policy, args.seed)
    limits = Limits(stale_s=args.stale, min_battery_pct=args.min_battery, fence_m=args.fence,
                    brake_lag_s=args.brake_lag)
    settings = FlySettings(args.connect, args.seconds, time_scale=args.time_scale, limits=limits,
                           log=args.log, target_system=args.target_system)
    env, params = policy.env, policy.params
    goal = args.goal if args.goal is not None else world_goal(env, params, args.world, args.episode)
    origin = args.origin if args.origin is not None else world_home(env, params, args.world, args.episode)
    takeoff_z = world_start(env, params, args.world, args.episode)[2]
    try:
        result = fly(policy, settings, goal, origin, takeoff_z)
    except FlightError as exc:
        print(f"piezonav fly: not flown: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print_json(_fly_summary(result, args.log))
    else:
        flown = " -> ".join(result.phase_names)
        print(f"piezonav fly: {result.outcome}: {result.reason} after {result.flight_s:.2f} s, {result.steps} set-points; "
              f"phases {flown}; {result.ending}" + (f"; log -> {args.log}" if args.log else ""),
              file=sys.stdout if result.ok else sys.stderr)
    return 0 if result.ok else 1
