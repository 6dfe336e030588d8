"""Animation (GIF through Pillow) and the extended-XYZ trajectory."""


import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from bumpyline import Scenario, cli, simulate
from bumpyline.animate import animate, animate_run, animation_scenario, have_ffmpeg, write_xyz
from bumpyline.scenario import ParameterError

BASE = Scenario(phi=2.25, sin_theta=0.08, line_balls=6, integrator="hybrid")


def test_one_window_per_frame_regular_in_time():
    sc = animation_scenario(BASE, fps=25, slow=2)
    assert sc.window == round(1 / 50 / BASE.timestep)
    run = simulate(sc, progress=False)
    d = run.windows["duration"][:-1]
    np.testing.assert_allclose(d, sc.window * sc.timestep, rtol=1e-9)
    np.testing.assert_allclose(np.diff(run.windows["t"][:-1]), d[1:], rtol=1e-6)


@pytest.mark.parametrize("kw", [{"fps": 0}, {"slow": -1}, {"fps": float("nan")}])
def test_bad_rates_are_refused(kw):
    with pytest.raises(ParameterError):
        animation_scenario(BASE, **kw)


def test_gif_has_the_frames(tmp_path):
    from PIL import Image

    info = animate(Scenario(phi=2.25, sin_theta=0.08, line_balls=8, integrator="hybrid"),
                   tmp_path / "ball.gif", max_frames=8, progress=False)
    assert info["frames"] == 8 and info["slow"] == pytest.approx(1.0, rel=0.01)
    with Image.open(tmp_path / "ball.gif") as im:
        assert im.n_frames == 8
        assert im.info["duration"] == 40
        first = np.asarray(im.convert("RGB"))
        im.seek(7)
        last = np.asarray(im.convert("RGB"))
    assert first.shape[1] == 640
    assert np.any(first != last)       # the scene moves


def test_slowed_animation_shows_more_frames_per_simulated_second(tmp_path):
    a = animate(BASE, tmp_path / "a.gif", slow=1, max_frames=1000, progress=False)
    b = animate(BASE, tmp_path / "b.gif", slow=3, max_frames=1000, progress=False)
    assert b["frames"] == pytest.approx(3 * a["frames"], rel=0.1)
    assert b["slow"] == pytest.approx(3.0, rel=0.01)


def test_mp4_without_ffmpeg_is_a_clear_error(tmp_path, monkeypatch):
    from bumpyline import animate as A

    monkeypatch.setattr(A, "ffmpeg_exe", lambda: None)     # neither on PATH nor imageio-ffmpeg
    run = simulate(animation_scenario(BASE), progress=False)
    with pytest.raises(ParameterError, match="ffmpeg"):
        animate_run(run, tmp_path / "ball.mp4")
    with pytest.raises(ParameterError, match="ffmpeg"):
        animate_run(run, tmp_path / "ball.gif", mp4=True)


@pytest.mark.skipif(not have_ffmpeg(), reason="ffmpeg absent")
def test_mp4_with_ffmpeg(tmp_path):  # pragma: no cover - depends on the machine
    run = simulate(animation_scenario(BASE), progress=False)
    info = animate_run(run, tmp_path / "ball.gif", mp4=True, max_frames=5)
    assert (tmp_path / "ball.mp4").stat().st_size > 0 and len(info["files"]) == 2


def _read_xyz(path):
    frames = []
    with open(path) as fh:
        lines = fh.read().splitlines()
    i = 0
    while i < len(lines):
        n = int(lines[i])
        header = lines[i + 1]
        atoms = [ln.split() for ln in lines[i + 2:i + 2 + n]]
        frames.append((header, atoms))
        i += 2 + n
    return frames


