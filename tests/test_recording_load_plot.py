"""A recording read back for a notebook (``armlab.recording.load``) and plotted
(``armlab plot``): arrays of the right shapes and dtypes, in SI, stamps to the
nanosecond; the figure's lines are the recording's samples in degrees and mm.

Recordings are written with the real writer (:class:`armlab.recording.Recording`) on a
clock the test turns, so every stamp and value is known before it is read back.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from armlab import load_robot
from armlab.errors import InputError
from armlab.recording import Recorded, Recording, RecordingError, load
from armlab_testutils import run_cli
from recording_testutils import read_back

EPOCH = 1_765_000_000_123_456_789          # ns; not a round number, so no digit hides
T_COMMANDED = [0.0, 0.010, 0.020, 0.020, 0.5, 1.25]        # s on the arm's clock
T_MEASURED = [0.001, 0.0111, 0.0201, 0.7, 1.3]


class TurnedClock:
    """A clock that says what the test set."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def scara_q(rng: np.random.Generator, k: int) -> np.ndarray:
    robot = load_robot("scara")
    return rng.uniform(robot.lower, robot.upper, size=(k, robot.n))


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory
            ) -> Iterator[tuple[Path, dict[str, np.ndarray]]]:
    """A SCARA recording: commanded and measured samples (one measured joint unread,
    NaN), and the arrays written."""
    path = tmp_path_factory.mktemp("rec") / "scara"
    rng = np.random.default_rng(5)
    qc, qm = scara_q(rng, len(T_COMMANDED)), scara_q(rng, len(T_MEASURED))
    qm[2, 1] = np.nan
    clock = TurnedClock()
    with Recording(path, load_robot("scara"), clock=clock, epoch_ns=EPOCH) as rec:
        for t, q in zip(T_COMMANDED, qc, strict=True):
            rec.commanded(t, q)
        for t, q in zip(T_MEASURED, qm, strict=True):
            rec.measured(t, q)
    yield path, {"qc": qc, "qm": qm}


def stamps(times: list[float]) -> np.ndarray:
    return np.array([EPOCH + round(t * 1e9) for t in times], dtype=np.int64)


def test_load_gives_a_notebook_arrays_in_si_with_exact_stamps(
        written: tuple[Path, dict[str, np.ndarray]]) -> None:
    path, q = written
    r = read_back(path)
    assert (r.robot, r.joints, r.n) == ("scara", ("theta1", "theta2", "l5", "theta3"), 4)
    assert r.prismatic == (False, False, True, False)       # l5 is a length, from the URDF
    assert r.start_ns == EPOCH                               # the URDF, at the start
    for samples, times, values in ((r.commanded, T_COMMANDED, q["qc"]),
                                   (r.measured, T_MEASURED, q["qm"])):
        n = len(times)
        assert len(samples) == n
        assert samples.stamp_ns.shape == (n,) and samples.stamp_ns.dtype == np.int64
        assert samples.t.shape == (n,) and samples.t.dtype == np.float64
        assert samples.q.shape == (n, 4) and samples.q.dtype == np.float64
        np.testing.assert_array_equal(samples.stamp_ns, stamps(times))
        np.testing.assert_array_equal(samples.t, (stamps(times) - EPOCH) / 1e9)
        np.testing.assert_array_equal(samples.q, values)     # rad and m, bit for bit
    assert np.isnan(r.measured.q[2, 1]) and np.isfinite(np.delete(r.measured.q, 2, 0)).all()
    assert "<robot" in r.urdf and r.custom["armlab.joints"] == "theta1,theta2,l5,theta3"


def test_load_refuses_what_is_no_closed_recording(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="no such recording directory"):
        load(tmp_path / "absent")
    (tmp_path / "plain").mkdir()
    with pytest.raises(RecordingError, match="not a rosbag2 directory, or a recording "
                       "that was never closed"):
        load(tmp_path / "plain")
    rec = Recording(tmp_path / "open", load_robot("scara"), clock=TurnedClock(),
                    epoch_ns=EPOCH)
    try:
        rec.commanded(0.0, load_robot("scara").home)
        with pytest.raises(RecordingError, match="never closed"):
            load(tmp_path / "open")
    finally:
        rec.close()
    assert len(read_back(tmp_path / "open").commanded) == 1       # closed: readable


# --------------------------------------------------------------------------------------
# the figure
# --------------------------------------------------------------------------------------

def lines_of(ax: object) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    return {line.get_label(): (np.asarray(line.get_xdata(), dtype=float),
                               np.asarray(line.get_ydata(), dtype=float))
            for line in ax.get_lines()}                      # type: ignore[attr-defined]


