"""``piezonav export``, ``fly`` and ``sitl`` from the command line: a tiny nav run exported and flown (its policy is
untrained: the flight ends on time and lands), the log's columns, and every bad input one line with exit 2."""

import csv
import threading

import pytest

from piezonav.cli import main
from piezonav.deploy.fly import LOG_COLUMNS
from piezonav.deploy.sitl import Sitl, SitlSettings

#: World 0's episode 0: its start 3.74 m above the floor leaves the untrained policy room for 2 s of flight above
#: the floor fence (episode 18, 1.25 m up, is shorter to climb but ends in a floor-breach hold).
EPISODE = 0
TINY = ["--seeds", "7", "--steps", "192", "--curve-every", "64", "--checkpoint-every", "192", "--episodes", "2",
        "--set", "hidden=[8]", "--set", "warmup_steps=40", "--set", "batch_size=8", "--set", "buffer_size=128",
        "--workers", "1"]


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("cli") / "sac")
    assert main(["train", "--algo", "sac", *TINY, "--out", out]) == 0
    return out


def test_export_then_fly_the_onnx_policy(nav_run, tmp_path, capsys):
    onnx = str(tmp_path / "policy.onnx")
    assert main(["export", nav_run, "--out", onnx]) == 0
    assert "policy of seed 7" in capsys.readouterr().out
    sitl = Sitl(SitlSettings(port=14_690, time_scale=4.0, episode=EPISODE))
    thread = threading.Thread(target=sitl.run, daemon=True)
    thread.start()
    log = str(tmp_path / "f.csv")
    try:
        code = main(["fly", onnx, "--connect", "udp:127.0.0.1:14690", "--seconds", "2", "--time-scale", "4",
                     "--episode", str(EPISODE),
                     "--log", log, "--fence", "100", "--min-battery", "0"])
    finally:
        sitl.stop.set()
        thread.join(timeout=10)
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "2 s flown" in out.out and "connect -> preflight -> arm -> offboard -> takeoff -> mission -> land -> disarm" in out.out
    rows = list(csv.reader(open(log)))
    assert tuple(rows[0]) == LOG_COLUMNS and len(rows) > 20
    assert rows[-1][-2:] == ["disarm", "disarm -> end (ok): disarmed (its heartbeat says so)"]
    z = [float(r[3]) for r in rows[1:] if r[3] not in ("", "nan")]
    assert z[0] == pytest.approx(-5.0, abs=0.05) and max(z) > -4.5 and z[-1] < max(z) - 0.3   # up from the floor, down
    # one event row per transition, none in between (the stream requests all accepted)
    events = [r[-1] for r in rows[1:] if r[-1]]
    assert len(events) == 8 and all(" -> " in e for e in events)


def test_bad_inputs_are_one_line_exit_2(nav_run, tmp_path, capsys):
    cases = [(["fly", str(tmp_path)], "config"), (["fly", str(tmp_path / "x.onnx")], "policy"),
             (["fly", nav_run, "--connect", "udp:127.0.0.1"], "connect"), (["fly", nav_run, "--seed", "3"], "--seed"),
             (["fly", nav_run, "--seconds", "0"], "seconds"), (["fly", nav_run, "--stale", "-1"], "stale"),
             (["fly", nav_run, "--goal", "1,x,2"], "--goal"), (["fly", nav_run, "--episode", "-1"], "episode"),
             (["fly", nav_run, "--target-system", "0"], "target_system"),
             (["fly", nav_run, "--brake-lag", "-0.1"], "brake_lag_s"),
             (["fly", nav_run, "--origin", "1,2"], "--origin"), (["fly", nav_run, "--origin", "0,0,9"], "takeoff_z"),
             (["sitl", "--port", "0"], "port"), (["sitl", "--episode", "-2"], "episode"),
             (["sitl", "--loss", "1.5"], "loss"), (["sitl", "--time-scale", "0"], "time_scale"),
             (["sitl", "--dynamics", "blimp"], "dynamics"), (["export", nav_run, "--out", "p.txt"], "--out")]
    for argv, word in cases:
        code = _exit_code(argv)
        err = capsys.readouterr().err.strip()
        assert code == 2 and word in err and "\n" not in err and "Traceback" not in err, (argv, err)


def _exit_code(argv) -> int:
    """The command's exit code, whether it returns it or argparse exits with it."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code
