"""The numbers behind ``CLUSTER_RTOL`` (``piezonav.harvest.structure.frame``): how far apart the computed
frequencies of one repeated eigenvalue are, how far another LAPACK driver moves a frequency, and how close two
distinct modes come, for both frame presets, both hubs and both beam theories.

    python benchmarks/goldens/frame_clusters.py [--modes 60]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import scipy.linalg

from piezonav.harvest.inputs.frame_spec import BEAM_THEORIES, frame_preset
from piezonav.harvest.structure import frame as fr


def study(name: str, hub: str, beam: str, n_modes: int) -> dict:
    frame = fr.build_frame(replace(frame_preset(name).with_hub(hub), beam=beam))
    k, m = frame.stiffness, frame.mass
    drivers = {d: np.sqrt(np.clip(scipy.linalg.eigh(k, m, eigvals_only=True, driver=d), 0, None))[:n_modes]
               for d in ("gv", "gvd", "gvx")}
    base = drivers["gvd"]
    elastic = base >= 2 * np.pi * fr.rigid_below_hz(frame)
    f = base[elastic]
    gaps = np.diff(f) / f[1:]
    inside = gaps[gaps <= fr.CLUSTER_RTOL]
    between = gaps[gaps > fr.CLUSTER_RTOL]
    shift = max(float(np.max(np.abs(v[elastic] / f - 1))) for v in drivers.values())
    full = np.sqrt(np.clip(scipy.linalg.eigh(k, m, eigvals_only=True), 0, None))
    bound = 0.5 * np.finfo(float).eps * (full[-1] / f) ** 2
    return {"spread_inside_cluster": float(inside.max()) if inside.size else 0.0,
            "smallest_gap_between": float(between.min()), "driver_shift": shift, "round_off_bound": float(bound.max())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", type=int, default=60)
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("results_frame_clusters.json"))
    args = ap.parse_args(argv)
    rows = {f"{p} / {h} / {b}": study(p, h, b, args.modes) for p in ("paper-frame", "f450-frame")
            for h in ("clamped", "free") for b in BEAM_THEORIES}
    print(f"{'case':42s} {'spread in cluster':>18s} {'other driver':>13s} {'round-off bound':>16s} {'smallest gap':>13s}")
    for case, r in rows.items():
        print(f"{case:42s} {r['spread_inside_cluster']:18.1e} {r['driver_shift']:13.1e} {r['round_off_bound']:16.1e} "
              f"{r['smallest_gap_between']:13.1e}")
    args.out.write_text(json.dumps({"modes": args.modes, "cluster_rtol": fr.CLUSTER_RTOL, "cases": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
