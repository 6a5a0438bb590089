"""`python -m pi_jax.render` on the tiny run: video files of the expected frames, the html viewer,
and one-line errors before any compile."""

import base64
import html.parser
import json
import math
import os
import re
import subprocess
import sys
import zlib

import imageio.v3 as iio
import numpy as np
import pytest
from conftest import ROOT, error_line

from pi_jax import render as render_lib
from pi_jax.render import CAPTION_HEIGHT, main, render

pytestmark = pytest.mark.slow


def opengl_or_skip():
    try:
        render_lib.check_opengl()
    except render_lib.RenderError as error:
        pytest.skip(str(error))


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # reading the mp4 back starts ffmpeg
def test_gif_and_mp4_have_one_frame_per_drawn_step_and_show_motion(tiny_run, tmp_path):
    opengl_or_skip()
    run_dir = tiny_run[0]
    # inverted_pendulum steps 0.04 s: at 25 fps every step is a frame
    gif = render(run_dir, tmp_path / "a.gif", episodes=2, fps=25, width=64, height=48)
    lengths = gif["episode_lengths"]["pi"]
    assert len(lengths) == 2 and gif["frames"] == sum(lengths)
    frames = iio.imread(tmp_path / "a.gif", index=None)
    assert frames.shape[:3] == (sum(lengths), 48 + CAPTION_HEIGHT, 64)
    scene = frames[:, :48].astype(int)
    assert np.abs(np.diff(scene, axis=0)).sum(axis=(1, 2, 3)).max() > 0  # the pole moved

    mp4 = render(run_dir, tmp_path / "a.mp4", episodes=1, fps=12.5, width=64, height=48)  # every 2nd step
    assert mp4["frames"] == math.ceil(mp4["episode_lengths"]["pi"][0] / 2) and mp4["fps"] == pytest.approx(12.5)
    short = render(run_dir, tmp_path / "b.gif", fps=25, width=64, height=48, max_steps=5)
    assert short["frames"] == 5 and len(iio.imread(tmp_path / "b.gif", index=None)) == 5
    video = iio.imread(tmp_path / "a.mp4", index=None, plugin="FFMPEG")
    assert video.shape[:3] == (mp4["frames"], 48 + CAPTION_HEIGHT, 64)


def test_branches_side_by_side_start_from_the_same_state(tiny_run, tmp_path):
    opengl_or_skip()
    result = render(tiny_run[0], tmp_path / "b.gif", all_branches=True, fps=25, width=64, height=48)
    assert list(result["returns"]) == ["pi", "pi: linear alone", "pi: nonlinear alone", "pi: lstm alone"]
    first = iio.imread(tmp_path / "b.gif", index=0)
    tile = 48 + CAPTION_HEIGHT
    assert first.shape[:2] == (2 * tile, 2 * 64)
    scenes = [first[r * tile : r * tile + 48, c * 64 : (c + 1) * 64] for r in (0, 1) for c in (0, 1)]
    for scene in scenes[1:]:  # the first frame is the reset state, the same for every branch
        np.testing.assert_array_equal(scene, scenes[0])


def test_a_default_gif_fits_a_readme(tiny_run, tmp_path):
    """Left to its defaults, a GIF of every branch is four 320 x 240 panels at about 15 fps on one
    small palette: a few kB a frame (480 x 360 panels at 30 fps in full colour, the old default,
    came to 15-30 MB for a Hopper-v5 episode: 120 kB a frame)."""
    opengl_or_skip()
    result = render(tiny_run[0], tmp_path / "d.gif", all_branches=True)
    assert result["frame_shape"][:2] == (2 * (240 + CAPTION_HEIGHT), 2 * 320)
    assert result["fps"] == pytest.approx(12.5)  # inverted_pendulum's 0.04 s steps, every second one
    assert result["bytes"] == (tmp_path / "d.gif").stat().st_size < 20_000 * result["frames"]
    frames = iio.imread(tmp_path / "d.gif", index=None)
    assert len(frames) == result["frames"] and len(np.unique(frames.reshape(-1, 3), axis=0)) <= render_lib.GIF_COLORS


class _Scripts(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.text = []

    def handle_data(self, data):
        self.text.append(data)


def test_html_viewer_parses_and_names_the_bodies(tiny_run, tmp_path):
    out = tmp_path / "c.html"
    result = render(tiny_run[0], out, episodes=1)
    page = _Scripts()
    page.feed(out.read_text())
    page.close()
    encoded = re.search(r'var system = "([A-Za-z0-9+/=]{100,})"', "".join(page.text))
    assert encoded, "no embedded system in the html's scripts"
    system = json.loads(zlib.decompress(base64.b64decode(encoded.group(1))))
    names = json.dumps(system)
    assert '"cart"' in names and '"pole"' in names
    assert len(system["states"]["x"]) == result["frames"] == result["episode_lengths"]["pi"][0]


def test_bad_inputs_are_one_line_errors(tiny_run, tmp_path, capsys):
    run = str(tiny_run[0])
    assert "not a pi_jax run directory" in error_line(main, [str(tmp_path / "missing"), "--out", "x.gif"], capsys)
    assert "seed 3" in error_line(main, [run, "--seed", "3", "--out", str(tmp_path / "x.gif")], capsys)
    assert ".mp4, .gif, .html" in error_line(main, [run, "--out", str(tmp_path / "x.avi")], capsys)
    assert "--episodes" in error_line(main, [run, "--episodes", "0", "--out", "x.gif"], capsys)


def test_without_opengl_says_what_to_install(tiny_run, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"} | {"MUJOCO_GL": "glx"}  # no X server
    command = [sys.executable, "-m", "pi_jax.render", str(tiny_run[0]), "--out", str(tmp_path / "x.gif")]
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    last = done.stderr.strip().splitlines()[-1]
    assert "no OpenGL context" in last and "libegl1" in last and ".html" in last
    assert not (tmp_path / "x.gif").exists()
