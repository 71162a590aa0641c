"""The one exception type a user sees: one line, naming the file, channel or field."""


class MotionlogError(Exception):
    """A user-facing error. The CLI prints ``motionlog: <message>`` and exits non-zero."""
