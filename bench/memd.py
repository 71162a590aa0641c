"""MEMD speed and accuracy against pysdkit, a whole BVH file, and the realism model's losses.

In one run, on the same inputs (times are process CPU time, the least of the repeats: this
2-core machine is shared, and wall time under a load average of 15-19 measures the
scheduler; wall-time figures are printed beside them):

* seconds per window of our MEMD and pysdkit's MEMD (PyPI, a port of Rehman & Mandic's
  MATLAB code) on a 240-frame, 60 Hz window of real motion (the BVH retargeted to the 25 DOF
  of seed 000 Table 1), 64 directions, Rilling stopping (0.075/0.75/0.075) on both sides; at
  25 DOF (pysdkit's module cap of 16 channels raised inside this script) and at 16 DOF;
* component recovery on a synthetic mixture (25 channels x 480 frames at 60 Hz: 9 Hz and
  2.5 Hz sines, a 0.6 Hz wave and a 0.2 Hz-per-channel chirp-free trend, random phases and
  amplitudes per channel): the smallest correlation of IMF m with component m;
* the largest reconstruction error |sum IMFs + residue - X| (rad);
* a whole BVH file (``--bvh``, default the shared walking clip) decomposed in one MEMD:
  frames, DOF, IMFs, reconstruction error and the motion's duration / compute time;
* the realism model's train/test loss from its metadata beside the seed's (0.41/0.59) and
  the loss of predicting R = 0 on the same held-out windows.

    python bench/memd.py [--bvh FILE] [--model FILE] [--repeat 1] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from motionlog.processors.memd import memd
from motionlog.processors.motion_windows import bvh_robot_angles

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BVH = ROOT.parent / "shared" / "data" / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh"


def mixture(t_len: int = 480, n: int = 25, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.arange(t_len) / 60.0
    parts = []
    for f in (9.0, 2.5, 0.6):
        parts.append(rng.uniform(0.5, 1.5, n) * np.sin(2 * np.pi * f * t[:, None]
                                                       + rng.uniform(0, 2 * np.pi, n)))  # fmt: skip
    return sum(parts) + 0.2 * t[:, None] * rng.uniform(-1, 1, n), parts


CPU: dict[str, float] = {}


WALL: dict[str, float] = {}


def timed(fn, repeat: int, key: str = "") -> tuple[float, object]:
    """Least process CPU time of ``repeat`` runs (its wall time in WALL[key]).

    CPU time, not wall time: this machine is shared (load averages of 15-19 on 2 cores
    while these figures were taken), and wall time then measures the scheduler."""
    best, out = np.inf, None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        cpu = time.process_time() - c0
        if cpu < best:
            best, WALL[key] = cpu, time.perf_counter() - t0
    CPU[key] = best
    return best, out


def pysdkit_memd(x: np.ndarray) -> np.ndarray:
    import pysdkit._emd.memd as pm

    pm._MAX_CHANNELS = max(pm._MAX_CHANNELS, x.shape[1])  # lift the 16-channel cap
    return pm.MEMD(n_dir=64)(x.T)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bvh", default=str(DEFAULT_BVH), help="BVH file to decompose whole")
    ap.add_argument("--model", default=None, help="realism model (default: the shipped one)")
    ap.add_argument("--repeat", type=int, default=1, help="timing repeats (best of)")
    ap.add_argument("--json", action="store_true", help="print one JSON line last")
    args = ap.parse_args()
    threadpool_limits(1)  # one BLAS thread on both sides: CPU time = one core's work

    x, names = bvh_robot_angles(args.bvh)
    window = x[:240]
    rows = []
    speed = {}
    for dof in (25, 16):
        w = window[:, :dof]
        ours_s, res = timed(lambda w=w: memd(w, n_directions=64), args.repeat, f"ours{dof}")
        ref_s, ref = timed(lambda w=w: pysdkit_memd(w), args.repeat, f"ref{dof}")
        ref_err = float(np.abs(ref.sum(0) - w).max())
        speed[dof] = ref_s / ours_s
        rows.append((dof, ours_s, len(res.imfs), ref_s, len(ref) - 1, ref_s / ours_s, ref_err))
        if dof == 25:
            seconds_per_window = ours_s
            recon_err = float(np.abs(res.reconstruct() - w).max())
    print(f"MEMD on {Path(args.bvh).name}, frames 0-239 at 60 Hz, 64 directions, Rilling stop")
    print(f"process CPU time (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"{'DOF':>4} {'ours s':>8} {'IMFs':>5} {'pysdkit s':>10} {'IMFs':>5} {'speedup':>8} "
          f"{'wall-time ratio':>16}")  # fmt: skip
    for dof, o, oi, r, ri, sp, _ in rows:
        wall = WALL[f"ref{dof}"] / WALL[f"ours{dof}"]
        print(f"{dof:>4} {o:8.3f} {oi:5d} {r:10.3f} {ri:5d} {sp:7.1f}x {wall:15.1f}x")

    mix, parts = mixture()
    res = memd(mix)
    corr = [min(np.corrcoef(res.imfs[m][:, n], p[:, n])[0, 1] for n in range(mix.shape[1]))
            for m, p in enumerate(parts)]  # fmt: skip
    recon_err = max(recon_err, float(np.abs(res.reconstruct() - mix).max()))
    print(f"synthetic mixture 25 x 480: min correlation per component {np.round(corr, 4)}")

    t0, c0 = time.perf_counter(), time.process_time()
    whole = memd(x)
    whole_s, whole_cpu = time.perf_counter() - t0, time.process_time() - c0
    whole_err = float(np.abs(whole.reconstruct() - x).max())
    rt = len(x) / 60.0 / whole_cpu
    print(f"whole BVH: {len(x)} frames x {x.shape[1]} DOF at 60 Hz ({len(x) / 60:.1f} s) -> "
          f"{len(whole.imfs)} IMFs (sifts {whole.sifts.tolist()}) in {whole_cpu:.2f} s CPU "
          f"= {rt:.1f}x real time ({whole_s:.2f} s wall = {len(x) / 60.0 / whole_s:.1f}x), "
          f"reconstruction error {whole_err:.1e} rad")  # fmt: skip

    ae = {"train": None, "test": None, "zero_predictor_test": None}
    try:
        from motionlog.processors.realism_model import RealismModel
        from motionlog.processors.synth_realism import default_model_path

        model = RealismModel.load(args.model or default_model_path())
        meta = model.metadata
        ae = {"train": meta["train_loss"], "test": meta["test_loss"],
              "zero_predictor_test": meta["zero_predictor"]["test"]}  # fmt: skip
        print(f"realism AE ({meta['epochs']} epochs, {meta['windows']['train']} train / "
              f"{meta['windows']['test']} test windows, split {meta['split']}): "
              f"train {ae['train']:.3f}, test {ae['test']:.3f}, R = 0 predictor test "
              f"{ae['zero_predictor_test']:.3f}; seed 0.41 / 0.59 (from 0.9 / 1.18). "
              f"Units: {meta['loss']}")  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - the model is optional for the MEMD figures
        print(f"realism AE: no model ({exc})")

    if args.json:
        print(json.dumps({
            "speedup_vs_pysdkit": round(speed[25], 2),
            "seconds_per_window": round(seconds_per_window, 4),
            "component_corr_min": round(float(min(corr)), 4),
            "reconstruction_err": recon_err,
            "bvh": {"frames": len(x), "dof": x.shape[1], "imfs": len(whole.imfs),
                    "reconstruction_err": whole_err, "realtime_factor": round(rt, 2)},
            "ae_loss": ae,
        }))  # fmt: skip


if __name__ == "__main__":
    main()
