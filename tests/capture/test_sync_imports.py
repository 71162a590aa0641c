"""capture/sync: the heel-strike refinement and the pipeline share records, not a cycle."""

from __future__ import annotations

import subprocess
import sys


def test_gait_refine_imports_without_the_session_pipeline():
    code = (
        "import sys; import motionlog.capture.sync.gait_refine as g; "
        "assert 'motionlog.capture.sync.session' not in sys.modules, 'cycle'; "
        "from motionlog.capture.sync.session import SyncOptions, refine_with_gait; "
        "from motionlog.capture.sync.records import SyncOptions as S; assert S is SyncOptions"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
