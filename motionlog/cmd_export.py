"""``motionlog export``: every channel of a log as one CSV or Parquet table, for pandas/MATLAB.

Each table has both time bases (``log_time_ns``: host or shared time; ``publish_time_ns``:
the device clock) and one column per number: vectors as ``field.x/.y/.z``, quaternions
``.x/.y/.z/.w``, named arrays by name (``position.LeftArm.Zrotation``,
``positions.LASI.x``, ``pressures.heel_l``), other arrays by index. Strings that are the same
in every message (names, frame ids) go to ``channels.json`` instead of every row; image
payloads are written as files next to the table, the column holding the file name.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

NAMES_FOR = {"values": "names", "position": "name", "velocity": "name", "effort": "name",
             "pressures": "cell_names", "positions": "names", "visible": "names"}  # fmt: skip
IMAGE_EXT = {"jpeg": "jpg", "jpg": "jpg", "png": "png"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export every channel as CSV or Parquet tables")
    p.add_argument("log", help="session log (.mcap)")
    p.add_argument("--format", choices=["csv", "parquet"], default="csv")
    p.add_argument("-o", "--output", required=True, help="directory for the tables")
    p.add_argument("--topics", help="comma-separated topics (default: all)")
    p.set_defaults(func=run)


def _field_kind(typename: str, key: str) -> str:
    """``vec3``, ``quat`` or ``plain`` for a flattened column name of ``typename``."""
    from rosbags.typesys.base import Nodetype

    from motionlog.schemas.columns import QUAT, VEC3
    from motionlog.schemas.types import typestore

    fields = typestore().fielddefs
    current = typename
    for part in key.split("."):
        defs = dict(fields[current][1]) if current in fields else {}
        if part not in defs:
            return "plain"
        kind, spec = defs[part]
        if kind != Nodetype.NAME:
            return "plain"
        if spec in VEC3:
            return "vec3"
        if spec == QUAT:
            return "quat"
        current = spec
    return "plain"


def _constant(col: np.ndarray) -> Any | None:
    """The value shared by every row of an object column, or None."""
    first = col[0]
    as_list = list(first) if isinstance(first, (list, np.ndarray)) else first
    for v in col[1:]:
        if (list(v) if isinstance(v, (list, np.ndarray)) else v) != as_list:
            return None
    return as_list


def flatten_channel(
    ch: Any, image_dir: Path | None = None
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A decoded channel as flat columns, plus its per-channel constants."""
    n = len(ch)
    table: dict[str, np.ndarray] = {
        "log_time_ns": ch.log_time,
        "publish_time_ns": ch.publish_time,
    }
    static: dict[str, Any] = {}
    cols = ch.columns
    if "stamp" in cols:
        table["stamp_ns"] = cols["stamp"]
    for key, col in cols.items():
        if col.dtype == object:
            const = _constant(col) if n else None
            if const is not None and not isinstance(const, bytes):
                static[key] = const
            elif n and isinstance(col[0], bytes):
                table[key] = _write_images(col, cols.get("format"), image_dir, key)
            elif n and isinstance(col[0], (list, np.ndarray)):
                table[key] = np.array([json.dumps(np.asarray(v).tolist()) for v in col])
            else:
                table[key] = col.astype(str)
    for key, col in cols.items():
        if col.dtype == object:
            continue
        if key == "stamp":
            continue
        names = static.get(NAMES_FOR.get(key, ""))
        if col.ndim == 1:
            table[key] = col
        elif col.ndim == 3:  # markers (N, M, 3)
            labels = names if names and len(names) == col.shape[1] else range(col.shape[1])
            for m, label in enumerate(labels):
                for a, axis in enumerate("xyz"):
                    table[f"{key}.{label}.{axis}"] = col[:, m, a]
        else:
            kind = _field_kind(ch.type, key)
            if kind == "vec3":
                labels = list("xyz")
            elif kind == "quat":
                labels = list("xyzw")
            elif names and len(names) == col.shape[1]:
                labels = list(names)
            else:
                labels = [str(k) for k in range(col.shape[1])]
            for k, label in enumerate(labels):
                table[f"{key}.{label}"] = col[:, k]
    return table, static


