"""The reproduction report's Section 2 (the harvesting model's report with the four-arm frame and the deployment
circuit), kept in the user cache between reports.

Section 2 depends on none of the runs: only on the ``paper`` study, the Sobol sample size and the installed code.
Its FE studies and circuit simulations are ≈ 95 % of the uncached report (5–10 minutes on a loaded 2-core EPYC:
``benchmarks/report/README.md``). It is computed once per installation and stored, Markdown, results and figure
PNGs, as one entry of
:mod:`piezonav.user_cache` (``report/harvest_section.json``) under a key of the package's version and source digest,
the study's inputs, the Sobol sample size and the numerical libraries' versions. A report whose key differs, or
that finds the entry torn or unreadable, recomputes and overwrites it; ``$PIEZONAV_REPORT_CACHE=0`` (or
``cache=False``, ``--no-cache``) neither reads nor writes it.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
from importlib import metadata
from pathlib import Path

from piezonav import __version__
from piezonav.files import atomic_write_bytes, jsonable
from piezonav.harvest.inputs.presets import Study, preset
from piezonav.harvest.report.document import compute, draw_figures, render_markdown
from piezonav.harvest.studies.section2_audit import formula_findings, section2_findings
from piezonav.user_cache import cache_dir, key_of, read_entry, source_digest, write_entry

#: The environment variable that turns the cache off (``0``, ``off``, ``no`` or ``false``).
CACHE_ENV = "PIEZONAV_REPORT_CACHE"
#: The entry's layout; part of the key.
FORMAT = "harvest-section/1"
#: Where the section's figures go, relative to the report.
FIG_SUBDIR = "figures/harvest"
#: The libraries whose versions can change the section's numbers or its PNGs; part of the key.
LIBRARIES = ("numpy", "scipy", "jax", "jaxlib", "matplotlib")


def cache_enabled(cache: bool | None = None) -> bool:
    """``cache`` where given, else whether ``$PIEZONAV_REPORT_CACHE`` leaves the cache on (the default)."""
    if cache is not None:
        return cache
    return os.environ.get(CACHE_ENV, "1").strip().lower() not in ("0", "off", "no", "false")


def cache_path() -> Path:
    """The one cache entry (a new key overwrites it): ``<cache dir>/report/harvest_section.json``."""
    return cache_dir() / "report" / "harvest_section.json"


def cache_key(study: Study, sobol_n: int) -> str:
    """The key of the section for ``study`` with ``sobol_n`` Sobol base samples under this installation."""
    libs = {}
    for name in LIBRARIES:
        try:
            libs[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            libs[name] = None
    return key_of({"format": FORMAT, "version": __version__, "source": source_digest(), "study": repr(study),
                   "sobol_n": sobol_n, "libraries": libs})


def _compute_entry(study: Study, sobol_n: int, fig_dir: Path) -> dict:
    """The section computed afresh, its figures drawn into ``fig_dir``: ``{"md", "res", "png": {file: base64}}``;
    ``res`` is the results as JSON gives them back (what a cached report reads)."""
    res = compute(study, sobol_n=sobol_n, frame=True, circuit=True)
    names = {k: Path(v).name for k, v in draw_figures(study, res, fig_dir).items()}
    res["audit_count"] = len(section2_findings(study)) + len(formula_findings(study))
    md = render_markdown(study, res, {k: f"{FIG_SUBDIR}/{n}" for k, n in names.items()})
    png = {n: base64.b64encode((fig_dir / n).read_bytes()).decode() for n in names.values()}
    return {"md": md, "res": json.loads(json.dumps(jsonable(res))), "png": png}


def _figures_of(entry) -> dict[str, bytes] | None:
    """The PNG bytes by file name of a cached entry, or None where the entry is not one :func:`_compute_entry`
    wrote."""
    if not (isinstance(entry, dict) and isinstance(entry.get("md"), str) and isinstance(entry.get("res"), dict)
            and isinstance(entry.get("png"), dict)):
        return None
    try:
        return {Path(n).name: base64.b64decode(b, validate=True) for n, b in entry["png"].items()}
    except (TypeError, ValueError, binascii.Error):
        return None


def harvest_section(fig_dir: str | Path, sobol_n: int = 128, cache: bool | None = None) -> dict:
    """Section 2 of the report of the ``paper`` study: ``{"md": its Markdown, "res": its results}``, with its
    figures in ``fig_dir`` (:data:`FIG_SUBDIR` of the report). From the cache where an entry with this
    installation's key is there (:func:`cache_enabled`), else computed and stored."""
    fig_dir = Path(fig_dir)
    study = preset("paper")
    key = cache_key(study, sobol_n)
    on = cache_enabled(cache)
    entry = read_entry(cache_path(), key) if on else None
    pngs = _figures_of(entry)
    if pngs is None:
        entry = _compute_entry(study, sobol_n, fig_dir)
        if on:
            write_entry(cache_path(), key, entry)
    else:
        for name, data in pngs.items():
            atomic_write_bytes(fig_dir / name, data)
    return {"md": entry["md"], "res": entry["res"]}
