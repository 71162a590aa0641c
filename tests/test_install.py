"""The installed environment is exactly the lock (constraints.txt): names and versions."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

LOCK = Path(__file__).resolve().parents[1] / "constraints.txt"


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _pins(lines: list[str]) -> dict[str, str]:
    pins = {}
    for line in lines:
        m = re.match(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;#]+)", line.strip())
        if m:
            pins[_norm(m.group(1))] = m.group(2)
    return pins


def test_lock_is_generated_and_cpu_only() -> None:
    text = LOCK.read_text()
    assert "pip-compile" in text.splitlines()[0], "the lock says which tool made it"
    pins = _pins(text.splitlines())
    assert pins.get("torch") == "2.13.0+cpu"
    assert not [n for n in pins if n.startswith("nvidia-")]
    for direct in ("numpy", "rerun-sdk", "eclipse-zenoh", "mcap", "mujoco", "pytest", "hypothesis"):
        assert direct in pins, f"{direct} is not pinned"


@pytest.mark.skipif(bool(os.environ.get("MOTIONLOG_UNLOCKED")), reason=".ci/latest: no lock")
def test_installed_packages_match_the_lock() -> None:
    freeze = [sys.executable, "-m", "pip", "freeze", "--exclude-editable"]
    frozen = subprocess.run(freeze, capture_output=True, text=True, check=True).stdout.splitlines()
    installed = _pins(frozen)
    assert installed, "pip freeze listed nothing"
    lock = _pins(LOCK.read_text().splitlines())
    missing = sorted(n for n in installed if n not in lock)
    assert not missing, f"installed but not in constraints.txt: {missing}"
    differ = {n: (v, lock[n]) for n, v in installed.items() if lock[n] != v}
    assert not differ, f"installed version differs from the lock (installed, lock): {differ}"