def _write_images(col: np.ndarray, formats: Any, image_dir: Path | None, key: str) -> np.ndarray:
    if image_dir is None:
        return np.array([len(b) for b in col])
    image_dir.mkdir(parents=True, exist_ok=True)
    names = []
    for i, data in enumerate(col):
        fmt = str(formats[i]) if formats is not None else ""
        ext = IMAGE_EXT.get(fmt.split(";")[0].strip().lower(), "bin")
        name = f"{key}_{i:06d}.{ext}"
        (image_dir / name).write_bytes(bytes(data))
        names.append(f"{image_dir.name}/{name}")
    return np.array(names)


def table_name(topic: str) -> str:
    """``/mocap/markers`` -> ``mocap.markers``."""
    return topic.strip("/").replace("/", ".") or "root"


def write_table(table: dict[str, np.ndarray], path: Path, fmt: str) -> None:
    """One table as CSV or Parquet, written under a temporary name and renamed."""
    import pyarrow as pa

    arrays = {k: pa.array(v) for k, v in table.items()}
    tab = pa.table(arrays)
    tmp = path.with_name(path.name + ".partial")
    try:
        if fmt == "parquet":
            import pyarrow.parquet as pq

            pq.write_table(tab, tmp)
        else:
            import pyarrow.csv as pacsv

            pacsv.write_csv(tab, tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def export(log: str | Path, fmt: str, outdir: str | Path, topics: list[str] | None = None):
    """Write every (or the given) channel of ``log``; returns ``{topic: (file, rows)}``."""
    from motionlog.schemas.errors import MotionlogError
    from motionlog.schemas.outputs import guard_outputs

    outdir = Path(outdir)
    guard_outputs("export", [log], [], folders=[outdir])
    created = not outdir.exists()
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MotionlogError(f"{outdir}: cannot create ({exc.strerror})") from None
    written: list[Path] = []  # removed again if the export fails: no half-written folder
    try:
        return _export(log, fmt, outdir, topics, written)
    except BaseException as exc:
        import shutil

        for path in reversed(written):
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
        if created:
            shutil.rmtree(outdir, ignore_errors=True)
        if isinstance(exc, OSError):
            why = exc.strerror or str(exc)
            raise MotionlogError(f"{outdir}: cannot write ({why}); nothing exported") from None
        raise


def _export(log, fmt: str, outdir: Path, topics, written: list[Path]):
    from motionlog.schemas.log import LogReader
    from motionlog.schemas.outputs import guard_outputs

    done: dict[str, tuple[str, int]] = {}
    index: dict[str, Any] = {}
    with LogReader(log) as reader:
        wanted = topics or reader.topics
        tables = [outdir / f"{table_name(t)}.{fmt}" for t in wanted]
        guard_outputs("export", [log], [*tables, outdir / "channels.json"])
        for topic in wanted:
            info = reader.info(topic)
            name = table_name(topic)
            ch = reader.channel(topic)
            images = outdir / f"{name}.files"
            if not images.exists():
                written.append(images)
            table, static = flatten_channel(ch, images)
            path = outdir / f"{name}.{fmt}"
            written.append(path)
            write_table(table, path, fmt)
            done[topic] = (str(path), len(ch))
            index[topic] = {
                "file": path.name,
                "type": info.type,
                "rows": len(ch),
                "columns": list(table),
                "static": static,
                "metadata": info.metadata,
            }
        meta = reader.metadata()
        skipped = dict(reader.undecodable)
    doc = {"source": str(log), "time_unit": "ns", "channels": index, "metadata": meta}
    doc["undecodable"] = skipped  # messages left out: their payload did not decode
    for topic, n in sorted(skipped.items()):
        print(f"motionlog: warning: {topic}: {n} undecodable messages skipped", file=sys.stderr)
    written.append(outdir / "channels.json")
    (outdir / "channels.json").write_text(json.dumps(doc, indent=1, default=str))
    return done


def run(args: argparse.Namespace) -> int:
    topics = [t.strip() for t in args.topics.split(",")] if args.topics else None
    done = export(args.log, args.format, args.output, topics)
    rows = sum(r for _f, r in done.values())
    print(f"{args.output}: {len(done)} tables, {rows} rows ({args.format})", file=sys.stderr)
    return 0
