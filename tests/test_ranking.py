"""A method must win where the paper says it does: on the CMU dance clips the paper's planner
gives a lower viewpoint error than the Follow-Me baseline and the fixed camera (Table I).

Point-mass vehicle (the same guidance and disturbances as the quadrotor, 50x faster), seed 0,
all 15 clips of ../shared/data/cmu. Measured: paper 35.8 deg, follow-me 46.6 deg, fixed 45.6 deg
(seeds 1 and 2: 38.2 / 45.8 / 43.3 and 37.9 / 45.5 / 44.7). On the single clip 05_02 the
paper's planner does *not* beat the fixed camera (31 vs 28 deg at seed 0, and in calm air): that
clip is 81 % still, where a camera that stays in front is near the best projection.
"""

from __future__ import annotations

from dronecine.config import EpisodeConfig
from dronecine.evaluate import evaluate_motions
from dronecine.motion import find_motion_files, load_motion


def test_paper_beats_follow_me_and_fixed_on_the_cmu_dance_clips(cmu_dir):
    motions = [load_motion(p) for p in find_motion_files([cmu_dir])]
    r = evaluate_motions(motions, ["paper", "follow-me", "fixed"], EpisodeConfig(vehicle="point-mass", seed=0),
                         workers=1)["methods"]
    paper, follow_me, fixed = (r[m]["viewpoint_error_deg"] for m in ("paper", "follow-me", "fixed"))
    assert paper <= 0.85 * follow_me  # the bound on the paper / Follow-Me ratio
    assert paper <= 0.9 * fixed
    assert r["paper"]["quality_ratio"] > max(r["follow-me"]["quality_ratio"], r["fixed"]["quality_ratio"])
