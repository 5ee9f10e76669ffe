"""Fuzzed command-line values: every numeric option of the commands that refuse before any training or flight,
given numbers out of range, NaN, ±inf, negatives and strings. A value is run (exit 0) or refused in one line naming
its option (exit 2); a refused command that writes a file leaves nothing in its folder. ``train`` and ``sitl`` stop
where training or the simulator would start (a stub): what is fuzzed is their checks."""

from __future__ import annotations

import tempfile
from pathlib import Path
from unittest import mock

from _fuzz import ARG_TEXT, assert_result_or_refusal, budget, files_under, run_cli
from hypothesis import assume, example, given
from hypothesis import strategies as st

from piezonav.agents import rundir
from piezonav.deploy import sitl

OUT = "{out}"          # replaced by a fresh folder's file per example
PROFILE = "{profile}"  # a one-column RPM profile of 1 s in that folder

TRAIN = ["train", "--algo", "sac", "--seeds", "1", "--workers", "1", "--steps", "1000", "--out", OUT + "/run"]
TABLE = ["harvest", "frame", "table", "--points", "2", "--out", OUT + "/pij.json"]
SIMULATE = ["harvest", "simulate", "--rpm", "5200", "--seconds", "0.5", "--out", OUT + "/rec.csv"]

#: (command, option, what its refusal may call it, the largest value cheap enough to run here — or (that, the
#: smallest refused at once): values between would run for long)
CASES = [
    (["harvest", "modal", "--json"], "--elements", ("elements", "n_elements"), 200),
    (["harvest", "modal", "--json"], "--modes", ("modes",), 50),
    (["harvest", "rpm-sweep", "--json", "--points", "3"], "--rpm-min", ("rpm_min", "rpm-min"), None),
    (["harvest", "rpm-sweep", "--json", "--points", "3"], "--rpm-max", ("rpm_max", "rpm-max"), None),
    (["harvest", "rpm-sweep", "--json"], "--points", ("points",), 5000),
    (["harvest", "rpm-sweep", "--json", "--points", "3"], "--rpm", ("rpm",), None),
    (["harvest", "mission", "--json"], "--arms", ("arms",), None),
    (["harvest", "mission", "--json", "--profile", PROFILE], "--arms", ("arms",), 0),   # > 0: a flight (JAX)
    (["harvest", "frame", "modal", "--json"], "--elements", ("elements", "n_elements"), 12),
    (["harvest", "frame", "modal", "--json"], "--modes", ("modes",), 40),
    (["harvest", "frame", "response", "--json", "--rpm", "5200"], "--load", ("load",), None),
    (["harvest", "frame", "response", "--json"], "--rpm", ("rpm",), None),
    (TABLE, "--rpm-min", ("rpm-min", "rpm_min"), None),
    (TABLE, "--rpm-max", ("rpm-max", "rpm_max"), None),
    (TABLE, "--points", ("points",), 20),
    (TABLE, "--load", ("load",), None),
    (TABLE, "--elements", ("elements", "n_elements"), 12),
    (SIMULATE, "--seconds", ("seconds",), (2, 2001)),                    # 20 M samples at 10 kHz
    (SIMULATE, "--sample-rate", ("sample_rate", "sample-rate"), (5e4, 4.1e7)),
    (SIMULATE, "--noise-std", ("noise_std", "noise-std"), None),
    (SIMULATE, "--seed", ("seed",), None),
    (SIMULATE, "--rpm", ("rpm", "seconds", "sample_rate"), None),       # a slow tone needs a longer record
    (["harvest", "simulate", "--seconds", "0.5", "--out", OUT + "/rec.csv"], "--rpm-ramp",
     ("rpm-ramp", "rpm_ramp", "ramp", "seconds", "sample_rate"), None),
    *((TRAIN, opt, names, None) for opt, names in [
        ("--steps", ("steps",)), ("--curve-every", ("curve-every",)), ("--checkpoint-every", ("checkpoint-every",)),
        ("--episodes", ("episodes",)), ("--workers", ("workers",)), ("--noise", ("noise",)), ("--wind", ("wind",)),
        ("--obstacles", ("obstacles",)), ("--seeds", ("seeds",)), ("--set", ("--set", "NAME=VALUE"))]),
    *((["sitl", "--seconds", "1"], opt, names, None) for opt, names in [
        ("--latency-ms", ("latency",)), ("--jitter-ms", ("jitter",)), ("--loss", ("loss",)),
        ("--time-scale", ("time_scale", "time-scale")), ("--world", ("world",)), ("--episode", ("episode",)),
        ("--seconds", ("seconds",))]),
]


def _case(option: str, word: str):
    """The first case of ``option`` whose command has ``word``."""
    return next(c for c in CASES if c[1] == option and word in c[0])


class Started(Exception):
    """Training or the simulator would start here: the command's checks passed."""


def _too_costly(text: str, largest) -> bool:
    cheap, refused = largest if isinstance(largest, tuple) else (largest, None)
    try:
        value = float(text)
    except ValueError:
        return False
    return cheap is not None and cheap < value and not (refused is not None and value >= refused)


def _run(command: list[str], option: str, value: str) -> tuple[int | str, str, list[str]]:
    with tempfile.TemporaryDirectory() as d:
        out, profile = Path(d) / "out", Path(d) / "flight.csv"
        profile.write_text("time_s,rpm\n0,5200\n1,7100\n")
        argv = [a.replace(OUT, str(out)).replace(PROFILE, str(profile)) for a in command] + [f"{option}={value}"]
        with mock.patch.object(rundir, "train_run", side_effect=Started), mock.patch.object(sitl, "Sitl", side_effect=Started):
            try:
                code, _, err = run_cli(argv)
            except Started:
                code, err = "started", ""
        return code, err, files_under(out) if out.exists() else []


@budget(60)
@given(case=st.sampled_from(CASES), value=ARG_TEXT)
@example(case=_case("--arms", "mission"), value="0")
@example(case=_case("--arms", "{profile}"), value="0")       # the one-column profile's --arms 0 named "n"
@example(case=_case("--arms", "mission"), value="-3")
@example(case=_case("--points", "rpm-sweep"), value="1")
@example(case=_case("--elements", "modal"), value="1")        # named n_modes only: 6 modes need 3 elements
@example(case=_case("--points", "table"), value="1")
@example(case=_case("--modes", "frame"), value="0")
@example(case=_case("--steps", "train"), value="--")         # argparse (3.11) gave --steps=-- an empty list
@example(case=_case("--load", "response"), value="--")
@example(case=_case("--rpm-max", "table"), value="inf")      # passed the check, NaN speeds
@example(case=_case("--rpm", "response"), value="1e+300")    # OverflowError: no motor speed had a bound
@example(case=_case("--rpm-max", "rpm-sweep"), value="1e300")
@example(case=_case("--seconds", "simulate"), value="1e9")   # MemoryError: 1e13 samples
@example(case=_case("--sample-rate", "simulate"), value="1e308")
@example(case=_case("--sample-rate", "simulate"), value="1.0")  # 0 samples: "zero-size array to reduction operation"
def test_a_value_runs_or_is_refused_naming_its_option(case, value):
    command, option, names, largest = case
    assume(not _too_costly(value, largest))
    code, err, written = _run(command, option, value)
    if code == "started":
        return
    assert_result_or_refusal(code, err, (option, *names))
    if code == 2:
        assert [f for f in written if not f.startswith("run")] == [], f"refused, yet left {written}"
    else:
        assert not any(f.endswith(".tmp") for f in written), written
