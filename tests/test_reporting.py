"""The report mechanism's sections computed in threads: the same merged results, in order, whatever the count."""

from __future__ import annotations

import threading
import time

import pytest

from piezonav.reporting import Section, compute_sections, map_threads


def test_map_threads_keeps_the_items_order_and_runs_them_at_once():
    seen = set()

    def slow_square(x):
        seen.add(threading.get_ident())
        time.sleep(0.05 * (3 - x))          # the first item finishes last
        return x * x

    assert map_threads(slow_square, [0, 1, 2], workers=3) == [0, 1, 4]
    assert len(seen) == 3


def test_map_threads_raises_the_first_failure_in_order():
    def fail_on_odd(x):
        if x % 2:
            raise ValueError(f"item {x}")
        return x

    with pytest.raises(ValueError, match="item 1"):
        map_threads(fail_on_odd, [0, 1, 2, 3], workers=2)
    assert map_threads(fail_on_odd, [0, 2], workers=1) == [0, 2]


@pytest.mark.parametrize("workers", [1, 2, 8])
def test_sections_merge_in_their_order_whatever_the_thread_count(workers):
    def part(name, delay):
        def compute(ctx):
            time.sleep(delay)
            return {name: ctx * len(name)}
        return compute

    sections = [Section("a", part("alpha", 0.04)), Section("b", None), Section("c", part("gamma_ray", 0.0)),
                Section("d", part("pi", 0.02))]
    res = compute_sections(sections, 3, workers=workers)
    assert list(res) == ["alpha", "gamma_ray", "pi"]
    assert res == {"alpha": 15, "gamma_ray": 27, "pi": 6}


def test_two_sections_computing_one_key_is_an_error_in_threads_too():
    sections = [Section("first", lambda ctx: {"x": 1}), Section("second", lambda ctx: {"x": 2})]
    with pytest.raises(RuntimeError, match="'second' recomputes \\['x'\\]"):
        compute_sections(sections, None, workers=2)
