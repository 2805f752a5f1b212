"""The lane schedule that benchmarks/bench_state.py rebuilds from a decided run's stops (issue 25): the idle
share of the queue's tail and the share of block steps with some lane in its analysis window, against a
schedule worked by hand."""

import importlib.util
import os
from pathlib import Path

import pytest

os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
_spec = importlib.util.spec_from_file_location(
    "bench_state", Path(__file__).resolve().parents[1] / "benchmarks" / "bench_state.py")
bs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bs)


def test_lane_schedule_by_hand():
    """Two lanes, one block, cases of 10, 4, 4, 4 steps in queue order, windows of 2 steps (+ the step
    before): lane 0 runs case 0 over steps 0-9; lane 1 runs cases 1, 2, 3 over 0-3, 4-7, 8-11. So 12 block
    steps, 22 of 24 lane-steps busy; the windows (with the step before) are 7-9, 1-3, 5-7, 9-11: every
    step but 0 and 4 has a lane in one, 10 of 12."""
    s = bs.lane_schedule([10, 4, 4, 4], [0, 0, 0, 0], lanes=2, blocks_per_group=1, n_window=2)
    assert s["block_steps"] == 12
    assert s["lane_use"] == pytest.approx(22 / 24, rel=1e-15)
    assert s["window_steps"] == pytest.approx(10 / 12, rel=1e-15)


def test_lane_schedule_groups_and_blocks():
    """Two groups, each its own queue. Group 1 (cases 0, 2, 3 of 3, 3, 6 steps) on two blocks of one lane:
    case 0 on block 0 (steps 0-2), case 2 on block 1 (0-2), case 3 on block 0, the lower block free at step 3
    (3-8): block steps 9 + 3; group 0's single case of 5 steps on one block (its other block takes none):
    17 block steps, 17 case-steps, no idle lane. Windows of 1 step (+ the step before): 3-4 in group 0; 1-2
    and 7-8 on block 0, 1-2 on block 1: 8 of 17."""
    s = bs.lane_schedule([3, 5, 3, 6], [1, 0, 1, 1], lanes=1, blocks_per_group=2, n_window=1)
    assert s["block_steps"] == 17
    assert s["lane_use"] == 1.0
    assert s["window_steps"] == pytest.approx(8 / 17, rel=1e-15)
