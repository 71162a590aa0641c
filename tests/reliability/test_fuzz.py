"""Property-based fuzzing (hypothesis) of the MCAP reader, recover, the BVH/TRC/CSV/C3D/XDF
importers and the bus attachment parser: any cut or flipped byte gives a result or one
MotionlogError. Bounded here (derandomized, a few seconds); `bench/fuzz.py` runs it long."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.reliability.fuzz_targets import mutate, targets

TARGETS = {t.name: t for t in targets()}
EXAMPLES = {"recover": 25, "mcap_reader": 20, "bvh": 40, "trc": 40, "csv": 30, "c3d": 3,
            "xdf": 15, "bus_attachment": 150}  # fmt: skip

MUTATIONS = st.tuples(
    st.one_of(st.none(), st.integers(0, 1 << 20)),
    st.lists(st.tuples(st.integers(0, 1 << 20), st.integers(1, 255)), max_size=4),
)


@pytest.mark.parametrize("name", list(TARGETS))
def test_fuzz(name, tmp_path_factory):
    target = TARGETS[name]
    work = tmp_path_factory.mktemp(f"fuzz_{name}")
    seed = target.seed(work)
    if not seed:
        pytest.skip(f"{name}: no seed input here")
    target.check(seed, work, seed)  # the unmutated input passes

    @settings(max_examples=EXAMPLES[name], deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))  # fmt: skip
    @given(MUTATIONS)
    def run(mutation):
        target.check(mutate(seed, *mutation), work, seed)

    run()
