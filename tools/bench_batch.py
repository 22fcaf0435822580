#!/usr/bin/env python3
"""Videos per minute of `fsp batch --jobs 1`, `--jobs 2` and fsp.ray on a local Ray cluster.

Usage:
    .venv/bin/python tools/bench_batch.py [FOLDER] [--clips N] [--backend cpu]

FOLDER (default ../shared/data/grid-s1/video) holds the videos; the first N (default: all) are
tracked by each runner into a fresh temporary folder, one runner after the other on the same
machine, each video adapted on its own first frame with fsp's own landmarks. Needs the fsp
package and ray in this Python (tools/setup.sh, then
`.venv/bin/pip install --no-build-isolation ./crates/fsp-py`).
"""

import argparse
import csv
import os
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT = os.path.join(HERE, "..", "..", "shared", "data", "grid-s1", "video")


def summary(out):
    with open(os.path.join(out, "summary.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    return sum(r["status"] == "done" for r in rows), sum(r["status"] == "failed" for r in rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", nargs="?", default=DEFAULT)
    ap.add_argument("--clips", type=int, default=None)
    ap.add_argument("--backend", default="cpu")
    args = ap.parse_args()
    exts = (".mpg", ".mpeg", ".mp4", ".mov", ".avi", ".mkv")
    videos = sorted(os.path.join(args.folder, f) for f in os.listdir(args.folder)
                    if f.lower().endswith(exts))[: args.clips]
    if not videos:
        sys.exit(f"no videos in {args.folder}")
    fsp_cmd = shutil.which("fsp", path=os.path.dirname(sys.executable)) or shutil.which("fsp")
    tmp = tempfile.mkdtemp(prefix="fsp-bench-batch-")
    manifest = os.path.join(tmp, "manifest.csv")
    with open(manifest, "w") as f:
        f.write("video\n" + "\n".join(os.path.abspath(v) for v in videos) + "\n")
    print(f"# {len(videos)} videos from {args.folder}; {os.cpu_count()} cores\n")
    print("| runner | seconds | videos/min | done | failed |")
    print("|---|---:|---:|---:|---:|", flush=True)

    def row(name, sec, done, failed):
        print(f"| {name} | {sec:.0f} | {60 * len(videos) / sec:.1f} | {done} | {failed} |",
              flush=True)

    def batch(jobs):
        out = os.path.join(tmp, f"jobs{jobs}")
        t0 = time.time()
        subprocess.run([fsp_cmd, "batch", manifest, "--jobs", str(jobs), "--quiet",
                        "--backend", args.backend, "--out", out], check=True)
        row(f"fsp batch --jobs {jobs}", time.time() - t0, *summary(out))

    batch(2)
    import ray
    import fsp.ray

    t0 = time.time()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    t_init = time.time() - t0
    out = os.path.join(tmp, "ray")
    t0 = time.time()
    fsp.ray.track_paths(manifest, out, backend=args.backend, progress=False)
    row(f"fsp.ray, local cluster of 2 CPUs (ray.init {t_init:.1f} s not counted)",
        time.time() - t0, *summary(out))
    ray.shutdown()
    batch(1)
    shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
