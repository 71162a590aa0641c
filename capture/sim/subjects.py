"""Simulated subjects that differ: body dimensions, gait style, sensor placement.

Subject 1 is the simulator's original subject (1.78 m, 75 kg, the nominal gait). Every other
``K`` draws, from its own seed (never the session's), a height of 1.50-1.95 m, segment
lengths and foot size from anthropometric proportions of that height (Winter 2009, table
4.1: thigh 0.245 H, shank 0.246 H, foot 0.152 H) with a few percent individual spread, a
mass from a body-mass index, and a gait style: how fast and with what cadence the subject
walks at each pace (Grieve & Gear 1966: stride length scales with leg length), how high the
swing foot lifts (swing knee flexion), how flexed the stance knee stays, a left/right
step-timing asymmetry and a stride-to-stride variability of a few percent. The session's
seed then places the sensors: every marker a few millimetres off its nominal spot.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from .skeleton import BODY, HEEL_MARKER, PELVIS_MARKERS, TOE_MARKER, Body

DEFAULT_SUBJECT = 1
NOMINAL_HEIGHT = 1.78
_SUBJECT_SALT = 0x5B1EC7  # subject seeds never collide with session seeds


@dataclass(frozen=True)
class GaitStyle:
    """How a subject walks, as factors on the nominal gait (1 = nominal)."""

    speed: float = 1.0  # walking speed at each pace
    cadence: float = 1.0  # strides per second at each pace
    lift: float = 1.0  # swing foot lift (swing knee and hip flexion)
    stance_knee: float = 1.0  # stance knee flexion margin
    asymmetry: float = 0.0  # left steps start this share of a stride late (+) or early (-)
    variability: float = 0.0  # stride-to-stride std of the stride period (share)


@dataclass(frozen=True)
class Subject:
    index: int
    height_m: float
    body: Body
    style: GaitStyle = field(default_factory=GaitStyle)

    @property
    def name(self) -> str:
        return f"sim-subject-{self.index:02d}"

    @property
    def scale(self) -> float:
        return self.height_m / NOMINAL_HEIGHT

    def to_json(self) -> dict:
        return {
            "index": self.index,
            "name": self.name,
            "height_m": self.height_m,
            "body": asdict(self.body),
            "gait_style": asdict(self.style),
        }


def subject(k: int = DEFAULT_SUBJECT) -> Subject:
    """Subject ``k`` (an integer >= 1); deterministic per ``k``."""
    if int(k) != k or k < 1:
        raise ValueError(f"subject must be an integer >= 1, got {k!r}")
    if k == DEFAULT_SUBJECT:
        return Subject(k, NOMINAL_HEIGHT, BODY)
    rng = np.random.default_rng(np.random.SeedSequence([_SUBJECT_SALT, int(k)]))
    h = float(rng.uniform(1.50, 1.95))
    s = h / NOMINAL_HEIGHT

    def spread(sd: float) -> float:
        return float(1.0 + np.clip(rng.normal(0.0, sd), -2.5 * sd, 2.5 * sd))

    bmi = float(np.clip(rng.normal(23.5, 2.5), 18.5, 31.0))
    leg = spread(0.025)
    foot = spread(0.03)
    body = replace(
        BODY,
        mass_kg=bmi * h * h,
        thigh=BODY.thigh * s * leg * spread(0.015),
        shank=BODY.shank * s * leg * spread(0.015),
        ankle_height=BODY.ankle_height * s * foot,
        heel_back=BODY.heel_back * s * foot,
        toe_front=BODY.toe_front * s * foot,
        foot_length=BODY.foot_length * s * foot,
        hip_half_width=BODY.hip_half_width * s * spread(0.05),
        foot_half_width=BODY.foot_half_width * s * spread(0.08),
        trunk=BODY.trunk * s * spread(0.03),
        head=BODY.head * s,
        shoulder_half_width=BODY.shoulder_half_width * s * spread(0.04),
        upper_arm=BODY.upper_arm * s,
        forearm=BODY.forearm * s,
    )
    style = GaitStyle(
        speed=float(np.sqrt(s) * spread(0.06)),  # Froude-like: longer legs walk faster
        cadence=float(spread(0.05) / np.sqrt(s)),
        lift=float(np.clip(rng.normal(1.0, 0.2), 0.6, 1.5)),
        stance_knee=float(np.clip(rng.normal(1.0, 0.3), 0.4, 1.8)),
        asymmetry=float(np.clip(rng.normal(0.0, 0.012), -0.03, 0.03)),
        variability=float(rng.uniform(0.01, 0.035)),
    )
    return Subject(int(k), h, body, style)


def nominal_markers(subj: Subject) -> dict[str, tuple[float, float, float]]:
    """Where the protocol puts the pelvis and foot markers for this body (segment frames)."""
    b = subj.body
    wp = b.hip_half_width / BODY.hip_half_width
    sp = subj.scale
    out = {n: (x * sp, y * wp, z * sp) for n, (x, y, z) in PELVIS_MARKERS.items()}
    fs = b.foot_length / BODY.foot_length
    out["HEE"] = tuple(v * fs for v in HEEL_MARKER)
    out["TOE"] = tuple(v * fs for v in TOE_MARKER)
    return out


def placed_markers(
    subj: Subject, rng: np.random.Generator, sd_m: float = 0.003, pelvis_sd_m: float = 0.001
) -> dict:
    """This session's marker spots: the nominal ones, each a few mm off (std ``sd_m``; the
    pelvis markers, on palpated bony landmarks, ``pelvis_sd_m``)."""
    nominal = nominal_markers(subj)
    pelvis = [n for n in nominal if n[1:] in ("ASI", "PSI")]
    spots = {n: nominal[n] for n in pelvis}
    spots |= {s + n: nominal[n] for s in "LR" for n in ("HEE", "TOE")}
    out = {}
    for n, p in spots.items():
        sd = pelvis_sd_m if n in pelvis else sd_m
        out[n] = tuple(float(v) for v in np.add(p, rng.normal(0.0, sd, 3)))
    return out
