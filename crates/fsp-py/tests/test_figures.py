"""fsp.plot, fsp.model_figure, fsp.render_video and fsp.animate write the same bytes as
`fsp plot`, `fsp model figure`, `fsp render` and `fsp animate` on the same input, and refuse bad input with a clear exception."""

from pathlib import Path

import pytest

import fsp
from conftest import run_fsp

ROOT = Path(__file__).resolve().parents[3]
PLOT = ROOT / "tests" / "fixtures" / "plot"
PHOTO = ROOT / "assets" / "astronaut.png"
PHOTO_LANDMARKS = ROOT / "assets" / "astronaut.landmarks.json"


@pytest.fixture(scope="module")
def tracked(synth_dir, tmp_path_factory):
    """The synthetic clip tracked by the CLI: (video, track.csv, track.json)."""
    d = tmp_path_factory.mktemp("tracked")
    video = synth_dir / "video.mp4"
    csv, js = d / "t.csv", d / "t.json"
    run_fsp("track", video, "--landmarks", synth_dir / "landmarks0.json", "--out", csv,
            "--json", js, "--quiet")
    return video, csv, js


@pytest.mark.parametrize("ext", ["png", "svg"])
def test_plot_same_bytes_as_cli(tmp_path, ext):
    tracks = [PLOT / "bbaf2n.csv", PLOT / "bras6n.csv"]
    aligns = [PLOT / "bbaf2n.align", PLOT / "bras6n.align"]
    cli, py = tmp_path / f"cli.{ext}", tmp_path / f"py.{ext}"
    run_fsp("plot", *tracks, "--align", aligns[0], "--align", aligns[1], "--any-words",
            "--width", 900, "--height", 650, "--title", "two", "--out", cli)
    fsp.plot(tracks, py, alignments=aligns, any_words=True, width=900, height=650, title="two")
    assert py.read_bytes() == cli.read_bytes()
    assert len(cli.read_bytes()) > 1000


def test_plot_warns_and_refuses_bad_input(tmp_path):
    long = tmp_path / "long.align"
    long.write_text("0 50000 sil\n50000 100000 later\n")
    out = tmp_path / "w.png"
    with pytest.warns(UserWarning, match="past the end"):
        fsp.plot([PLOT / "bbaf2n.csv"], out, alignments=[long])
    assert out.is_file()

    bad = tmp_path / "bad.png"
    with pytest.raises(fsp.InputError, match="no such file"):
        fsp.plot([tmp_path / "nope.csv"], bad)
    with pytest.raises(fsp.InputError, match="word 2 is \"red\""):
        fsp.plot([PLOT / "bbaf2n.csv", PLOT / "bras6n.csv"], bad,
                 alignments=[PLOT / "bbaf2n.align", PLOT / "bras6n.align"])
    with pytest.raises(ValueError, match=".png or .svg"):
        fsp.plot([PLOT / "bbaf2n.csv"], tmp_path / "x.jpg")
    with pytest.raises(ValueError, match="width"):
        fsp.plot([PLOT / "bbaf2n.csv"], bad, width=10)
    assert not bad.exists()


def test_render_same_bytes_as_cli(tracked, tmp_path):
    video, _, js = tracked
    cli, py = tmp_path / "cli.mp4", tmp_path / "py.mp4"
    run_fsp("render", js, "--video", video, "--layout", "original,wire,shaded",
            "--supersample", 1, "--quiet", "--out", cli)
    frames, width, height = fsp.render_video(js, video, py, layout=["original", "wire", "shaded"],
                                             supersample=1)
    assert (frames, width % 3) == (10, 0) and height > 0
    assert py.read_bytes() == cli.read_bytes()


def test_animate_same_bytes_as_cli(tracked, tmp_path):
    _, csv, _ = tracked
    cli, py = tmp_path / "cli.mp4", tmp_path / "py.mp4"
    run_fsp("animate", csv, "--image", PHOTO, "--landmarks", PHOTO_LANDMARKS, "--quiet",
            "--out", cli)
    frames, fps, _, _ = fsp.animate(csv, PHOTO, py, landmarks=PHOTO_LANDMARKS)
    assert frames == 10 and fps == pytest.approx(25.0)
    assert py.read_bytes() == cli.read_bytes()


def test_render_refuses_bad_input(tracked, tmp_path):
    video, csv, js = tracked
    out = tmp_path / "bad.mp4"
    with pytest.raises(fsp.SubjectFileError, match="does not carry the subject"):
        fsp.render_video(csv, video, out)
    with pytest.raises(fsp.InputError, match="does not exist"):
        fsp.render_video(tmp_path / "missing.json", video, out)
    with pytest.raises(ValueError, match="unknown panel"):
        fsp.render_video(js, video, out, layout=["original", "wires"])
    with pytest.raises(ValueError, match="--supersample"):
        fsp.animate(csv, PHOTO, out, supersample=9)
    assert not out.exists()


def test_model_figure_same_bytes_as_cli(tmp_path):
    cli, py = tmp_path / "cli.png", tmp_path / "py.png"
    run_fsp("model", "figure", "--out", cli)
    fsp.model_figure(py)
    assert py.read_bytes() == cli.read_bytes()
    assert len(cli.read_bytes()) > 10000
    with pytest.raises(fsp.OutputError, match="no-such-folder"):
        fsp.model_figure(tmp_path / "no-such-folder" / "fig.png")
