"""fsp.ray on a local Ray cluster gives what `fsp batch` gives, and resumes."""

import csv
import os
from pathlib import Path

import pytest

from conftest import grid_clip, run_fsp

try:
    import ray
except ImportError:  # a failure, not a skip: these tests must run
    raise ImportError("fsp.ray's tests need ray: run tools/setup.sh (it installs ray into .venv)")
import fsp.ray  # noqa: E402


@pytest.fixture(scope="module")
def manifest(tmp_path_factory):
    d = tmp_path_factory.mktemp("clips")
    lines = []
    for k in range(3):
        run_fsp("synth", "--frames", "6", "--seed", k, "--out", d / f"c{k}")
        lines.append(f"c{k}/video.mp4,c{k}/landmarks0.json")
    (d / "broken.mp4").write_bytes(b"not a video")
    lines.insert(2, "broken.mp4,")
    m = d / "m.csv"
    m.write_text("video,landmarks\n" + "\n".join(lines) + "\n")
    return m


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def read_summary(out):
    with open(Path(out) / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_ray_matches_fsp_batch_and_resumes(manifest, local_ray, tmp_path):
    cli_out, ray_out = tmp_path / "cli", tmp_path / "ray"
    run_fsp("batch", manifest, "--jobs", "2", "--backend", "cpu", "--out", cli_out)
    rows = fsp.ray.track_paths(str(manifest), ray_out, backend="cpu", progress=False)
    assert [r["status"] for r in rows] == ["done", "done", "failed", "done"]
    assert "broken.mp4" in rows[2]["error"]
    cli, viaray = read_summary(cli_out), read_summary(ray_out)
    for a, b in zip(cli, viaray):
        for col in ("video", "output", "status", "frames", "converged_fraction", "lost", "low_confidence",
                    "error"):
            assert a[col] == b[col], (col, a, b)
    outputs = [r["output"] for r in rows if r["status"] == "done"]
    assert outputs == ["video.csv", "video-2.csv", "video-3.csv"]
    for name in outputs:
        # The same code tracks: identical results.
        assert (cli_out / name).read_bytes() == (ray_out / name).read_bytes(), name
    # Again: nothing finished is redone; the broken video is tried again.
    before = {n: os.stat(ray_out / n).st_mtime_ns for n in outputs}
    again = fsp.ray.track_paths(str(manifest), ray_out, backend="cpu", progress=False)
    assert [r["status"] for r in again] == ["done earlier", "done earlier", "failed", "done earlier"]
    assert {n: os.stat(ray_out / n).st_mtime_ns for n in outputs} == before
    assert [r["status"] for r in read_summary(ray_out)] == [r["status"] for r in again]


def test_ray_list_of_paths(manifest, local_ray, tmp_path):
    d = manifest.parent
    rows = fsp.ray.track_paths([d / "c0" / "video.mp4"], tmp_path / "o",
                               landmarks=[d / "c0" / "landmarks0.json"], backend="cpu",
                               progress=False)
    assert rows[0]["status"] == "done" and rows[0]["frames"] == 6
    with pytest.raises(ValueError, match="one per video"):
        fsp.ray.track_paths([d / "c0" / "video.mp4"], tmp_path / "o", landmarks=[], progress=False)


def test_ray_blends_textures_as_fsp_batch_does(manifest, local_ray, tmp_path):
    d = manifest.parent
    video, lm = d / "c1" / "video.mp4", d / "c1" / "landmarks0.json"
    m = tmp_path / "one.csv"
    m.write_text(f"video,landmarks\n{video},{lm}\n")
    cli_out, ray_out = tmp_path / "cli", tmp_path / "ray"
    run_fsp("batch", m, "--backend", "cpu", "--textures", "auto", "--out", cli_out)
    rows = fsp.ray.track_paths(str(m), ray_out, backend="cpu", progress=False, textures="auto")
    assert rows[0]["status"] == "done"
    assert (cli_out / "video.csv").read_bytes() == (ray_out / "video.csv").read_bytes()
    assert fsp.Track.load(str(ray_out / "video.json")).fsp.shape == (6, 4)
    with pytest.raises(ValueError, match="single.*auto"):
        fsp.ray.track_paths(str(m), tmp_path / "x", textures="0:rest,3:a", progress=False)


def test_ray_gives_one_subject_per_speaker_as_fsp_batch_does(local_ray, tmp_path):
    a, b = grid_clip("bbaf2n"), grid_clip("bbas3a")
    m = tmp_path / "m.csv"
    m.write_text(f"video,speaker\n{a},s1\n{b},s1\n")
    cli_out, ray_out = tmp_path / "cli", tmp_path / "ray"
    run_fsp("batch", m, "--backend", "cpu", "--out", cli_out)
    rows = fsp.ray.track_paths(str(m), ray_out, backend="cpu", progress=False)
    assert [r["status"] for r in rows] == ["done", "done"]
    for out in (cli_out, ray_out):
        assert (out / "speakers" / "s1.json").exists()
    # The same subject (adapted on the first clip), re-posed on the second: the same tracks.
    assert (cli_out / "speakers/s1.json").read_bytes() == (ray_out / "speakers/s1.json").read_bytes()
    for name in ("bbaf2n.csv", "bbas3a.csv"):
        assert (cli_out / name).read_bytes() == (ray_out / name).read_bytes(), name
