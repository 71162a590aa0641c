"""The demo's hand-task stage (issue 15): train classify.motion on simulated subjects, label
another subject's task session with it, and view the labels."""

from __future__ import annotations

from pathlib import Path

TRAIN_SUBJECTS = (101, 102, 103)


def window_accuracy(path: Path) -> tuple[float, int]:
    """Share of /classify/motion windows inside a task (>= 1.5 s in) labelled as /truth."""
    from motionlog.schemas.log import LogReader

    with LogReader(path) as log:
        cols = log.channel("/classify/motion")
        truth = log.metadata()["motionlog.truth"]["tasks"]
        t0 = log.start_time
    ok = n = 0
    for t, lab in zip((cols.log_time - t0) / 1e9, cols.columns["label"], strict=True):
        for seg in truth:
            if seg["start_s"] + 1.5 <= t <= seg["end_s"]:
                n += 1
                ok += lab == seg["task"]
    return (ok / n if n else 0.0), n


def demo_tasks(out: Path, duration: float, seed: int, stage) -> Path:
    from motionlog.capture.recorder import record_session
    from motionlog.capture.sim.tasks import simulate_tasks
    from motionlog.cli import parser
    from motionlog.processors.runtime import run_log
    from motionlog.replay.view import convert

    train_dir = out / "tasks_train"
    train_dir.mkdir(exist_ok=True)
    model = out / "tasks_model.pkl"
    stage(f"classify: train an HMM per hand task on subjects {TRAIN_SUBJECTS} -> {model}")
    paths = []
    for s in TRAIN_SUBJECTS:
        p = train_dir / f"subject_{s}.mcap"
        record_session(simulate_tasks(40.0, s), p, progress=False)
        paths.append(str(p))
    args = parser().parse_args(
        [
            "train",
            "classify",
            *paths,
            "--labels",
            "annotation:/annotations/task",
            "--group",
            "subject",
            "-o",
            str(model),
        ]
    )
    args.func(args)
    raw = out / "tasks.mcap"
    labelled = out / "tasks_out.mcap"
    stage(f"classify: subject {seed}'s task session through classify.motion -> {labelled}")
    record_session(simulate_tasks(max(duration, 20.0), seed), raw, progress=False)
    res = run_log(raw, [("classify.motion", {"model": str(model)})], out=labelled)
    acc, n = window_accuracy(labelled)
    print(
        f"{len(res.columns('/classify/motion')['log_time'])} windows; {acc:.2f} of the {n} "
        f"windows inside a task carry its label (truth from /truth/task)"
    )
    rrd = out / "tasks.rrd"
    report = convert(labelled, rrd, progress=False)
    print(f"{rrd}: {len(report.shown)} entities (class as text, likelihoods as plots)")
    return rrd