def test_xyz_trajectory_round_trip(tmp_path):
    run = simulate(Scenario(phi=2.25, sin_theta=0.08, line_balls=5, integrator="hybrid",
                            window=2000), progress=False)
    n = write_xyz(run, tmp_path / "run.xyz")
    frames = _read_xyz(tmp_path / "run.xyz")
    assert n == len(frames) == len(run.windows)
    counts = {len(a) for _, a in frames}
    assert len(counts) == 1                      # the same atoms in every frame
    header, atoms = frames[3]
    assert "Properties=type:S:1:pos:R:3:radius:R:1:orientation:R:4:velo:R:3:omega:R:3 " in header
    assert 'pbc="F F F"' in header and "Time=" in header
    ball = [a for a in atoms if a[0] == "B"]
    lines = [a for a in atoms if a[0] == "L"]
    assert len(ball) == 1 and len(lines) >= 5
    w = run.windows[3]
    b = [float(x) for x in ball[0][1:]]
    assert b[0] == pytest.approx(w["x"]) and b[1] == pytest.approx(w["y"])
    assert b[3] == pytest.approx(run.scenario.R)
    q = np.array(b[4:8])
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert 2 * np.arctan2(q[2], q[3]) == pytest.approx(
        (w["angle"] + np.pi) % (2 * np.pi) - np.pi, abs=1e-6)
    assert b[8] == pytest.approx(w["vx"]) and b[13] == pytest.approx(w["omega"])
    assert all(float(a[2]) == 0.0 and float(a[4]) == pytest.approx(run.scenario.r) for a in lines)
    assert float(header.split("Time=")[1].split()[0]) == pytest.approx(w["t"])


def test_xyz_every_and_max_frames(tmp_path):
    run = simulate(Scenario(phi=2.25, sin_theta=0.08, line_balls=5, integrator="hybrid",
                            window=2000), progress=False)
    assert write_xyz(run, tmp_path / "a.xyz", every=2) == len(run.windows[::2])
    assert write_xyz(run, tmp_path / "b.xyz", max_frames=3) == 3
    with pytest.raises(ParameterError):
        write_xyz(run, tmp_path / "c.xyz", every=0)


def test_animate_command(tmp_path, capsys):
    out = tmp_path / "ball.gif"
    rc = cli.main(["animate", "--phi", "2.25", "--sin-theta", "0.08", "--line-balls", "3",
                   "--out", str(out), "--slow", "2", "--no-progress"])
    assert rc == 0 and out.exists()
    assert "frames at 25 fps" in capsys.readouterr().out


@pytest.mark.parametrize("extra, message", [
    (["--out", "ball.txt"], ".gif or .mp4"),
    (["--out", "ball.gif", "--fps", "0"], "--fps"),
    (["--out", "ball.gif", "--slow", "-2"], "--slow"),
    (["--out", "ball.gif", "--phi", "-1"], "'phi'"),
    (["--out", "ball.gif", "--window", "10"], "window"),
    (["--out", "ball.gif", "--max-frames", "0"], "--max-frames"),
    # frames closer than a timestep, or a rate no file holds: refused before the run (they
    # used to draw one frame per step, hundreds of thousands, holding each in memory)
    (["--out", "ball.gif", "--fps", "1e9"], "'fps'"),
    (["--out", "ball.gif", "--slow", "1e300"], "less than the timestep"),
    (["--out", "ball.gif", "--slow", "1e-300"], "longer than the run's max_time"),
    # more frames than MAX_FRAMES without --max-frames: refused before drawing any
    (["--out", "ball.gif", "--slow", "3000", "--line-balls", "3"], "more than 5000"),
])
def test_animate_bad_input_is_one_line_and_exit_2(extra, message, tmp_path, capsys):
    argv = ["animate"] + [str(tmp_path / a) if a.startswith("ball.") else a for a in extra]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_max_frames_simulates_only_what_is_shown(tmp_path):
    info = animate(Scenario(phi=2.25, sin_theta=0.08, line_balls=200, integrator="hybrid"),
                   tmp_path / "a.gif", max_frames=10)
    assert info["frames"] == 10
    run = info["run"]
    assert run.termination == "max_time" and run.simulated_time < 12 / 25
