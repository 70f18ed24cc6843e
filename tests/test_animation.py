"""GIF and MP4 films of a run: one frame per snapshot, one colour scale, clear ffmpeg error."""

import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image, ImageSequence

from export_helpers import make_run
from trisplit.cli.main import main
from trisplit.io.export import animation, export, formats, load_frames
from trisplit.io.export._colors import color_scale


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return make_run(tmp_path_factory.mktemp("run"))


@pytest.fixture(scope="module")
def gif(run, tmp_path_factory):
    out = tmp_path_factory.mktemp("film") / "crushing.gif"
    assert main(["export", str(run), "--format", "gif", "--out", str(out), "--width", "640",
                 "--quiet"]) == 0
    return out


def test_gif_and_mp4_are_registered_with_all_frames_by_default():
    fmts = formats()
    assert fmts["gif"].at == "all" and fmts["gif"].multi and fmts["gif"].extensions == (".gif",)
    assert fmts["mp4"].at == "all" and fmts["mp4"].extensions == (".mp4",)


def test_gif_has_one_frame_per_snapshot_and_the_final_state(run, gif):
    labels = [f.label for f in load_frames(run, "all")]
    assert labels == ["A", "B", "C", "last"]
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(labels)
        assert im.info["duration"] == int(1000 / animation.FPS) and im.info["loop"] == 0
        pics = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]
    assert pics[0].shape[1] == 640
    # the crushing progresses: every frame differs from the one before
    assert all(np.abs(a.astype(int) - b).sum() > 0 for a, b in zip(pics, pics[1:]))
    assert sorted(p.name for p in gif.parent.iterdir()) == ["crushing.gif"]  # no temporary


def test_default_out_is_run_export_crushing_gif(run):
    paths = export(run, "gif", width=400)
    assert paths == [run / "export" / "crushing.gif"]
    with Image.open(paths[0]) as im:
        assert im.n_frames == 4


def test_one_colour_scale_for_the_whole_film(run):
    frames = load_frames(run, "all")
    values, norm, _, label = animation.film_scale(frames, "size")
    sizes = np.concatenate([f.cells["size_mm"] for f in frames])
    assert (norm.vmin, norm.vmax) == (sizes.min(), sizes.max())
    # the PNG export's own scale and label, here over the grains of every frame
    png_norm = color_scale(frames[-1], "size")[1]
    assert type(norm) is type(png_norm) and label == color_scale(frames[-1], "size")[3]
    assert [v.size for v in values] == [f.n for f in frames]
    # birth stress: one scale up to the last frame's stress, not each frame's own
    _, bnorm, _, _ = animation.film_scale(frames, "birth")
    assert bnorm.vmax == pytest.approx(frames[-1].sigma)
    assert color_scale(frames[0], "birth")[1].vmax < bnorm.vmax


def test_mp4_without_ffmpeg_is_one_clear_line_and_writes_nothing(run, monkeypatch, capsys):
    monkeypatch.setattr(animation, "ffmpeg_available", lambda: False)
    out = run / "export" / "film.mp4"
    assert main(["export", str(run), "--format", "mp4", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--format" in err and "ffmpeg" in err and "gif" in err
    assert not out.exists()


@pytest.mark.skipif(not animation.ffmpeg_available(), reason="ffmpeg is not installed")
def test_mp4_with_ffmpeg(run, tmp_path):
    (path,) = export(run, "mp4", out=tmp_path / "c.mp4", width=401)  # odd width: made even
    assert path.stat().st_size > 1000 and path.read_bytes()[4:8] == b"ftyp"
    if shutil.which("ffprobe"):
        probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                                "-show_entries", "stream=nb_read_frames,width", "-of", "csv=p=0",
                                str(path)], capture_output=True, text=True, check=True)
        assert probe.stdout.strip() == "400,4"  # width, one frame per snapshot + the last


def test_coordination_film_of_a_region(run, tmp_path):
    (path,) = export(run, "gif", color="coordination", roi=(0, 0, 1, 1), width=400,
                     out=tmp_path / "c.gif")
    frames = load_frames(run, "all")
    _, norm, _, _ = animation.film_scale(frames, "coordination")
    c = np.concatenate([f.cells["coordination"] for f in frames])
    assert norm.boundaries[0] == c.min() - 0.5 and norm.boundaries[-1] == c.max() + 0.5
    with Image.open(path) as im:
        assert im.n_frames == len(frames) and im.size[0] == 400
