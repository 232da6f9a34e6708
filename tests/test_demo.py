"""The arc demo video: decodes, right frame count and size, the arm moves, no
half-written file on failure."""

import subprocess
import sys

import imageio_ffmpeg
import numpy as np
import pytest

from rnmujoco.params import default_params


def read_video(path):
    """Decode an MP4 with the ffmpeg of imageio-ffmpeg: (frames, metadata). (mediapy's reader
    cannot parse the stream header this ffmpeg 9 prints; its writer works.)"""
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen])
    return frames, meta


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "arc.mp4"
    r = subprocess.run([sys.executable, "-m", "rnmujoco.cli", "demo", "--duration", "2", "--fps", "10",
                        "--width", "320", "--height", "240", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return out, r.stdout


def test_video_decodes_with_expected_frames_and_size(video):
    out, stdout = video
    frames, meta = read_video(out)
    assert frames.shape == (21, 240, 320, 3)
    assert meta["codec"] == "h264" and meta["fps"] == 10.0
    assert f"wrote {out}" in stdout and "tracking error AC rms" in stdout
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_demo_video_reads_back_with_mediapy(video):
    """mediapy 1.2 passes -vsync, which the bundled ffmpeg 9 rejects; rnmujoco's shim
    translates it, so both rnmujoco.render.read_video and mediapy.read_video work."""
    import mediapy

    from rnmujoco.render import read_video as rn_read
    from rnmujoco.render import setup_mediapy
    frames = rn_read(video[0])
    assert frames.shape == (21, 240, 320, 3)
    setup_mediapy()
    again = mediapy.read_video(str(video[0]))
    assert again.shape == frames.shape and again.metadata.fps == 10.0
    ref, _ = read_video(video[0])
    assert np.array_equal(np.asarray(again), ref)


def test_successive_frames_differ_where_the_arm_moves(video):
    frames = read_video(video[0])[0].astype(int)
    arm = frames[:, 60:, 80:]  # below/right of the overlay box: arm, arc and trace
    changed = [(np.abs(arm[k + 1] - arm[k]).sum(axis=-1) > 30).sum() for k in range(len(arm) - 1)]
    assert all(c > 0 for c in changed[5:]), changed


def test_small_video_of_one_second(tmp_path):
    out = tmp_path / "small.mp4"
    r = subprocess.run([sys.executable, "-m", "rnmujoco.cli", "demo", "--duration", "1",
                        "--width", "160", "--height", "120", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert read_video(out)[0].shape == (31, 120, 160, 3)


def test_failed_encode_leaves_no_file(tmp_path, monkeypatch):
    from rnmujoco import render
    calls = {"n": 0}
    real = render.overlay

    def failing(img, lines):
        calls["n"] += 1
        if calls["n"] == 4:
            raise RuntimeError("encoder died")
        return real(img, lines)

    monkeypatch.setattr(render, "overlay", failing)
    out = tmp_path / "x.mp4"
    with pytest.raises(RuntimeError, match="encoder died"):
        render.run_demo(default_params(), ["pid"], 500.0, out, 160, 120, 10.0, 1.0, jobs=1)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_worker_processes_render_the_same_frames_as_one_process(tmp_path):
    """Frames rendered by two spawned workers, each with its own EGL context, equal the frames
    rendered in this process (the simulation runs once, first)."""
    from rnmujoco import render
    p = default_params()
    a, b = tmp_path / "one.mp4", tmp_path / "two.mp4"
    render.run_demo(p, ["pid", "adrc"], 500.0, a, 160, 120, 10.0, 1.0, jobs=1)
    render.run_demo(p, ["pid", "adrc"], 500.0, b, 160, 120, 10.0, 1.0, jobs=2)
    fa, fb = read_video(a)[0], read_video(b)[0]
    assert fa.shape == fb.shape == (11, 120, 160, 3)
    assert np.array_equal(fa, fb)


def test_fast_quality_drops_the_shadows(tmp_path):
    from rnmujoco import render
    p = default_params()
    full, fast = tmp_path / "full.mp4", tmp_path / "fast.mp4"
    render.run_demo(p, ["pid"], 500.0, full, 320, 240, 10.0, 0.0, jobs=1, quality="full")
    render.run_demo(p, ["pid"], 500.0, fast, 320, 240, 10.0, 0.0, jobs=1, quality="fast")
    a = read_video(full)[0][0].astype(int)
    b = read_video(fast)[0][0].astype(int)
    shadow = (slice(160, 172), slice(120, 180))   # the deck where the head's shadow falls
    assert a[shadow].mean() < b[shadow].mean() - 15


def test_a_stored_state_renders_like_the_live_simulation(params=None):
    """Frames rendered later from a stored joint state (what the worker processes do) equal
    the frame of the live simulation's MjData: cameras, lights and cylinders included."""
    import mujoco

    from rnmujoco.physics.plant import ArmPlant
    from rnmujoco.render import ArmView
    plant = ArmPlant(default_params(), 500.0)
    for _ in range(200):
        plant.step([30.0, -20.0])
    live = ArmView(plant.m, 160, 120, np.zeros((2, 2)))
    stored = ArmView(plant.m, 160, 120, np.zeros((2, 2)))
    a = live.frame(plant.d)
    b = stored.frame_at(mujoco.MjData(plant.m), plant.d.qpos.copy(), live.trace)
    live.close()
    stored.close()
    assert np.array_equal(a, b)
