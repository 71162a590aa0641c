"""One Gaussian HMM per motion class; an observation is the class most likely to emit it.

Seed 002 encodes each motion pattern as a hidden Markov model trained by Baum-Welch on its
examples and classifies a new sequence as the pattern whose HMM gives it the highest
likelihood, computed with the forward algorithm. :class:`MotionClassifier` does that over
feature sequences from :mod:`motionlog.processors.motion_features`: the features are
standardised on the training frames (optionally centred per clip first), projected on
Fisher discriminant directions of frames labelled by class and time slice of their clip
(or on a PCA basis), and each class gets a left-right, cyclic or ergodic HMM (hmmlearn's
``GaussianHMM``) whose states start from equal time slices of its examples. After
Baum-Welch, every state of every class shares one pooled diagonal covariance: a sequence of
a style unlike all training data then goes to the class whose state means it follows most
closely, not to the class with the broadest states (the step that mattered most on the
Bandai-Namco clips, docs/classify.md).

References
----------
W. Takano, Y. Murakami, Y. Nakamura, "Representation and classification of whole-body
motion integrated with finger motion", Robotics and Autonomous Systems 124, 2020.
L. R. Rabiner, "A tutorial on hidden Markov models and selected applications in speech
recognition", Proc. IEEE 77(2), 1989 (forward algorithm, Baum-Welch, left-right models).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

from motionlog.schemas.errors import MotionlogError

TOPOLOGIES = ("left-right", "cyclic", "ergodic")
COVARIANCES = ("diag", "full", "spherical", "tied")


class MotionClassifier:
    """A Gaussian HMM per class over standardised, projected feature frames.

    Parameters
    ----------
    n_states
        Hidden states per class HMM.
    covariance_type
        ``"diag"``, ``"full"``, ``"spherical"`` or ``"tied"`` (hmmlearn).
    topology
        ``"left-right"`` (each state goes to itself or the next), ``"cyclic"`` (left-right,
        the last state may return to the first) or ``"ergodic"`` (all transitions).
    n_components
        Projected dimensions after standardising (None: all).
    projection
        ``"lda"`` (Fisher directions of class x time-slice sub-classes), ``"pca"`` or
        ``"none"``.
    lda_slices
        Time slices per clip that make the LDA sub-classes.
    clip_centre
        Subtract each sequence's own feature mean before standardising.
    end_state
        A whole left-right sequence must end in the last state (scoring).
    shared_covariance
        One pooled diagonal covariance for all states of all classes (``diag`` only).
    n_iter
        Baum-Welch iterations.
    random_state
        Seed of the HMMs' initialisation.

    Attributes
    ----------
    classes_ : list of str
    models_ : list of hmmlearn.hmm.GaussianHMM, one per class
    mean_, scale_ : feature standardisation
    components_ : (n_components, D) projection or None
    """

    def __init__(
        self,
        n_states: int = 8,
        covariance_type: str = "diag",
        topology: str = "left-right",
        n_components: int | None = 24,
        projection: str = "lda",
        lda_slices: int = 3,
        clip_centre: bool = False,
        end_state: bool = True,
        shared_covariance: bool = True,
        n_iter: int = 10,
        random_state: int = 0,
    ) -> None:
        self.n_states = n_states
        self.covariance_type = covariance_type
        self.topology = topology
        self.n_components = n_components
        self.projection = projection
        self.lda_slices = lda_slices
        self.clip_centre = clip_centre
        self.end_state = end_state
        self.shared_covariance = shared_covariance
        self.n_iter = n_iter
        self.random_state = random_state

    def check(self) -> None:
        if self.n_states < 1:
            raise MotionlogError(f"classifier: n_states must be >= 1, got {self.n_states}")
        if self.covariance_type not in COVARIANCES:
            raise MotionlogError(
                f"classifier: covariance_type must be one of {', '.join(COVARIANCES)}, "
                f"got {self.covariance_type!r}"
            )
        if self.topology not in TOPOLOGIES:
            raise MotionlogError(
                f"classifier: topology must be one of {', '.join(TOPOLOGIES)}, "
                f"got {self.topology!r}"
            )

    # -- features -------------------------------------------------------------------------
    def _centre(self, x: np.ndarray) -> np.ndarray:
        return x - x.mean(axis=0) if self.clip_centre else x

    def transform(self, x: np.ndarray) -> np.ndarray:
        """Standardised, projected frames of one sequence (frames, d)."""
        z = (self._centre(np.asarray(x, float)) - self.mean_) / self.scale_
        return z @ self.components_.T if self.components_ is not None else z

    # -- training -------------------------------------------------------------------------
    def fit(self, sequences: Sequence[np.ndarray], labels: Sequence[str]) -> MotionClassifier:
        """Train one HMM per class by Baum-Welch on that class's sequences."""
        from hmmlearn.hmm import GaussianHMM

        self.check()
        if len(sequences) != len(labels):
            raise MotionlogError(f"classifier: {len(sequences)} sequences, {len(labels)} labels")
        if not sequences:
            raise MotionlogError("classifier: no training sequences")
        dims = {np.shape(s)[1] for s in sequences}
        if len(dims) != 1:
            raise MotionlogError(f"classifier: sequences differ in feature size {sorted(dims)}")
        self.classes_ = sorted(set(labels))
        frames = np.concatenate([self._centre(np.asarray(s, float)) for s in sequences])
        self.mean_ = frames.mean(axis=0)
        self.scale_ = frames.std(axis=0)
        self.scale_[self.scale_ < 1e-6] = 1.0
        z = (frames - self.mean_) / self.scale_
        self.components_ = None
        labels = list(labels)
        if self.projection == "pca" and self.n_components and self.n_components < z.shape[1]:
            _, _, vt = np.linalg.svd(z[:: max(1, len(z) // 20000)], full_matrices=False)
            self.components_ = vt[: self.n_components]
        elif self.projection == "lda":
            self.components_ = lda_directions(
                z, [len(x) for x in sequences], labels, self.lda_slices, self.n_components
            )
        self.models_ = []
        self._stack = None
        for c in self.classes_:
            xs = [self.transform(s) for s, lab in zip(sequences, labels, strict=True) if lab == c]
            xs = [x for x in xs if len(x) >= 2]
            if not xs:
                raise MotionlogError(f"classifier: class {c!r} has no sequence of >= 2 frames")
            self.models_.append(self._fit_one(GaussianHMM, xs))
        if self.shared_covariance and self.covariance_type == "diag":
            # one pooled within-state covariance for every state of every class: a test
            # clip unlike all training clips (a new style) is then judged by its distance
            # to each class's state means, not won by the class with the broadest states
            pooled = np.mean(
                [m.covars_.diagonal(axis1=1, axis2=2) for m in self.models_], axis=(0, 1)
            )
            for m in self.models_:
                m.covars_ = np.broadcast_to(pooled, (m.n_components, len(pooled))).copy()
        return self

    def _fit_one(self, hmm_cls, xs: list[np.ndarray]):
        k = self.n_states
        n_frames = sum(len(x) for x in xs)
        k = max(1, min(k, n_frames // 4))
        model = hmm_cls(
            n_components=k,
            covariance_type=self.covariance_type,
            n_iter=self.n_iter,
            tol=1e-2,
            random_state=self.random_state,
            init_params="",
            params="stmc",
            min_covar=1e-3,
        )
        # states start on equal time slices of every example (what left-right order means)
        slices = [np.minimum((np.arange(len(x)) * k) // len(x), k - 1) for x in xs]
        cat, lab = np.concatenate(xs), np.concatenate(slices)
        d = cat.shape[1]
        means = np.stack(
            [cat[lab == s].mean(0) if np.any(lab == s) else cat.mean(0) for s in range(k)]
        )
        var = np.stack(
            [
                cat[lab == s].var(0) + 1e-2 if np.sum(lab == s) > 1 else cat.var(0) + 1e-2
                for s in range(k)
            ]
        )
        model.means_ = means
        if self.covariance_type == "diag":
            model.covars_ = var
        elif self.covariance_type == "spherical":
            model.covars_ = var.mean(1)
        elif self.covariance_type == "full":
            model.covars_ = np.stack([np.diag(v) for v in var])
        else:  # tied
            model.covars_ = np.cov(cat.T) + 1e-2 * np.eye(d)
        if self.topology in ("left-right", "cyclic"):
            start = np.zeros(k)
            start[0] = 1.0
            trans = np.zeros((k, k))
            for s in range(k):
                trans[s, s] = 0.8
                nxt = s + 1 if self.topology == "cyclic" else min(s + 1, k - 1)
                trans[s, nxt % k] += 0.2
            if k == 1:
                trans[:] = 1.0
        else:
            start = np.full(k, 1.0 / k)
            trans = np.full((k, k), 0.2 / max(k - 1, 1)) + np.eye(k) * (0.8 - 0.2 / max(k - 1, 1))
            if k == 1:
                trans[:] = 1.0
        model.startprob_ = start
        model.transmat_ = trans / trans.sum(1, keepdims=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model.fit(np.concatenate(xs), [len(x) for x in xs])
        return model

    # -- inference ------------------------------------------------------------------------
    def log_likelihoods(
        self, x: np.ndarray, transformed: bool = False, anywhere: bool = False
    ) -> np.ndarray:
        """log p(x | class HMM) for every class (forward algorithm), nats, (n_classes,).

        ``anywhere``: the sequence may start and end in any state (a window cut out of a
        longer motion) instead of the model's start and, for left-right, its last state."""
        if not hasattr(self, "models_"):
            raise MotionlogError("classifier: not trained")
        z = np.asarray(x, float) if transformed else self.transform(x)
        return self._forward(z, anywhere)

    def _stacked(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Start, transition and last-state arrays of every class, padded to the largest
        state count (a padded state is unreachable): (C, K), (C, K, K), (C,)."""
        if getattr(self, "_stack", None) is None:
            k = max(m.n_components for m in self.models_)
            start = np.zeros((len(self.models_), k))
            trans = np.zeros((len(self.models_), k, k))
            for c, m in enumerate(self.models_):
                n = m.n_components
                start[c, :n], trans[c, :n, :n] = m.startprob_, m.transmat_
            last = np.array([m.n_components - 1 for m in self.models_])
            self._stack = (start, trans, last)
        return self._stack

    def _forward(self, z: np.ndarray, anywhere: bool = False) -> np.ndarray:
        """Forward algorithm in log space, every class at once; a whole clip must end in a
        left-right model's last state (a clip that only begins a motion is not that
        motion)."""
        start, trans, last = self._stacked()
        n_cls, k = start.shape
        logb = np.full((n_cls, len(z), k), -np.inf)
        for c, m in enumerate(self.models_):
            logb[c, :, : m.n_components] = m._compute_log_likelihood(z)
        if anywhere:
            start = (trans.sum(2) > 0) / np.maximum((trans.sum(2) > 0).sum(1, keepdims=True), 1)
        with np.errstate(divide="ignore"):
            alpha = np.log(start) + logb[:, 0]
        rows = np.arange(n_cls)
        for t in range(1, len(z)):
            top = alpha.max(1, keepdims=True)
            step = np.einsum("ck,ckj->cj", np.exp(alpha - top), trans)
            alpha = np.log(step + 1e-300) + top + logb[:, t]
        if self.topology == "left-right" and self.end_state and not anywhere:
            return alpha[rows, last]
        top = alpha.max(1, keepdims=True)
        return (top + np.log(np.exp(alpha - top).sum(1, keepdims=True)))[:, 0]

    def predict(self, sequences: Sequence[np.ndarray]) -> list[str]:
        """The most likely class of each sequence."""
        return [self.classes_[int(np.argmax(self.log_likelihoods(s)))] for s in sequences]

    def classify_window(self, x: np.ndarray) -> tuple[str, np.ndarray]:
        """Class of a window cut out of longer motion, and per class its log-likelihood in
        nats per frame (it may start and end in any state)."""
        ll = self.log_likelihoods(x, anywhere=True) / len(x)
        return self.classes_[int(np.argmax(ll))], ll


def lda_directions(
    z: np.ndarray, lengths: Sequence[int], labels: Sequence[str], slices: int, n_components
) -> np.ndarray | None:
    """Fisher discriminant directions (d, D) of standardised frames ``z`` labelled by class
    and time slice of their clip (``lengths`` frames each, in order): within-class scatter
    (style, subject, trial) is what they suppress. Generalised eigenproblem
    S_b v = l S_w v, S_w shrunk 10 % towards its diagonal."""
    from scipy.linalg import eigh

    k = max(1, slices)
    sub = []
    for n, lab in zip(lengths, labels, strict=True):
        sub.append(np.char.add(f"{lab}#", np.minimum((np.arange(n) * k) // n, k - 1).astype(str)))
    sub = np.concatenate(sub)
    names, inv = np.unique(sub, return_inverse=True)
    dims = min(len(names) - 1, z.shape[1], n_components or z.shape[1])
    if dims < 1:
        return None
    counts = np.bincount(inv, minlength=len(names)).astype(float)
    means = np.zeros((len(names), z.shape[1]))
    np.add.at(means, inv, z)
    means /= counts[:, None]
    resid = z - means[inv]
    s_w = resid.T @ resid / len(z)
    s_w = 0.9 * s_w + 0.1 * np.diag(np.diag(s_w)) + 1e-6 * np.eye(len(s_w))
    centred = means - z.mean(0)
    s_b = (centred * counts[:, None]).T @ centred / len(z)
    _, vecs = eigh(s_b, s_w)
    return vecs[:, ::-1][:, :dims].T


MODEL_FORMAT = "motionlog.classify/1"


def load_model(path) -> dict:
    """A model file written by ``motionlog train classify``; one clear line if it is not."""
    import pickle
    from pathlib import Path

    path = Path(path)
    try:
        with open(path, "rb") as f:
            model = pickle.load(f)
    except OSError as exc:
        raise MotionlogError(f"{path}: cannot read model ({exc.strerror})") from None
    except Exception:  # noqa: BLE001 - unpickling raises many kinds
        raise MotionlogError(f"{path}: not a motionlog classify model") from None
    if not isinstance(model, dict) or model.get("format") != MODEL_FORMAT:
        raise MotionlogError(f"{path}: not a motionlog classify model ({MODEL_FORMAT})")
    return model
