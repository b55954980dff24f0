"""Time the GelSight image pipeline (Sec. III-A, Eq. 1) per 640x480 frame.

Beside it, in the same run, a plain OpenCV reference of the same steps (cvtColor, resize,
absdiff, threshold, countNonZero) with no validation. Prints frames/s and the ratio.

    .venv/bin/python benchmarks/bench_pipeline.py [--repeats N]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from sfdqn.config import ContactConfig
from sfdqn.contact import Background
from sfdqn.real_data import real_gelsight


def reference(frame: np.ndarray, bg: np.ndarray, threshold: int) -> float:
    gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    small = cv2.resize(gray, (64, 48), interpolation=cv2.INTER_AREA)
    _, mask = cv2.threshold(cv2.absdiff(small, bg), threshold, 255, cv2.THRESH_TOZERO)
    return cv2.countNonZero(mask) / mask.size * 1000.0


def best_of(fn, frames, repeats: int, rounds: int = 5) -> float:
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for i in range(repeats):
            fn(frames[i % len(frames)])
        times.append((time.perf_counter() - t0) / repeats)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    cfg = ContactConfig()
    real = real_gelsight()
    bg = Background.from_frame(real.background, cfg)
    frames = list(real.frames)
    ours = [bg.contact_rate_of_frame(f) for f in frames]
    ref = [reference(f, bg.image, cfg.threshold) for f in frames]
    np.testing.assert_allclose(ours, ref)  # same numbers before timing them
    t_ours = best_of(bg.contact_rate_of_frame, frames, args.repeats)
    t_ref = best_of(lambda f: reference(f, bg.image, cfg.threshold), frames, args.repeats)
    print(f"sfdqn.contact  : {t_ours * 1e6:7.1f} µs/frame  {1 / t_ours:8.0f} frames/s")
    print(f"plain OpenCV   : {t_ref * 1e6:7.1f} µs/frame  {1 / t_ref:8.0f} frames/s")
    print(f"ratio (reference time / ours): {t_ref / t_ours:.2f}")


if __name__ == "__main__":
    main()
