"""vppwalker.plots: each figure renders headless from a real short walk to a PNG of the
expected pixel size; the animation has the expected number of frames."""

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")
imageio = pytest.importorskip("imageio.v2")

import vppwalker  # noqa: E402
from vppwalker import plots  # noqa: E402

# One pytest-xdist worker for the module, so that the walk of its fixture is simulated once.
pytestmark = pytest.mark.xdist_group("plots-walk")

RESULTS = Path(__file__).resolve().parents[2] / "results"
DPI = 100


@pytest.fixture(scope="module")
def traj():
    t = vppwalker.simulate(seconds=12)
    assert not t.summary["fell"]
    return t


def _png(path, fig):
    w, h = (fig.get_size_inches() * DPI).round().astype(int)
    plots.save(fig, path, dpi=DPI)
    assert path.stat().st_size > 0
    img = imageio.imread(path)
    assert img.shape[:2] == (h, w)
    # Not a blank canvas: some pixels differ from the background.
    assert (img[..., :3] != img[0, 0, :3]).any()
    return img


def test_ip_plot(traj, tmp_path):
    fig = plots.ip_plot(traj)
    assert "R² = " in fig.axes[0].get_title()
    _png(tmp_path / "fig2.png", fig)


def test_ip_plot_on_given_axes(traj, tmp_path):
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(6, 3))
    assert plots.ip_plot(traj, ax=b) is fig
    assert b.get_title().startswith("GRF") and not a.get_title()
    _png(tmp_path / "two.png", fig)


def test_stance_plot(traj, tmp_path):
    i0, i1 = plots.last_stance(traj, leg=1)
    assert 0 < i0 < i1 < len(traj.time)
    assert traj.grf[(i0 + i1) // 2, 3] > 1.0  # the right foot is loaded mid-stance
    fig = plots.stance_plot(traj)
    assert len(fig.axes) == 4
    _png(tmp_path / "fig3.png", fig)


def test_fig4_from_csv(tmp_path):
    fig = plots.fig4(RESULTS / "fig4_sample.csv", default=(0.87, 0.43, 0.03))
    n = sum(1 for _ in open(RESULTS / "fig4_sample.csv")) - 1
    dots = fig.axes[0].lines[0]
    assert len(dots.get_xdata()) == n
    _png(tmp_path / "fig4.png", fig)


def test_fig4_skips_the_nan_rows_of_unmeasured_gaits(tmp_path):
    src = (RESULTS / "fig4_sample.csv").read_text().splitlines()
    header = src[0].split(",")
    nan_row = ",".join("NaN" for _ in header)
    csv_path = tmp_path / "with_nan.csv"
    csv_path.write_text("\n".join(src + [nan_row]) + "\n")
    r2, cf, sd, _ = plots._fig4_data(csv_path)
    assert len(r2) == len(src) - 1 and np.isfinite(r2).all() and np.isfinite(sd).all()
    _png(tmp_path / "fig4.png", plots.fig4(csv_path))


def test_fig4_from_summary_json(tmp_path):
    summary = {
        "fig4": [
            {"run": "min_r2", "generation": 0, "index": 0, "r2": -50.0, "collision_fraction": 0.7, "speed_mps": 1.2, "max_stepdown_m": 0.02},
            {"run": "max_r2", "generation": 1, "index": 3, "r2": 0.9, "collision_fraction": 0.5, "speed_mps": 1.25, "max_stepdown_m": 0.04},
        ],
        "table": [{"gait": "default", "metrics": {"r2": 0.87, "collision_fraction": 0.43}, "max_stepdown_m": 0.03, "params": {}}],
    }
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    fig = plots.fig4(tmp_path)  # the reproduce directory
    default = fig.axes[1].lines[1]
    assert list(default.get_xdata()) == [0.87] and list(default.get_ydata()) == [0.43]
    _png(tmp_path / "fig4.png", fig)


def test_skeleton_matches_recorded_points(traj):
    for i in (0, 3500, len(traj.time) - 1):
        p = plots.skeleton(traj, i)
        np.testing.assert_allclose(p["hip"], traj.hip[i], atol=1e-9)
        np.testing.assert_allclose(p["heel_r"], traj.contact_pos[i, 4:6], atol=1e-9)
        np.testing.assert_allclose(p["ball_r"], traj.contact_pos[i, 6:8], atol=1e-9)


def test_animate_frame_count(traj, tmp_path):
    fps, seconds = 10, 1.5
    written = plots.animate(traj, tmp_path / "gait.gif", fps=fps, seconds=seconds, size=(240, 180))
    assert written[0] == tmp_path / "gait.gif"
    frames = imageio.mimread(written[0])
    assert len(frames) == round(fps * seconds) + 1
    assert frames[0].shape[:2] == (180, 240)
    assert not np.array_equal(frames[0], frames[-1])  # the walker moves


def test_animate_writes_an_mp4_with_the_same_frames(traj, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    fps, seconds = 10, 1.0
    written = plots.animate(traj, tmp_path / "gait.gif", fps=fps, seconds=seconds, size=(240, 180))
    assert [p.name for p in written] == ["gait.gif", "gait.mp4"]
    reader = imageio.get_reader(written[1], format="FFMPEG")
    try:
        assert reader.get_meta_data()["fps"] == fps
        frames = [f for f in reader]
    finally:
        reader.close()
    assert len(frames) == round(fps * seconds) + 1
    # Same size as the GIF (H.264 wants even sizes; 240 x 180 is).
    assert frames[0].shape[:2] == (180, 240)


LOG_OLD = ("generation,evaluations,sigma,gen_best_cost,gen_best_stage,gen_best_r2,gen_best_speed_mps,"
           "best_cost,best_r2,best_speed_mps,fell,unsteady,steady,wall_s\n")


def test_convergence_plot_of_a_run_directory_old_and_new_logs(tmp_path):
    new = tmp_path / "new"
    new.mkdir()
    rows = ["0,4,0.02,1999,Unsteady,,,1999,,,2,2,0,2341.4,,4.3",
            "1,8,0.019,0.3,Steady,0.85,1.2,0.3,0.85,1.2,1,1,2,1000.2,0.8,8.9",
            "2,12,0.018,-250.5,Steady,-250.5,1.3,-250.5,-250.5,1.3,0,1,3,-3.1,-3.0,13.1"]
    header = LOG_OLD.replace(",wall_s", ",gen_median_cost,gen_median_r2,wall_s")
    (new / "log.csv").write_text(header + "\n".join(rows) + "\n")
    fig = plots.convergence(new)
    assert len(fig.axes) == 4  # cost, R², σ and its twin for the candidate counts
    assert any(line.get_label() == "generation median" for line in fig.axes[0].lines)
    old = tmp_path / "old"
    old.mkdir()
    (old / "log.csv").write_text(LOG_OLD + "0,4,0.02,1999,Unsteady,,,1999,,,2,2,0,4.3\n")
    assert not any(line.get_label() == "generation median" for line in plots.convergence(old).axes[0].lines)
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "log.csv").write_text(LOG_OLD)
    with pytest.raises(ValueError, match="no generations"):
        plots.convergence(tmp_path / "empty")


def test_figures_cli_draws_a_run_directory(tmp_path):
    import subprocess
    import sys

    (tmp_path / "log.csv").write_text(LOG_OLD + "0,4,0.02,1999,Unsteady,,,1999,,,2,2,0,4.3\n")
    done = subprocess.run([sys.executable, "-m", "vppwalker.figures", str(tmp_path)], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "convergence.png").stat().st_size > 0
    assert done.stdout.strip().endswith("convergence.png")
