"""A heading step and a heading ramp on PX4 SITL, under parameter sets (docs/results.md, "The same
shot on the autopilot": how the filming profile was chosen).

    python tools/yaw_step.py '[{}, {"MC_YAW_P": 5.0}, {"MC_YAWRATE_K": 2.0}]'

One SITL instance at 3 x real time: take off, hold, then for each parameter set (written in turn,
as given) a 60 deg heading step (time to 63 % and 90 %, overshoot) and a 40 deg/s ramp with its
rate fed forward (mean lag after the first second, largest error).
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

from dronecine.geometry import wrap_pi
from dronecine.live.flight import connect
from dronecine.live.mavlink import hand_over
from dronecine.live.px4_sitl import Px4Sitl

SPEED = 3.0
RAMP = math.radians(40.0)  # rad/s


def main() -> int:
    configs = json.loads(sys.argv[1]) if len(sys.argv) > 1 else [{}]
    with Px4Sitl(speed=SPEED) as sitl:
        ap = connect(sitl.api_url, 60.0, SPEED)
        try:
            ap.request_streams()
            ap.takeoff(2.2)
            est = ap.estimate()
            assert est is not None
            p0, y0 = est.position.copy(), est.yaw
            if not hand_over(ap, 0.6, lambda: ap.send_setpoint(p0, np.zeros(3), y0), time.monotonic,
                             lambda: time.sleep(0.01)):
                print("PX4 refused OFFBOARD", file=sys.stderr)
                return 1

            def fly(duration: float, yaw, rate) -> np.ndarray:
                t0, rows, k = ap.autopilot_time() or 0.0, [], 0
                while k * 0.02 <= duration:
                    t = k * 0.02
                    while (ap.autopilot_time() or 0.0) < t0 + t:
                        time.sleep(0.002)
                    ap.send_setpoint(p0, np.zeros(3), wrap_pi(y0 + yaw(t)), rate(t))
                    e = ap.estimate()
                    rows.append((t, e.yaw if e is not None else math.nan, y0 + yaw(t)))
                    k += 1
                return np.array(rows)

            for cfg in configs:
                for name, value in cfg.items():
                    if not ap.param_set(name, float(value)):
                        print(f"PX4 did not take {name} = {value}", file=sys.stderr)
                        return 1
                fly(2.0, lambda t: 0.0, lambda t: 0.0)
                step = fly(3.0, lambda t: math.radians(60), lambda t: 0.0)
                y = np.degrees(np.unwrap(step[:, 1] - y0))
                t63, t90 = step[np.argmax(y > 0.63 * 60), 0], step[np.argmax(y > 0.9 * 60), 0]
                fly(2.0, lambda t: math.radians(60), lambda t: 0.0)
                ramp = fly(3.0, lambda t: math.radians(60) + RAMP * t, lambda t: RAMP)
                err = np.degrees(wrap_pi(ramp[:, 2] - ramp[:, 1]))
                print(f"{json.dumps(cfg)}: step 60 deg: 63 % at {t63:.2f} s, 90 % at {t90:.2f} s, overshoot "
                      f"{y.max() - 60:.1f} deg; ramp 40 deg/s: lag {err[ramp[:, 0] > 1].mean():.2f} deg, largest "
                      f"{np.abs(err).max():.1f} deg", flush=True)
                fly(2.0, lambda t: 0.0, lambda t: 0.0)
        finally:
            ap.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
