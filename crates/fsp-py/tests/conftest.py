"""Shared fixtures: a synthetic sequence in memory and one written by the `fsp` command."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("WGPU_BACKEND", "vulkan")
os.environ.setdefault("NODEVICE_SELECT", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import fsp  # noqa: E402


def fsp_command() -> str:
    """The `fsp` console command installed with the package (beside this Python)."""
    here = Path(sys.executable).parent / "fsp"
    if here.exists():
        return str(here)
    found = shutil.which("fsp")
    assert found, "the fsp command of the pip package is not on PATH"
    return found


SHARED = Path(__file__).resolve().parents[3].parent / "shared" / "data"


def grid_clip(name):
    """GRID speaker s1's clip NAME (../shared/data/grid-s1/video/NAME.mpg); fails naming it when
    it is missing."""
    p = SHARED / "grid-s1" / "video" / f"{name}.mpg"
    assert p.is_file(), f"{p} is missing: these tests need ../shared/data beside the clone"
    return p


def run_fsp(*args, check=True):
    p = subprocess.run([fsp_command(), *map(str, args)], capture_output=True, text=True)
    if check:
        assert p.returncode == 0, f"fsp {' '.join(map(str, args))} failed:\n{p.stderr}"
    return p


@pytest.fixture(scope="session")
def model():
    return fsp.SpeechModel.default()


@pytest.fixture(scope="session")
def seq():
    """Six synthetic frames with their truth."""
    return fsp.synth(frames=6, seed=3)


@pytest.fixture(scope="session")
def subject(seq):
    return fsp.adapt(None, seq.frames[0], seq.landmarks)


@pytest.fixture(scope="session")
def synth_dir(tmp_path_factory):
    """`fsp synth` output: video.mp4, truth.csv, landmarks0.json (10 frames)."""
    d = tmp_path_factory.mktemp("synth")
    run_fsp("synth", "--out", d, "--frames", 10, "--seed", 2, "--quiet")
    for name in ("video.mp4", "truth.csv", "landmarks0.json"):
        assert (d / name).is_file()
    return d


def read_csv(path):
    """The CLI's CSV as a header and a float array (empty cells NaN)."""
    lines = Path(path).read_text().splitlines()
    header = lines[0].split(",")
    rows = [[float(c) if c else np.nan for c in line.split(",")] for line in lines[1:]]
    return header, np.array(rows)
