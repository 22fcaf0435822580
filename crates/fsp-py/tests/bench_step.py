"""ms per fsp.Tracker.step over the same frames as examples/step_bench.rs (not a test).

python crates/fsp-py/tests/bench_step.py VIDEO LANDMARKS.json [STEPS]
"""

import sys
import time

import fsp

video, landmarks = sys.argv[1], sys.argv[2]
steps = int(sys.argv[3]) if len(sys.argv) > 3 else 30
subject = fsp.adapt(None, video, landmarks)
frames = list(fsp.Video(video))
for round in range(3):
    tracker = fsp.Tracker(subject, backend="cpu")
    t0 = time.perf_counter()
    for k in range(steps):
        tracker.step(frames[k % len(frames)])
    ms = (time.perf_counter() - t0) * 1e3 / steps
    print(f"round {round}: python Tracker.step {ms:.3f} ms/frame over {steps} frames")
