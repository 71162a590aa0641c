"""The long fuzz run: the CI fuzz targets (tests/reliability/fuzz_targets.py) with many more
hypothesis examples, reporting per target how many examples were tried and how many
failures were found (a failure is shrunk by hypothesis and printed).

    python bench/fuzz.py [--examples 2000] [--targets recover,bvh] [--seed 0] [--json]

``--json`` prints one JSON line last: ``{"examples": {target: n}, "failures": {target: n},
"seconds": {target: s}, "total_examples": N, "total_failures": N}``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import traceback
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.* importable


def run_target(target, examples: int, seed: int) -> tuple[int, int, float, str]:
    """(examples tried, failures found, seconds, first failure text)."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from tests.reliability.fuzz_targets import mutate, work_dir

    work = work_dir()
    original = target.seed(work)
    if not original:
        return 0, 0, 0.0, "no seed input here"
    tried = 0
    mutations = st.tuples(
        st.one_of(st.none(), st.integers(0, 1 << 22)),
        st.lists(st.tuples(st.integers(0, 1 << 22), st.integers(1, 255)), max_size=8),
    )

    @settings(max_examples=examples, deadline=None, database=None, derandomize=False,
              suppress_health_check=list(HealthCheck))  # fmt: skip
    @given(mutations)
    def run(mutation):
        nonlocal tried
        tried += 1
        target.check(mutate(original, *mutation), work, original)

    import random

    random.seed(seed)
    t0 = time.perf_counter()
    try:
        run()
    except Exception:  # noqa: BLE001 - a found failure: report it, go on with the next target
        return tried, 1, time.perf_counter() - t0, traceback.format_exc(limit=3)
    return tried, 0, time.perf_counter() - t0, ""


def main() -> None:
    from tests.reliability.fuzz_targets import targets

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--examples", type=int, default=2000, help="examples per target")
    p.add_argument("--targets", default="", help="comma-separated (default: all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    wanted = {t for t in args.targets.split(",") if t}
    examples, failures, seconds = {}, {}, {}
    print(f"{'target':<16} {'examples':>9} {'failures':>9} {'s':>8} {'ms/example':>11}")
    for target in targets():
        if wanted and target.name not in wanted:
            continue
        n = args.examples // 10 if target.name in ("c3d", "xdf") else args.examples  # slow
        tried, failed, secs, why = run_target(target, n, args.seed)
        examples[target.name], failures[target.name] = tried, failed
        seconds[target.name] = round(secs, 2)
        per = 1e3 * secs / tried if tried else 0.0
        print(f"{target.name:<16} {tried:>9} {failed:>9} {secs:>8.1f} {per:>11.2f}", flush=True)
        if why:
            print(f"  {target.name}: {why.strip()}", flush=True)
    total_e, total_f = sum(examples.values()), sum(failures.values())
    print(f"{'total':<16} {total_e:>9} {total_f:>9}")
    if args.json:
        print(json.dumps({"examples": examples, "failures": failures, "seconds": seconds,
                          "total_examples": total_e, "total_failures": total_f}))  # fmt: skip


if __name__ == "__main__":
    main()
