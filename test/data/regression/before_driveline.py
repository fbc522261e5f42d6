"""Writes before_driveline.npz: every 50th state of three scenario runs as the code of the
commit before the driveline (be7258f) gives them, for test/model/test_driveline.py.

    git worktree add /tmp/before be7258f && cd /tmp/before
    python setup.py build_ext --inplace
    python /path/to/repo/test/data/regression/before_driveline.py \
        /path/to/repo/test/data/regression/before_driveline.npz
"""
import sys

import numpy as np

sys.path.insert(0, ".")   # the worktree's package, not the installed one
from pgbox_sim.model.run import run_scenario   # noqa: E402
from pgbox_sim.model.scenario import load_scenario   # noqa: E402

SCENARIOS = ("config/scenarios/zf_8hp70_car/launch_1_2.yaml",
             "config/scenarios/six_speed/upshift_3_4.yaml",
             "config/scenarios/zf_8hp70/upshift_3_4.yaml")
EVERY = 50

if __name__ == "__main__":
    out = {}
    for rel in SCENARIOS:
        run = run_scenario(load_scenario(rel))
        for column in run.columns:
            out[f"{rel}|{column}"] = run.column(column)[::EVERY]
    np.savez_compressed(sys.argv[1], **out)
