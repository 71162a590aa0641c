"""The ``motionlog`` command line (placeholder, being written)."""


def main() -> None:
    raise SystemExit("motionlog: CLI not written yet")
