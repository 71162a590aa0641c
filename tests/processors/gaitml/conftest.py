"""A short simulated, synced session shared by the learned-gait tests."""

from __future__ import annotations

import subprocess

import pytest

from tests.conftest import MOTIONLOG


def record_synced(folder, seed: int, seconds: float):
    raw, synced = folder / f"raw{seed}.mcap", folder / f"sim{seed}.mcap"
    subprocess.run(
        [
            *MOTIONLOG,
            "record",
            "-o",
            str(raw),
            "--sim",
            "--duration",
            str(seconds),
            "--seed",
            str(seed),
            "--no-video",
        ],
        check=True,
        capture_output=True,
    )
    subprocess.run(
        [*MOTIONLOG, "sync", str(raw), "-o", str(synced)], check=True, capture_output=True
    )
    return synced


@pytest.fixture(scope="session")
def sim_synced(tmp_path_factory):
    """90 s of the simulated rig (seed 7), synced, without labels."""
    return record_synced(tmp_path_factory.mktemp("gaitml"), 7, 90.0)


@pytest.fixture(scope="session")
def sim_session(sim_synced):
    """The same session with the gait-label channels (issue 11 processors) written in."""
    from motionlog.processors.gaitml.session import LABEL_CHAIN
    from motionlog.processors.runtime import run_log

    out = sim_synced.with_name("labelled.mcap")
    run_log(sim_synced, list(LABEL_CHAIN), out=out)
    return out
