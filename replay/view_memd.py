"""Viewer routes for decompose.memd: IMFs per DOF as plots, the Hilbert spectrum as an image.

``Decomposition`` channels: one plot per DOF with its IMFs (IMF 1 = highest frequency)
and the residue, in the Joints tab. ``HilbertSpectrum`` channels: every second of log time
an image of the trailing ``SPAN_S`` seconds (time left to right, frequency bottom to top,
amplitude as a viridis colour, log10 when the channel is), so scrubbing the timeline shows
the spectrum over time; plus the amplitude-weighted mean frequency as a plot.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from motionlog.schemas import catalogue as cat
from motionlog.schemas.log import Channel

from .view_convert import TAB_JOINTS, Converter, Route, _names, _scalars, entity_of

SPAN_S = 10.0  # seconds of spectrum per image
STEP_S = 1.0  # one image per second of log time


class DecompositionConverter(Converter):
    """IMFs + residue of every DOF, one plot each."""

    def add(self, batch: Channel) -> None:
        imf = batch.columns.get("imf")
        res = batch.columns.get("residue")
        m_col = batch.columns.get("imfs")
        if imf is None or res is None or m_col is None or imf.dtype == object or res.ndim != 2:
            from .view_convert import GenericConverter

            GenericConverter(self.ctx, self.topic, self.typename).add(batch)
            return
        n = res.shape[1]
        m = int(m_col[0])
        names = _names(batch, "name", n)
        cube = imf.reshape(len(batch), m, n)
        t = self.ctx.times(batch)
        series = [f"IMF {k + 1}" for k in range(m)] + ["residue"]
        for j, dof in enumerate(names):
            values = np.concatenate([cube[:, :, j], res[:, j : j + 1]], axis=1)
            panel = f"{self.topic} {dof} (rad)"
            _scalars(self.ctx, batch, entity_of(self.topic, dof), values, series, panel,
                     TAB_JOINTS, t)  # fmt: skip


def _viridis(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    scaled = np.clip((values - lo) / (hi - lo if hi > lo else 1.0), 0.0, 1.0)
    return (cmap(scaled)[..., :3] * 255).astype(np.uint8)


class SpectrumConverter(Converter):
    """Hilbert spectrum columns -> a scrolling time x frequency image."""

    def __init__(self, ctx, topic: str, typename: str) -> None:
        super().__init__(ctx, topic, typename)
        self.cols: list[np.ndarray] = []
        self.times: list[int] = []
        self.next_image: int | None = None

    def add(self, batch: Channel) -> None:
        amp = batch.columns.get("amplitude")
        bins = batch.columns.get("bin_hz")
        if amp is None or bins is None or amp.dtype == object or amp.ndim != 2:
            from .view_convert import GenericConverter

            GenericConverter(self.ctx, self.topic, self.typename).add(batch)
            return
        log = bool(batch.columns["log"][0]) if "log" in batch.columns else False
        centres = bins[0]
        # mean frequency weighted by (linear) amplitude, as a plot beside the image
        lin = 10.0**amp if log else amp
        w = np.where(lin > 1e-5, lin, 0.0)
        mean_f = (w * centres).sum(1) / np.maximum(w.sum(1), 1e-12)
        panel = f"{self.topic} mean frequency (Hz)"
        entity = entity_of(self.topic, "mean_frequency")
        _scalars(self.ctx, batch, entity, mean_f[:, None], ["mean frequency (Hz)"], panel,
                 TAB_JOINTS)  # fmt: skip
        rate = (len(batch) - 1) / max((batch.log_time[-1] - batch.log_time[0]) * 1e-9, 1e-9)
        rate = rate if len(batch) > 1 else 60.0
        span = int(SPAN_S * rate)
        step = int(STEP_S * 1e9)
        images, stamps = [], []
        for i in range(len(batch)):
            self.cols.append(amp[i])
            self.times.append(int(batch.log_time[i]))
            if self.next_image is None:
                self.next_image = self.times[-1]
            if self.times[-1] >= self.next_image:
                recent = np.array(self.cols[-span:])
                img = np.zeros((len(centres), span, 3), dtype=np.uint8)
                lo, hi = (-4.0, float(recent.max())) if log else (0.0, float(recent.max()))
                img[:, span - len(recent) :] = _viridis(recent.T[::-1], lo, hi)
                images.append(img)
                stamps.append(self.times[-1])
                self.next_image += step
        self.cols = self.cols[-span:]
        self.times = self.times[-span:]
        if not images:
            return
        entity = entity_of(self.topic, "image")
        shown = self.ctx.shown
        self.ctx.set_clock(stamps[0])
        st = np.array(stamps, dtype=np.int64)
        if self.ctx.log_timestamps:
            tcol = rr.TimeColumn("log_time", timestamp=st.astype("datetime64[ns]"))
        else:
            tcol = rr.TimeColumn("log_time", duration=st.astype("timedelta64[ns]"))
        fmt = rr.components.ImageFormat(width=span, height=len(centres),
                                        color_model="RGB", channel_datatype="U8")  # fmt: skip
        self.ctx.rec.send_columns(entity, indexes=[tcol], columns=rr.Image.columns(
            buffer=[img.tobytes() for img in images], format=[fmt] * len(images)))  # fmt: skip
        from .view_convert import Shown

        s = shown.setdefault(entity, Shown(self.topic, entity, "image",
                                           f"Hilbert spectrum {self.topic}", "video"))  # fmt: skip
        s.rows += len(images)


# entry point motionlog.view_routes: memd = "motionlog.replay.view_memd:ROUTES"
ROUTES = [
    Route(DecompositionConverter, type=cat.DECOMPOSITION),
    Route(SpectrumConverter, type=cat.HILBERT_SPECTRUM),
]