def test_the_figure_draws_each_joint_commanded_against_measured_in_user_units(
        written: tuple[Path, dict[str, np.ndarray]]) -> None:
    pytest.importorskip("matplotlib", reason="the plots need matplotlib")
    from armlab.recording.plots import recording_figure
    path, q = written
    r = read_back(path)
    fig = recording_figure(r)
    axes = fig.axes
    assert [ax.get_ylabel() for ax in axes] == ["theta1 (deg)", "theta2 (deg)", "l5 (mm)",
                                                "theta3 (deg)"]
    for j, ax in enumerate(axes):
        scale = 1000.0 if j == 2 else 180.0 / np.pi            # mm, degrees
        lines = lines_of(ax)
        np.testing.assert_allclose(lines["commanded"][0], r.commanded.t, rtol=0, atol=0)
        np.testing.assert_allclose(lines["commanded"][1], q["qc"][:, j] * scale, rtol=1e-14)
        np.testing.assert_allclose(lines["measured"][0], r.measured.t, rtol=0, atol=0)
        np.testing.assert_allclose(lines["measured"][1], q["qm"][:, j] * scale, rtol=1e-14)
    assert np.isnan(lines_of(axes[1])["measured"][1][2])     # unread: a gap in the line


def test_the_figure_shows_the_joints_asked_for_and_names_an_unknown_one(
        written: tuple[Path, dict[str, np.ndarray]]) -> None:
    pytest.importorskip("matplotlib", reason="the plots need matplotlib")
    from armlab.recording.plots import recording_figure
    r = read_back(written[0])
    fig = recording_figure(r, joints=["l5", "theta1"])
    assert [ax.get_ylabel() for ax in fig.axes] == ["l5 (mm)", "theta1 (deg)"]
    np.testing.assert_allclose(lines_of(fig.axes[0])["commanded"][1],
                               written[1]["qc"][:, 2] * 1000.0, rtol=1e-14)
    with pytest.raises(InputError, match=r"no joint 'theta9' in the recording; its joints: "
                       r"theta1, theta2, l5, theta3"):
        recording_figure(r, joints=["theta9"])


def test_an_empty_recording_has_nothing_to_plot(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib", reason="the plots need matplotlib")
    from armlab.recording.plots import recording_figure
    Recording(tmp_path / "empty", load_robot("puma"), clock=TurnedClock()).close()
    r: Recorded = read_back(tmp_path / "empty")
    with pytest.raises(RecordingError, match="no joint samples to plot"):
        recording_figure(r)


def test_armlab_plot_writes_the_image_beside_the_recording(
        capsys: pytest.CaptureFixture[str], written: tuple[Path, dict[str, np.ndarray]],
        tmp_path: Path) -> None:
    pytest.importorskip("matplotlib", reason="the plots need matplotlib")
    path = written[0]
    code, out, err = run_cli(capsys, "plot", str(path))
    assert (code, err) == (0, ""), err
    image = Path(f"{path}.png")
    assert out == (f"plotted {path} to {image}: theta1, theta2, l5, theta3, 6 commanded "
                   "and 5 measured samples\n")
    assert image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    svg = tmp_path / "two.svg"
    code, out, err = run_cli(capsys, "plot", str(path), "-o", str(svg), "--joints", "l5",
                             "--json")
    assert code == 0 and '"joints": [\n    "l5"\n  ]' in out
    assert svg.read_text().lstrip().startswith("<?xml")


@pytest.mark.parametrize("case", ["absent", "plain", "empty", "joint", "format"])
def test_armlab_plot_refuses_in_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                         case: str,
                                         written: tuple[Path, dict[str, np.ndarray]]) -> None:
    pytest.importorskip("matplotlib", reason="the plots need matplotlib")
    (tmp_path / "plain").mkdir()
    Recording(tmp_path / "empty", load_robot("puma"), clock=TurnedClock()).close()
    argv, said = {
        "absent": ([str(tmp_path / "absent")], "no such recording directory"),
        "plain": ([str(tmp_path / "plain")], "no metadata.yaml"),
        "empty": ([str(tmp_path / "empty")], "no joint samples to plot"),
        "joint": ([str(written[0]), "--joints", "l6"], "no joint 'l6' in the recording"),
        "format": ([str(written[0]), "-o", str(tmp_path / "x.jpg")], "use one of .png"),
    }[case]
    code, out, err = run_cli(capsys, "plot", *argv)
    assert (code, out) == (2, ""), err
    assert err.startswith("armlab: error: ") and err.count("\n") == 1 and said in err, err
    assert not list(tmp_path.glob("*.png"))
