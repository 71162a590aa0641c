"""What ``gait.encoder`` and ``synth.decoder`` share: a gait model, its subject
calibration and the subject's body condition, loaded once per process and per stream."""

from __future__ import annotations

from motionlog.schemas.errors import MotionlogError

from ..runtime import Context, Processor
from .calibration import SubjectCalibration
from .modelfile import GaitModel
from .session import BODY_RECORD, body_vector

MAX_BATCH = 400  # windows per forward pass: at 100 Hz, 4 s, within max_delay


class LearnedGaitProcessor(Processor):
    """Base of the processors that run a :class:`GaitModel` of one ``kind``.

    Subclasses declare ``kind`` ("encoder" | "decoder") and the ``model``,
    ``calibration`` and ``batch`` parameters; ``setup`` loads the model (and the
    calibration, checked against it) once per process, ``reset`` takes the stream's
    body record.
    """

    kind: str
    max_delay = 5.0
    context = (BODY_RECORD,)  # the lab's body record, for a model conditioned on it

    def check(self) -> None:
        if not 1 <= self.params["batch"] <= MAX_BATCH:
            raise MotionlogError(
                f"processor {self.name}: batch must be 1..{MAX_BATCH} (within max_delay), "
                f"got {self.params['batch']}"
            )

    def setup(self, ctx: Context) -> None:
        import torch

        torch.set_num_threads(1)
        self.ctx = ctx  # the stream's body record arrives here before each reset()
        self.model = GaitModel.load(ctx.model_path, self.kind)
        self.window = int(self.model.config["window"])
        self.calibration = None
        if self.params["calibration"] is not None:
            self.calibration = SubjectCalibration.load(self.params["calibration"])
            self.calibration.check_model(self.kind, self.model, f"processor {self.name}")

    def reset(self) -> None:
        body = body_vector(self.ctx.attachments, f"processor {self.name}")
        self.condition = self.model.condition_of(body, f"processor {self.name}")
