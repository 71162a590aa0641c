"""``motionlog process NAME``: one processor as a standalone bus node; ``motionlog processors``."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    from motionlog.processors.node import add_node_args

    p = sub.add_parser(
        "process", help="run one processor as a bus node, or over a log (--in FILE -o FILE)"
    )
    add_node_args(p)
    p.set_defaults(func=process)
    q = sub.add_parser("processors", help="list the processor registry")
    q.add_argument("--json", action="store_true", help="machine-readable")
    q.set_defaults(func=list_processors)


def process(args: argparse.Namespace) -> int:
    from motionlog.processors.node import run_node
    from motionlog.schemas.outputs import guard_outputs

    if getattr(args, "in_file", None):  # never write over the log being processed
        guard_outputs("process", [args.in_file], [getattr(args, "output", None)])
    return run_node(args)


def describe(name: str) -> dict:
    from motionlog.processors.registry import lookup

    cls = lookup(name)
    proc = cls()
    inputs = proc.input_ports()
    return {
        "name": name,
        "version": cls.version,
        "description": cls.description,
        "inputs": [p.to_json() for p in inputs],
        "outputs": [p.to_json() for p in proc.output_ports(inputs)],
        "parameters": [p.to_json() for p in cls.parameters],
        "columnar": cls.columnar(),
        "max_delay": cls.max_delay,
        "context": list(cls.context),
        "model_file": cls.model_file,
    }


def list_processors(args: argparse.Namespace) -> int:
    import json

    from motionlog.processors.registry import names

    docs = [describe(n) for n in names()]
    if args.json:
        print(json.dumps(docs, indent=1))
        return 0
    for d in docs:
        print(f"{d['name']} (v{d['version']}): {d['description']}")
        for p in d["inputs"]:
            opt = " (optional)" if p["optional"] else ""
            print(f"  in   {p['topic']:<28} {p['type']}{opt}")
        for p in d["outputs"]:
            print(f"  out  {p['topic']:<28} {p['type']}")
        for p in d["parameters"]:
            print(f"  param {p['name']}: {p['type']} = {p['default']!r}  {p['help']}")
    return 0
