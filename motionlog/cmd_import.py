"""``motionlog import``: BVH, C3D, TRC, XDF, CSV and video files into one raw log."""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="import BVH, C3D, TRC, XDF, CSV or video files")
    p.add_argument("files", nargs="+", metavar="FILE", help="files to import (one device each)")
    p.add_argument("-o", "--output", required=True, help="raw log to write (.mcap)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output")
    p.add_argument("--device", help="device name (default: the file name; several: NAME_2, ...)")
    p.add_argument("--map", dest="mapping", help="TOML mapping for CSV files (docs/import.md)")
    p.add_argument(
        "--bvh-unit",
        default="auto",
        choices=["auto", "m", "cm", "mm", "in", "cmu"],
        help="BVH length unit (default: from the skeleton's rest height)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from motionlog.capture.importers import import_files
    from motionlog.capture.importers.common import write_session
    from motionlog.schemas.log import check_writable
    from motionlog.schemas.outputs import guard_outputs

    guard_outputs("import", [*args.files, args.mapping], [args.output], overwrite=args.overwrite)
    check_writable(args.output)

    session = import_files(args.files, args.device, args.mapping, args.bvh_unit)
    for doc in session.metadata.values():
        for warning in doc.get("warnings", []) if isinstance(doc, dict) else []:
            print(f"motionlog: warning: {warning}", file=sys.stderr)
    count = write_session(session, args.output)
    devices = ", ".join(d.name for d in session.devices)
    print(f"{args.output}: {count} messages from {len(args.files)} file(s); devices: {devices}",
          file=sys.stderr)  # fmt: skip
    return 0
