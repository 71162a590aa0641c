"""The default Rerun layout of a session, built from the entities the converters wrote.

Left: the body in 3D (markers, segments, pelvis, later the robot), the video, the insole
heat maps. Right: one tab per kind of plot (IMU, insoles, joints, gait, other) and the
event log. Stamp events appear as markers on every plot.
"""

from __future__ import annotations

from collections.abc import Iterable

import rerun.blueprint as rrb

from .view_convert import TABS, Shown

LEGEND_MAX_SERIES = 8  # more series than this: no legend (it would cover the plot)


def _legend(series: int) -> rrb.PlotLegend:
    return rrb.PlotLegend(corner=rrb.Corner2D.RightTop, visible=series <= LEGEND_MAX_SERIES)


def default_blueprint(shown: Iterable[Shown]) -> rrb.Blueprint:
    """Views grouped by panel; tabs in :data:`TABS` order; nothing shown is left unplaced."""
    shown = list(shown)
    # markers of one tab (gait events on the insole or IMU plots) go to that tab's plots;
    # the others (foot stamps) to every plot
    markers = [s.entity for s in shown if s.kind == "markers" and s.tab not in TABS[:-1]]
    tab_markers: dict[str, list[str]] = {}
    for s in shown:
        if s.kind == "markers" and s.tab in TABS[:-1]:
            tab_markers.setdefault(s.tab, []).append(s.entity)
    panels: dict[tuple[str, str], list[Shown]] = {}
    for s in shown:
        if s.panel is not None:
            panels.setdefault((s.tab, s.panel), []).append(s)

    left: list[rrb.View] = []
    space = [s.entity for s in shown if s.tab == "3D"]
    if space:
        left.append(rrb.Spatial3DView(name="body (3D)", origin="/", contents=space))
    for (tab, panel), items in panels.items():
        if tab == "video":
            left.append(rrb.Spatial2DView(name=panel, origin=items[0].entity))
    insole_map = panels.get(("Insoles", "insole map"))
    if insole_map:
        left.append(
            rrb.Spatial2DView(
                name="insole pressure (kPa)", origin="/", contents=[s.entity for s in insole_map]
            )
        )

    tabs: list[rrb.Container | rrb.View] = []
    for tab in TABS:
        views = [
            rrb.TimeSeriesView(
                name=panel,
                contents=[s.entity for s in items] + markers + tab_markers.get(tab, []),
                plot_legend=_legend(sum(s.series for s in items)),
            )
            for (t, panel), items in panels.items()
            if t == tab and all(s.kind == "scalars" for s in items)
        ]
        if views:
            tabs.append(rrb.Grid(*views, name=tab) if len(views) > 1 else views[0])
    texts = [s.entity for s in shown if s.kind == "text"]
    if texts:
        tabs.append(rrb.TextLogView(name="events", contents=texts))

    right: rrb.Container | rrb.View | None = (
        rrb.Tabs(*tabs) if len(tabs) > 1 else (tabs[0] if tabs else None)
    )
    columns: list[rrb.Container | rrb.View] = []
    if left:
        columns.append(rrb.Vertical(*left) if len(left) > 1 else left[0])
    if right is not None:
        columns.append(right)
    if not columns:
        return rrb.Blueprint(rrb.TextDocumentView(origin="/motionlog"))
    root = rrb.Horizontal(*columns) if len(columns) > 1 else columns[0]
    return rrb.Blueprint(
        root, rrb.TimePanel(state="expanded", timeline="log_time"), collapse_panels=False
    )
