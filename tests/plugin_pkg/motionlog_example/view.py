"""How ``/example/...`` channels are drawn: as scalars on the Gait tab."""

from __future__ import annotations

from motionlog.replay.view_convert import TAB_GAIT, Route, ScalarsConverter


def _converter(ctx, topic, typename):
    conv = ScalarsConverter(ctx, topic, typename)
    conv.example_route = True  # marks that this route, not the built-in one, was used
    return conv


ROUTES = [Route(_converter, prefix="/example/")]
TAB = TAB_GAIT
