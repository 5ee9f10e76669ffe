"""Evaluating a policy in ``sitl``: a trained run flown by ``piezonav fly`` over MAVLink against the simulated vehicle.

Shows: a tiny SAC run on the nav env (``piezonav train``; 192 steps, so the policy is untrained — the flight is what
is shown, not the pilot), the software-in-the-loop vehicle that ``piezonav sitl`` serves (here in a thread of this
process, on a free UDP port, 4× faster than real time), and ``piezonav fly RUN_DIR`` flying the run's policy in it:
connect, preflight, arm, offboard, take-off, 2 s of mission, land, disarm. It prints the flight's summary (JSON) and
the first rows of its log (time, position, set-point, battery, phase).

The same with two terminals: ``piezonav sitl --time-scale 4`` and ``piezonav fly RUN_DIR --time-scale 4 --seconds 2
--fence 100 --min-battery 0``; against PX4 or ArduPilot, ``--connect`` names the autopilot.

Run: ``python examples/fly_in_sitl.py [OUT_DIR]`` — about 100 s on 2 busy cores (mostly JAX compiling).
"""

from __future__ import annotations

import csv
import socket
import sys
import tempfile
import threading
from pathlib import Path

from piezonav.cli import main as piezonav
from piezonav.deploy.sitl import Sitl, SitlSettings

TINY = ["--seeds", "7", "--steps", "192", "--curve-every", "64", "--checkpoint-every", "192", "--episodes", "2",
        "--set", "hidden=[8]", "--set", "warmup_steps=40", "--set", "batch_size=8", "--set", "buffer_size=128",
        "--workers", "1"]
#: World 0's episode 0 starts 3.7 m above the floor: room for 2 s of an untrained policy's flight above the fence.
EPISODE = 0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run(out: Path) -> int:
    run_dir = out / "sac_nav"
    assert piezonav(["train", "--algo", "sac", *TINY, "--out", str(run_dir)]) == 0

    port = free_udp_port()
    sitl = Sitl(SitlSettings(port=port, time_scale=4.0, episode=EPISODE))       # what `piezonav sitl` serves
    thread = threading.Thread(target=sitl.run, daemon=True)
    thread.start()
    log = out / "flight.csv"
    try:
        code = piezonav(["fly", str(run_dir), "--connect", f"udp:127.0.0.1:{port}", "--seconds", "2", "--time-scale",
                         "4", "--episode", str(EPISODE), "--log", str(log), "--fence", "100", "--min-battery", "0",
                         "--stale", "2", "--json"])          # --stale 2: a busy machine's telemetry may lag
    finally:
        sitl.stop.set()
        thread.join(timeout=10)
    rows = list(csv.reader(log.open()))
    print(f"\nflight log {log.name}: {len(rows) - 1} rows; columns {', '.join(rows[0][:8])} …; the first set-points:")
    for row in [r for r in rows[1:] if r[7] not in ("", "nan")][:3]:
        print("  " + ", ".join(row[:8]))
    return code


if __name__ == "__main__":
    if len(sys.argv) > 1:
        sys.exit(run(Path(sys.argv[1])))
    with tempfile.TemporaryDirectory() as d:
        sys.exit(run(Path(d)))
