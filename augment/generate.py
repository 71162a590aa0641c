"""The ``motionlog augment`` methods and their outputs: BVH files with the source skeleton
and sessions (MCAP, as ``motionlog import`` makes them) carrying provenance.

Every generated motion gets ``DIR/<method>_<k>.bvh`` and ``DIR/<method>_<k>.mcap``; the
session's metadata record ``motionlog.augment`` holds the method, its parameters, the source
motions and the model (file, sha256, training files, licence); ``DIR/augment.json`` lists all.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from motionlog.capture.importers.bvh import BvhMotion
from motionlog.schemas.errors import MotionlogError

from .bvh_writer import write_bvh
from .keyframe import KeyframeIKAugmenter, load_regions
from .motion import Clip
from .timescale import SCALE_RANGE, random_factor, scale_time
from .train import MotionGenerator

BANDAI_LICENCE = "CC BY-NC 4.0 (Bandai-Namco-Research-Motiondataset)"


@dataclass
class Augmented:
    """One generated motion and its provenance document."""

    bvh: BvhMotion
    provenance: dict[str, Any]


def licence_of(sources: Iterable[str]) -> str:
    """The data licence a generated motion inherits from its sources (by file name)."""
    return BANDAI_LICENCE if any("dataset-" in Path(s).name for s in sources) else (
        "as the source motions")  # fmt: skip


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def augment_vae(model: MotionGenerator, n: int, rng: np.random.Generator,
                near_sampling: bool | None = None) -> list[Augmented]:  # fmt: skip
    """``n`` motions from a trained generator (VAE or GAN)."""
    near = model.near_sampling if near_sampling is None else near_sampling
    path = getattr(model, "path_", None)
    model_doc = {
        "file": str(path) if path else None,
        "sha256": file_sha256(path) if path else None,
        "kind": model.kind,
        "params": model.params(),
        "train_files": [Path(f).name for f in model.train_files_],
        "licence": licence_of(model.train_files_),
    }
    out = []
    for g in model.sample(n, rng, near_sampling=near):
        bvh = model.format_.to_bvh(g.features, model.frame_time_, g.start)
        prov = {
            "method": model.kind,
            "parameters": {
                "near_sampling": bool(near and model.kind == "vae"),
                "near_n": model.near_n,
                "phase_aligned_cycles": bool(getattr(model, "cycles_", False)),
                "frames": len(g.features),
            },  # fmt: skip
            "sources": g.sources,
            "model": model_doc,
            "licence": model_doc["licence"],
        }
        out.append(Augmented(bvh, prov))
    return out


def augment_ik(clips: Sequence[Clip], n: int, rng: np.random.Generator,
               content: str | None = None, regions: str | Path | None = None,
               time_scaling: bool = False) -> list[Augmented]:  # fmt: skip
    """``n`` IK-augmented motions, cycling through ``clips`` (one content class)."""
    content = content or _one_content(clips)
    doc = load_regions(regions)
    aug = KeyframeIKAugmenter(content, doc).fit(list(clips))
    out = []
    for k in range(n):
        clip = clips[k % len(clips)]
        res = aug.augment(clip, rng)
        params: dict[str, Any] = {"regions": str(regions) if regions else "shipped regions.toml",
                                  "effectors": res.provenance["effectors"],
                                  "limits_deg": "input range +- "
                                  f"{aug.defaults_.get('limit_margin_deg', 15.0)}"}  # fmt: skip
        bvh = res.bvh
        method = "ik"
        if time_scaling:
            f = random_factor(rng)
            bvh = scale_time(Clip(clip.name, bvh, clip.source), f)
            params["time_factor"] = round(f, 4)
            method = "ik+time"
        prov = {"method": method, "content": content, "parameters": params,
                "sources": [Path(clip.source).name], "model": None,
                "licence": licence_of([clip.source])}  # fmt: skip
        out.append(Augmented(bvh, prov))
    return out


def augment_time(clips: Sequence[Clip], n: int, rng: np.random.Generator,
                 scale_range: tuple[float, float] = SCALE_RANGE) -> list[Augmented]:  # fmt: skip
    """``n`` temporally scaled motions (factor uniform in ``scale_range``), cycling clips."""
    out = []
    for k in range(n):
        clip = clips[k % len(clips)]
        f = random_factor(rng, scale_range)
        prov = {"method": "time", "parameters": {"time_factor": round(f, 4),
                                                 "range": list(scale_range)},
                "sources": [Path(clip.source).name], "model": None,
                "licence": licence_of([clip.source])}  # fmt: skip
        out.append(Augmented(scale_time(clip, f), prov))
    return out


def _one_content(clips: Sequence[Clip]) -> str:
    contents = {c.content for c in clips}
    if len(contents) != 1 or "" in contents:
        raise MotionlogError(
            "IK augment: give --content CLASS (the inputs' file names name "
            f"{sorted(contents - {''}) or 'no'} Bandai content)"
        )
    return contents.pop()


def write_outputs(items: Sequence[Augmented], out_dir: str | Path, prefix: str,
                  sessions: bool = True, command: str = "") -> list[dict[str, Any]]:  # fmt: skip
    """Write every motion as BVH and (``sessions``) as a session; returns the manifest rows."""
    from motionlog.capture.importers import import_files
    from motionlog.capture.importers.common import write_session

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MotionlogError(f"{out}: cannot create ({exc.strerror})") from None
    created = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    rows = []
    for k, item in enumerate(items):
        stem = f"{prefix}_{k:04d}"
        bvh_path = write_bvh(item.bvh, out / f"{stem}.bvh")
        prov = dict(item.provenance, created=created, command=command, bvh=bvh_path.name,
                    frames=len(item.bvh.values), rate_hz=1.0 / item.bvh.frame_time)  # fmt: skip
        row = {"bvh": bvh_path.name, **prov}
        if sessions:
            session = import_files([bvh_path], device="mocap")
            session.metadata["motionlog.augment"] = prov
            session.metadata["motionlog.session"]["source"] = "augment"
            write_session(session, out / f"{stem}.mcap")
            row["session"] = f"{stem}.mcap"
        rows.append(row)
    manifest = out / "augment.json"
    old = json.loads(manifest.read_text()) if manifest.is_file() else []
    keep = [r for r in old if not str(r.get("bvh", "")).startswith(f"{prefix}_")]
    manifest.write_text(json.dumps(keep + rows, indent=1))
    return rows
