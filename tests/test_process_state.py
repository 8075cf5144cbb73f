"""Nothing the library does changes process-wide state, and what it keeps per model is
bounded: a load leaves the garbage collector alone (another thread may rely on it), and a
long-lived model met with many dtypes or devices keeps only a few sets of constants."""

from __future__ import annotations

import gc
import threading
from pathlib import Path

import numpy as np
import pytest

import dqgravity as dqg
from dqgravity.arrays.levels import ConstantCache

from ._urdf_helpers import random_tree_urdf


def test_loading_a_urdf_never_switches_the_garbage_collector(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[str] = []
    monkeypatch.setattr(gc, "disable", lambda: calls.append("disable"))
    monkeypatch.setattr(gc, "enable", lambda: calls.append("enable"))
    path = tmp_path / "tree.urdf"
    path.write_text(random_tree_urdf(np.random.default_rng(0), 12))
    robot = dqg.load(path)
    assert robot.n > 0
    assert calls == []


def test_the_collector_stays_on_while_another_thread_loads(tmp_path: Path) -> None:
    path = tmp_path / "tree.urdf"
    path.write_text(random_tree_urdf(np.random.default_rng(1), 40))
    seen: list[bool] = []
    done = threading.Event()

    def load() -> None:
        for _ in range(20):
            dqg.load(path)
        done.set()

    worker = threading.Thread(target=load)
    worker.start()
    while not done.is_set():
        seen.append(gc.isenabled())
    worker.join()
    assert seen and all(seen)


def test_the_constant_cache_keeps_the_most_recent_entries_only() -> None:
    cache = ConstantCache(size=3)
    for k in range(10):
        cache[k] = str(k)
        assert cache.get(k) == str(k)
    assert len(cache) == 3
    assert cache.get(0) is None
    cache.get(7)  # used: kept over 8, which is now the oldest
    cache[10] = "10"
    assert cache.get(8) is None
    assert cache.get(7) == "7"


def test_a_models_constants_stay_bounded_across_many_keys() -> None:
    robot = dqg.load("ur5")
    levels = robot.levels
    for k in range(200):
        levels.cache[("namespace", k)] = k
    assert len(levels.cache) <= levels.cache.size


def test_the_old_loaders_name_still_works_and_says_where_the_loaders_live() -> None:
    import dqgravity.loaders as old

    with pytest.warns(DeprecationWarning, match=r"dqgravity\.io\.urdf\.reader\.load_urdf"):
        load_urdf = old.load_urdf
    assert load_urdf is dqg.load_urdf
    with pytest.raises(AttributeError):
        old.nothing_here  # noqa: B018
