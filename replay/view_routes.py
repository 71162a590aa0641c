"""View routes from entry points of group ``motionlog.view_routes``.

An entry point names a :class:`~motionlog.replay.view_convert.Route` or a list of them::

    [project.entry-points."motionlog.view_routes"]
    memd = "mylab.view:MEMD_ROUTES"

Routes of other packages come first (in entry-point name order), so a plug-in can draw a
channel family its own way; motionlog's built-in table (entry point ``builtin``) is last,
and the generic converter catches whatever matches nothing.
"""

from __future__ import annotations

from functools import cache
from importlib.metadata import entry_points

from motionlog.schemas.errors import MotionlogError

from .view_convert import ROUTES, Route

GROUP = "motionlog.view_routes"


@cache
def routes() -> list[Route]:
    """Every route, plug-ins first, then the built-in table."""
    out: list[Route] = []
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        if ep.value == "motionlog.replay.view_convert:ROUTES":
            continue  # the built-in table goes last
        try:
            obj = ep.load()
        except Exception as exc:  # a broken plug-in is named, never a traceback
            raise MotionlogError(f"view route {ep.name}: cannot load {ep.value} ({exc})") from None
        items = obj if isinstance(obj, (list, tuple)) else [obj]
        for r in items:
            if not isinstance(r, Route):
                raise MotionlogError(f"view route {ep.name}: {ep.value} is not a Route")
            out.append(r)
    return out + list(ROUTES)
