"""Watch a saved policy: `python -m pi_jax.render RUN_DIR --out FILE [options]`.

Plays N episodes of one seed's saved policy in one compiled program (the evaluator of
`pi_jax.evaluate`, recording the physics state the policy saw at every step), then draws
those states with MuJoCo's own renderer (`mujoco.Renderer`) on the task's model, one episode
after another, with the task, the step and the return so far on a strip below each frame.

    FILE.mp4   H.264 through imageio-ffmpeg (its wheel ships ffmpeg); 480 x 360 a panel, 30 fps
    FILE.gif   through Pillow, one shared palette of GIF_COLORS colours, no dithering; 320 x 240 a
               panel, 15 fps: a file fit for a README or a notebook (a 1000-step Hopper-v5
               episode with --branches, four panels, is about 1.5 MB)
    FILE.html  brax's interactive viewer (brax.io.html), which needs no OpenGL

`--fps`, `--width` and `--height` override the format's defaults (FORMAT_DEFAULTS); the size of
what was written is printed with it.

`--branches` (a `pi` run) draws the whole policy and each branch alone side by side, from the
same episode start and with the same action noise: the paper's branch ablation, watched.

Rendering is headless: with no display, `pi_jax.setup()` asks MuJoCo for an EGL context
(MUJOCO_GL=egl, unless the caller chose one, and if it runs before mujoco is imported); Mesa's
software EGL works without a GPU. Without an OpenGL context, .mp4 and .gif stop with one line
saying what to install (exit 2).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import os
import pathlib
import sys
import warnings

import numpy as np

import pi_jax
from pi_jax.errors import UserError, exit_with_error

FORMATS = (".mp4", ".gif", ".html")
FORMAT_DEFAULTS = {".mp4": (30.0, 480, 360), ".gif": (15.0, 320, 240), ".html": (30.0, 480, 360)}
"""(fps, width, height of a panel) of each format where the caller gives none."""
GIF_COLORS = 64
"""Colours of a GIF's one palette: MuJoCo's flat-shaded scenes need few, and fewer compress better."""
CAPTION_HEIGHT = 30
"""Pixels of the two-line text strip below each frame."""
GL_PACKAGES = "Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri (MUJOCO_GL=egl)"


class RenderError(UserError):
    """Rendering cannot start (no OpenGL context, an output it cannot write)."""


@dataclasses.dataclass
class Episodes:
    """What one policy did: per episode its physics positions and rewards, step by step."""

    label: str
    qpos: list[np.ndarray]
    """Per episode [L, nq]: the generalised positions the policy saw, L its length."""
    rewards: list[np.ndarray]
    """Per episode [L]: the reward of each step."""
    body_pos: list[np.ndarray]
    """Per episode [L, bodies, 3] world positions of the bodies (brax's `x.pos`, for html)."""
    body_rot: list[np.ndarray]
    """Per episode [L, bodies, 4] orientations (quaternions)."""


def check_output(path: pathlib.Path) -> None:
    if path.suffix not in FORMATS:
        raise RenderError(f"--out must end in {', '.join(FORMATS)}, got {str(path)!r}")
    if path.is_dir():
        raise RenderError(f"--out {str(path)!r} is a folder; give a file name")


def check_opengl() -> None:
    """Makes (and frees) a tiny offscreen context, so a machine without OpenGL fails in a second."""
    error = _opengl_error()
    if error:
        raise RenderError(error)


@functools.cache
def _opengl_error() -> str | None:
    """Why no OpenGL context can be made, or None. Tried once per process: a second failed
    attempt can abort the process inside MuJoCo's GLFW backend."""
    try:
        import mujoco

        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='.1'/></worldbody></mujoco>")
        mujoco.Renderer(model, 8, 8).close()
    except Exception as error:  # mujoco raises FatalError, ImportError or RuntimeError by backend
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        return (
            f"no OpenGL context for MuJoCo's renderer (MUJOCO_GL={backend}: {str(error).splitlines()[0]}); "
            f"install {GL_PACKAGES}, or write --out FILE.html, which needs none"
        )
    return None


def body_poses(model, qpos: np.ndarray) -> dict[str, np.ndarray]:
    """The bodies' world positions [..., nbody - 1, 3] and quaternions [..., nbody - 1, 4] at each
    qpos [..., nq] (C MuJoCo's kinematics; the world body left out, as brax's poses leave it)."""
    import mujoco

    data = mujoco.MjData(model)
    flat = qpos.reshape(-1, model.nq)
    pos, rot = np.empty((len(flat), model.nbody - 1, 3)), np.empty((len(flat), model.nbody - 1, 4))
    for i, q in enumerate(flat):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pos[i], rot[i] = data.xpos[1:], data.xquat[1:]
    shape = qpos.shape[:-1]
    return {"body_pos": pos.reshape(*shape, -1, 3), "body_rot": rot.reshape(*shape, -1, 4)}


def play(run_dir, seed: int, step: int | None, branches, episodes: int, deterministic: bool):
    """(config, env, checkpoint update, [Episodes per branch]): one compiled rollout, reused per branch."""
    import jax

    from pi_jax.evaluation.episodes import play_episodes
    from pi_jax.evaluation.policy import branch_weights, check_branch, load_seeds
    from pi_jax.models.networks import make_policy
    from pi_jax.tasks.envs import Env

    config, step, tree = load_seeds(run_dir, step)
    index = config.seed_index(seed)
    for branch in branches:
        check_branch(config.policy, branch)
    one = jax.tree.map(lambda x: x[index], tree)
    env = Env.from_config(config)
    module = make_policy(config, int(one["params"]["log_std"].shape[-1]))

    def physics(core):
        state = core.pipeline_state
        if env.physics == "mujoco":  # C MuJoCo's state: the body poses follow from qpos on the host
            return {"qpos": state.qpos}
        return {"qpos": state.q, "body_pos": state.x.pos, "body_rot": state.x.rot}

    rollout = jax.jit(
        functools.partial(
            play_episodes,
            env,
            module,
            config,
            episodes=episodes,
            deterministic=deterministic,
            record=physics,
        )
    )
    key = jax.random.fold_in(jax.random.PRNGKey(30_000), seed)  # one start and noise for every branch
    played = []
    for branch in branches:
        _, trace = jax.device_get(rollout(one, branch_weights(config.policy, branch), key))
        lengths = trace["running"].sum(0)
        if "body_pos" not in trace["record"]:
            trace["record"].update(body_poses(env.brax_env.mj_model, trace["record"]["qpos"]))
        per_episode = lambda x, lengths=lengths: [x[:n, i] for i, n in enumerate(lengths)]  # noqa: E731
        played.append(
            Episodes(
                label=config.policy if branch == "all" else f"{config.policy}: {branch} alone",
                qpos=per_episode(trace["record"]["qpos"]),
                rewards=per_episode(trace["reward"]),
                body_pos=per_episode(trace["record"]["body_pos"]),
                body_rot=per_episode(trace["record"]["body_rot"]),
            )
        )
    return config, env, step, played


def frame_skip(dt: float, fps: float) -> int:
    """Physics steps per video frame, so that the video plays at about real time at `fps`."""
    return max(1, round(1.0 / (dt * fps)))


def caption(image: np.ndarray, text: str) -> np.ndarray:
    """[H, W, 3] -> [H + CAPTION_HEIGHT, W, 3]: `text` on a dark strip below the frame."""
    from PIL import Image, ImageDraw

    strip = Image.new("RGB", (image.shape[1], CAPTION_HEIGHT), (24, 24, 24))
    ImageDraw.Draw(strip).multiline_text((5, 3), text, fill=(235, 235, 235), spacing=2)
    return np.concatenate([image, np.asarray(strip)], axis=0)


def draw(
    mj_model, played: Episodes, title: str, skip: int, width: int, height: int, max_steps: int | None = None
) -> list[np.ndarray]:
    """Frames of every episode, one after another: every `skip`-th step (of the first
    `max_steps`, if given), captioned."""
    import mujoco

    model = mj_model.__copy__()
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    data = mujoco.MjData(model)
    camera = "track" if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "track") >= 0 else -1
    frames = []
    with mujoco.Renderer(model, height, width) as renderer:
        for number, (qpos, rewards) in enumerate(zip(played.qpos, played.rewards), start=1):
            returns = np.cumsum(rewards)
            for t in range(0, min(len(qpos), max_steps or len(qpos)), skip):
                data.qpos[:] = qpos[t]
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera=camera)
                episode = f"  episode {number}/{len(played.qpos)}" if len(played.qpos) > 1 else ""
                text = f"{title}: {played.label}\nstep {t + 1}  return {returns[t]:.1f}{episode}"
                frames.append(caption(renderer.render(), text))
    return frames


