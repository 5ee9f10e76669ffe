"""The user cache: where results that depend only on this installation are kept between runs, keyed entries that
are never read half-written or stale.

An entry is one JSON file ``{"key": …, "payload": …}``, written to a temporary name and renamed
(:func:`piezonav.files.atomic_write_text`). :func:`read_entry` returns the payload only when the file parses and its
key is the one asked for; anything else (no file, a torn or foreign file, another key) reads as a miss, and the
caller recomputes and overwrites it. :func:`source_digest` fingerprints the installed package, so that a key built
from it changes whenever any of its code or data does, also between releases of one version in a checkout.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from pathlib import Path
from typing import Any

from piezonav.files import atomic_write_text

PACKAGE_DIR = Path(__file__).resolve().parent


def cache_dir() -> Path:
    """Where piezonav caches (``$PIEZONAV_CACHE_DIR``, else the XDG user cache: ``~/.cache/piezonav``)."""
    if os.environ.get("PIEZONAV_CACHE_DIR"):
        return Path(os.environ["PIEZONAV_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "piezonav"


@functools.cache
def source_digest() -> str:
    """SHA-256 (hex) over the relative path and bytes of every file of the installed package (``__pycache__``
    excluded): its code and its package data. Computed once per process (≈ 20 ms)."""
    h = hashlib.sha256()
    for path in sorted(p for p in PACKAGE_DIR.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        h.update(str(path.relative_to(PACKAGE_DIR)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def key_of(parts: dict) -> str:
    """SHA-256 (hex) of ``parts`` (JSON-able; its key order does not matter)."""
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def read_entry(path: Path, key: str) -> Any | None:
    """The payload stored at ``path`` under ``key``; None when there is no such file, it does not parse (torn,
    foreign) or it holds another key."""
    try:
        entry = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(entry, dict) or entry.get("key") != key or "payload" not in entry:
        return None
    return entry["payload"]


def write_entry(path: Path, key: str, payload: Any) -> None:
    """Store ``payload`` (JSON-able) at ``path`` under ``key``, atomically (a reader sees the old entry or this)."""
    atomic_write_text(path, json.dumps({"key": key, "payload": payload}))
