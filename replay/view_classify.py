"""View route of ``classify.motion``: the class over time as a text track, the per-class
log-likelihoods (and the margin) as plots, in the Other tab."""

from __future__ import annotations

import numpy as np
import rerun as rr

from motionlog.schemas import catalogue as cat

from .view_convert import TAB_OTHER, Converter, Route, _names, _scalars, entity_of


class MotionClassConverter(Converter):
    """``motionlog_msgs/MotionClass``: label as text rows, likelihoods and margin as plots."""

    def add(self, batch) -> None:
        ctx, e = self.ctx, self.topic
        labels = [str(x) for x in batch["label"]]
        margin = np.asarray(batch["margin"], np.float64)
        rows = [f"{lab} (margin {m:.2f} nats/frame)" for lab, m in zip(labels, margin, strict=True)]
        ctx.send(
            entity_of(e, "label"),
            batch,
            rr.TextLog.columns(text=rows),
            kind="text",
            panel=f"{e} class",
            tab=TAB_OTHER,
        )
        ll = batch.columns.get("log_likelihood")
        if ll is not None and ll.dtype != object and ll.ndim == 2:
            names = _names(batch, "classes", ll.shape[1])
            _scalars(
                ctx,
                batch,
                entity_of(e, "log_likelihood"),
                ll,
                names,
                f"{e} log-likelihood (nats/frame)",
                TAB_OTHER,
            )
        _scalars(
            ctx,
            batch,
            entity_of(e, "margin"),
            margin,
            ["margin"],
            f"{e} margin (nats/frame)",
            TAB_OTHER,
        )


ROUTES = [Route(MotionClassConverter, type=cat.MOTION_CLASS)]