def side_by_side(videos: list[list[np.ndarray]]) -> list[np.ndarray]:
    """Frames of several videos tiled (two columns from three on), each held on its last frame."""
    columns = len(videos) if len(videos) <= 2 else 2
    rows = math.ceil(len(videos) / columns)
    blank = np.zeros_like(videos[0][0])
    tiled = []
    for t in range(max(len(v) for v in videos)):
        tiles = [v[min(t, len(v) - 1)] for v in videos] + [blank] * (rows * columns - len(videos))
        tiled.append(np.concatenate([np.concatenate(tiles[r * columns : (r + 1) * columns], 1) for r in range(rows)]))
    return tiled


def write_gif(path: pathlib.Path, frames: list[np.ndarray], fps: float) -> None:
    """An animated GIF, looping, every frame on one palette of GIF_COLORS colours taken from up to
    16 frames spread over the video, without dithering (whose noise defeats the compression)."""
    from PIL import Image

    sample = np.concatenate(frames[:: max(1, len(frames) // 16)], axis=0)
    palette = Image.fromarray(sample).quantize(GIF_COLORS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    images = [Image.fromarray(frame).quantize(palette=palette, dither=Image.Dither.NONE) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000.0 / fps), loop=0)


def write_video(path: pathlib.Path, frames: list[np.ndarray], fps: float) -> None:
    import imageio.v2 as imageio

    if path.suffix == ".gif":
        write_gif(path, frames, fps)
    else:
        with warnings.catch_warnings():
            # imageio-ffmpeg starts ffmpeg with fork + exec, which JAX's fork warning cannot tell
            # from a fork that goes on running Python; the child runs no JAX code.
            warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
            imageio.mimwrite(path, frames, fps=fps, codec="libx264", quality=7, macro_block_size=2)


def write_html(path: pathlib.Path, env, played: Episodes) -> None:
    """brax's viewer of the first policy's episodes, one after another."""
    import types

    from brax.base import Transform
    from brax.io import html

    states = [
        types.SimpleNamespace(x=Transform(pos=pos, rot=rot))
        for positions, rotations in zip(played.body_pos, played.body_rot)
        for pos, rot in zip(positions, rotations)
    ]
    path.write_text(html.render(env.brax_env.sys, states))


def render(
    run_dir,
    out: str | pathlib.Path,
    seed: int | None = None,
    step: int | None = None,
    branch: str = "all",
    all_branches: bool = False,
    episodes: int = 1,
    deterministic: bool = True,
    fps: float | None = None,
    width: int | None = None,
    height: int | None = None,
    max_steps: int | None = None,
) -> dict:
    """Writes the video (or html) and returns what was drawn: frames, episode lengths and returns,
    and the file's size in bytes. `fps`, `width`, `height` (of one panel): the format's defaults
    (FORMAT_DEFAULTS) where None."""
    from pi_jax.config import POLICY_BRANCHES

    out = pathlib.Path(out)
    check_output(out)
    default_fps, default_width, default_height = FORMAT_DEFAULTS[out.suffix]
    fps, width, height = fps or default_fps, width or default_width, height or default_height
    if out.suffix != ".html":
        check_opengl()
    from pi_jax.evaluation.policy import check_branch, locate
    from pi_jax.run.directory import load_run_config

    config = load_run_config(locate(run_dir, step)[0])  # the cheap checks, before any compile
    seed = config.first_seed if seed is None else seed
    config.seed_index(seed)  # raises for a seed the run does not have
    check_branch(config.policy, branch)
    if all_branches and config.policy not in POLICY_BRANCHES:
        raise RenderError(
            f"--branches needs a policy with branches ({', '.join(POLICY_BRANCHES)}), not {config.policy!r}"
        )
    branches = ["all", *POLICY_BRANCHES[config.policy]] if all_branches else [branch]
    config, env, step, played = play(run_dir, seed, step, branches, episodes, deterministic)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = {
        "checkpoint_update": step,
        "episode_lengths": {p.label: [len(q) for q in p.qpos] for p in played},
        "returns": {p.label: [float(r.sum()) for r in p.rewards] for p in played},
    }
    if out.suffix == ".html":
        write_html(out, env, played[0])
        return {**result, "frames": sum(len(q) for q in played[0].qpos), "fps": None, "bytes": out.stat().st_size}
    dt = float(env.brax_env.dt)
    skip = frame_skip(dt, fps)
    title = f"{config.env} seed {seed}"  # the caption's first line: "hopper seed 1: pi: lstm alone"
    videos = [draw(env.brax_env.sys.mj_model, p, title, skip, width, height, max_steps) for p in played]
    frames = side_by_side(videos) if len(videos) > 1 else videos[0]
    write_video(out, frames, 1.0 / (dt * skip))
    shape = frames[0].shape
    return {
        **result,
        "frames": len(frames),
        "fps": 1.0 / (dt * skip),
        "frame_shape": shape,
        "bytes": out.stat().st_size,
    }


def main(argv: list[str] | None = None) -> int:
    pi_jax.setup()  # before jax starts: XLA's CPU flags, MuJoCo's GL backend, the stderr filter
    from pi_jax.config import BRANCH_CHOICES

    parser = argparse.ArgumentParser(prog="python -m pi_jax.render", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", help="a run directory, or one checkpoint step folder in it")
    parser.add_argument("--out", required=True, help="the file to write: .mp4, .gif or .html")
    parser.add_argument("--seed", type=int, help="which seed's policy (default: the run's first)")
    parser.add_argument("--step", type=int, help="checkpoint update to load (default: latest)")
    parser.add_argument(
        "--branch", default="all", choices=BRANCH_CHOICES, help="the whole policy (all) or one branch alone"
    )
    parser.add_argument(
        "--branches", action="store_true", help="a pi run: the whole policy and each branch alone, side by side"
    )
    parser.add_argument("--episodes", type=int, default=1, help="episodes, one after another (default 1)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--deterministic", dest="deterministic", action="store_true", default=True, help="act with the mean (default)"
    )
    mode.add_argument("--stochastic", dest="deterministic", action="store_false", help="sample actions")
    parser.add_argument(
        "--fps", type=float, help="about this many frames per second, real time (default: 15 for .gif, else 30)"
    )
    parser.add_argument("--max-steps", type=int, help="draw at most this many steps of each episode (default: all)")
    parser.add_argument("--width", type=int, help="a panel's width in pixels (default: 320 for .gif, else 480)")
    parser.add_argument("--height", type=int, help="a panel's height in pixels (default: 240 for .gif, else 360)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        exit_with_error(parser, f"--episodes must be at least 1, got {args.episodes}")
    if args.max_steps is not None and args.max_steps < 1:
        exit_with_error(parser, f"--max-steps must be at least 1, got {args.max_steps}")
    if (args.fps is not None and args.fps <= 0) or any(n is not None and n < 16 for n in (args.width, args.height)):
        exit_with_error(parser, "--fps must be positive and --width, --height at least 16 pixels")
    if args.branches and args.branch != "all":
        exit_with_error(parser, "--branches draws every branch; leave out --branch")
    try:
        result = render(
            args.run_dir,
            args.out,
            seed=args.seed,
            step=args.step,
            branch=args.branch,
            all_branches=args.branches,
            episodes=args.episodes,
            deterministic=args.deterministic,
            fps=args.fps,
            width=args.width,
            height=args.height,
            max_steps=args.max_steps,
        )
    except UserError as error:
        exit_with_error(parser, error)
    for label, returns in result["returns"].items():
        lengths = result["episode_lengths"][label]
        print(f"{label}: " + ", ".join(f"return {r:.1f} over {n} steps" for r, n in zip(returns, lengths)))
    size = f"{result['bytes'] / 1e6:.1f} MB" if result["bytes"] >= 1e5 else f"{result['bytes'] / 1e3:.0f} kB"
    shape = f", {result['frame_shape'][1]} x {result['frame_shape'][0]} pixels" if "frame_shape" in result else ""
    frames, update = result["frames"], result["checkpoint_update"]
    print(f"written {args.out} ({size}): {frames} frames{shape}, checkpoint update {update}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
