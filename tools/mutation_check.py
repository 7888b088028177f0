"""Break the code on purpose, one change at a time, and show the test that fails on each.

Each mutation replaces one exact line fragment of ``src/`` (it must occur once), runs the test
that guards it, and puts the file back (also on Ctrl-C). A mutation whose test still passes is a
test that lets wrong code through: the exit status is 1 then. Issue 32's list, and the causes it
fixed put back:

    python tools/mutation_check.py            # from the checkout's root, in its venv
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

MUTATIONS = [  # (file, what, what instead, the test that must fail)
    ("viewpoint.py", "moving = speed >= cfg.speed_threshold", "moving = speed > cfg.speed_threshold",
     "tests/test_viewpoint.py::test_a_subject_at_exactly_the_moving_threshold_is_moving"),
    ("config.py", "return self.safe_distance + self.margin", "return self.safe_distance",
     "tests/test_couple.py::test_a_simulated_episode_starts_clear_of_the_partner_by_the_safe_distance_and_the_margin"),
    ("config.py", 'error: FramingError = "aim"', 'error: FramingError = "camera"',
     "tests/test_director.py::test_the_pid_corrects_the_aim_not_the_cameras_lag_behind_it"),
    ("occlusion.py", "CAPSULE_RADIUS = 0.12", "CAPSULE_RADIUS = 0.10",
     "tests/test_occlusion.py::test_a_bone_hides_a_ray_that_passes_within_the_specs_capsule_radius"),
    ("director.py", "if clearance < self.safety.safe_distance:  # the guard's last resort",
     "if False:  # the guard's last resort",
     "tests/test_director.py::test_the_last_resort_takes_the_inward_velocity_with_the_position"),
    ("director.py", "for vel, acc in ((sp.velocity, sp.acceleration), (self.shaper.v, self.shaper.a)):",
     "for vel, acc in ():",
     "tests/test_director.py::test_the_last_resort_takes_the_inward_velocity_with_the_position"),
    ("identify.py", "line = DelayLine(model.delay_s, setpoints", "line = DelayLine(0.0, setpoints",
     "tests/test_identified.py::test_the_fit_finds_the_loop_that_flew_the_manoeuvres"),
    ("vehicles/identified.py", "self.line = DelayLine(self.model.delay_s,", "self.line = DelayLine(0.0,",
     "tests/test_identified.py::test_the_vehicle_waits_out_the_delay_then_settles_on_a_step"),
    ("motion/looped.py", "return (joints - self._start) @ _rotation(n * self.turn).T + self._origins[n]",
     "return joints.copy()", "tests/test_loop.py"),
    ("camera/silhouette.py", "uv_subject = px[:-1].mean(axis=0) - shift",
     "uv_subject = np.asarray(cam.uv, dtype=float)", "tests/test_silhouette.py"),
]


def main() -> int:
    src = Path("src/dronecine")
    if not src.is_dir():
        print("mutation_check: run from the checkout's root (src/dronecine not found)", file=sys.stderr)
        return 2
    missed = 0
    for name, old, new, test in MUTATIONS:
        path = src / name
        text = path.read_text()
        if text.count(old) != 1:
            print(f"mutation_check: {path}: {old!r} occurs {text.count(old)} times, not once", file=sys.stderr)
            return 2
        try:
            path.write_text(text.replace(old, new))
            r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:xdist", "-p", "no:cacheprovider", test],
                               capture_output=True, text=True)
        finally:
            path.write_text(text)
        caught = r.returncode != 0
        missed += not caught
        print(f"{'caught' if caught else 'MISSED'}  {name}: {old!r} -> {new!r}\n        {test}", flush=True)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
