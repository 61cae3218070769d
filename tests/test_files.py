"""Files: output paths checked before the work, every write whole or not at all (issue 10)."""

import errno
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest

import ffn.files
from ffn.errors import ConfigurationError, FileError, ParameterError
from ffn.files import atomic_write, atomic_write_text, check_output, save_figure
from ffn.ident import load_estimates, load_model, save_model
from ffn.records import ArmModel, Trajectory
from ffn.sim import true_estimates
from ffn.timing import Timing
from ffn.viz.scene import ReplayRun
from ffn.viz.store import FORMAT, load_runs, save_runs, saved_robot

# -- the checker ------------------------------------------------------------------------


def test_a_good_output_path_passes_and_nothing_is_created(tmp_path):
    deep = tmp_path / "a" / "b" / "out.json"
    assert check_output(deep, what="--json") == deep
    assert check_output(tmp_path / "plots", kind="folder") == tmp_path / "plots"
    assert list(tmp_path.iterdir()) == []  # no folder made, no probe left


@pytest.mark.parametrize(
    ("make", "kind", "words"),
    [
        (lambda p: p.mkdir() or p, "file", "is a folder; give a file name"),
        (lambda p: p.write_text("") or p, "folder", "is a file, not a folder"),
        (lambda p: p.write_text("") or p / "x.json", "file", "is a file, not a folder"),
        (lambda p: p.write_text("") or p / "sub" / "x.json", "file", "is a file, not a folder"),
        (lambda p: Path(os.devnull), "file", "is not a regular file"),
    ],
)
def test_a_bad_output_path_is_one_line_naming_it(tmp_path, make, kind, words):
    path = make(tmp_path / "thing")
    with pytest.raises(FileError, match=words) as err:
        check_output(path, kind=kind, what="--json")
    text = str(err.value)
    assert text.startswith("--json ") and str(path) in text and "\n" not in text


def test_an_unwritable_folder_is_found_by_trying(tmp_path, monkeypatch):
    # root ignores permission bits, so the refusal is simulated where the probe is made
    def refuse(**kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(ffn.files.tempfile, "mkstemp", refuse)
    with pytest.raises(FileError, match=r"cannot be written: .*: Permission denied"):
        check_output(tmp_path / "out.json", what="--out")


def test_a_read_only_file_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "old.json"
    path.write_text("{}")
    monkeypatch.setattr(ffn.files.os, "access", lambda p, mode: False)
    with pytest.raises(FileError, match=r"old\.json is read-only"):
        check_output(path)


# -- atomic writes ----------------------------------------------------------------------


class _FullDisk(io.FileIO):
    """A file on a disk that fills after ``ROOM`` bytes."""

    ROOM = 64

    def write(self, data):
        room = self.ROOM - self.tell()
        if len(data) > room:
            super().write(bytes(data)[: max(room, 0)])
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(data)


@pytest.fixture
def full_disk(monkeypatch):
    """Every atomic write finds the disk full after 64 bytes."""
    real = os.fdopen

    def fdopen(fd, mode="r", *args, **kwargs):
        return _FullDisk(fd, "wb") if mode == "wb" else real(fd, mode, *args, **kwargs)

    monkeypatch.setattr(ffn.files.os, "fdopen", fdopen)


def _left(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_a_write_replaces_the_file_whole_with_usual_permissions(tmp_path):
    path = atomic_write_text(tmp_path / "sub" / "a.txt", "hello\n")
    assert path.read_text() == "hello\n" and _left(path.parent) == ["a.txt"]
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_a_full_disk_leaves_no_partial_file_and_names_the_path(tmp_path, full_disk):
    path = tmp_path / "a.json"
    with pytest.raises(FileError, match=r"cannot write .*a\.json: No space left on device"):
        atomic_write_text(path, "x" * 1000)
    assert _left(tmp_path) == []


def test_a_failed_write_keeps_the_old_file(tmp_path, full_disk):
    path = tmp_path / "a.json"
    path.write_text("old")
    with pytest.raises(FileError):
        atomic_write_text(path, "new" * 1000)
    assert path.read_text() == "old" and _left(tmp_path) == ["a.json"]


def test_a_failed_rename_and_a_failed_render_leave_nothing(tmp_path, monkeypatch):
    def no_rename(src, dst):
        raise OSError(errno.EROFS, "Read-only file system")

    with monkeypatch.context() as m:
        m.setattr(ffn.files.os, "replace", no_rename)
        with pytest.raises(FileError, match="Read-only file system"):
            atomic_write_text(tmp_path / "a.txt", "x")
    assert _left(tmp_path) == []

    def broken(f):
        f.write(b"half")
        raise ValueError("the renderer failed")

    with pytest.raises(ValueError, match="the renderer failed"):  # not an OS error: unchanged
        atomic_write(tmp_path / "b.png", broken)

    def interrupted(f):
        f.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(tmp_path / "c.png", interrupted)
    assert _left(tmp_path) == []


def test_a_figure_is_saved_whole_or_not_at_all(tmp_path, full_disk):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure()
    try:
        with pytest.raises(FileError, match=r"fig\.png: No space left"):
            save_figure(fig, tmp_path / "fig.png", dpi=50)
    finally:
        plt.close(fig)
    assert _left(tmp_path) == []


def _trajectory(n: int, samples: int = 5) -> Trajectory:
    t = np.linspace(0.0, 0.004, samples)
    q = np.zeros((samples, n))
    return Trajectory(t, q, q, q, q, np.zeros((samples, 3)), np.zeros((samples, 3)))


@pytest.mark.parametrize("writer", ["model", "runs", "plots", "suite-plots"])
def test_every_writer_is_atomic(writer, tmp_path, full_disk, mk3s):
    """Each writer of the project, on a full disk: a FileError naming its file, no file."""
    if writer == "model":
        with pytest.raises(FileError, match=r"m\.json: No space"):
            save_model(tmp_path / "m.json", mk3s, true_estimates(mk3s))
    elif writer == "runs":
        runs = [ReplayRun("one", _trajectory(2), _trajectory(2))]
        with pytest.raises(FileError, match=r"r\.npz: No space"):
            save_runs(tmp_path / "r.npz", "mk3s", runs)
    elif writer == "plots":
        from ffn.demo import CaseResult, DemoResult, demo_push
        from ffn.plots import plot_demo

        case = CaseResult(1.0, 0.0, 0.0, _trajectory(2), _trajectory(2), 0.0, 0.0, 0.0, 0.0)
        result = DemoResult("mk3s", "ppi", "paper", "exact", demo_push(mk3s), [case])
        with pytest.raises(FileError, match=r"\.png: No space"):
            plot_demo(result, tmp_path / "plots")
        assert _left(tmp_path / "plots") == []
        return
    else:
        from ffn.bench import SuiteResult, Trace, plot_suite

        trace = Trace(np.arange(3.0), np.zeros(3), np.arange(3.0), np.zeros(3))
        key = ("mk3s", "paper", "tip-push", 1.0, 0.0, 0.0)
        result = SuiteResult((), None, 0.0, 1, True, ("paper",), {key: trace})
        with pytest.raises(FileError, match=r"bench_mk3s\.png: No space"):
            plot_suite(result, tmp_path)
    assert _left(tmp_path) == []


def test_the_demo_json_on_a_full_disk_is_one_line_and_no_file(
    tmp_path, full_disk, monkeypatch, capsys
):
    from ffn.cli import main

    monkeypatch.chdir(tmp_path)
    code = main(
        [
            "demo",
            "--servo-profile",
            "matched",
            "--exact",
            "--no-plots",
            "--law",
            "paper",
            "--json",
            "d.json",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err[-1] == "ffn: error: cannot write d.json: No space left on device"
    assert "Traceback" not in "\n".join(err) and _left(tmp_path) == []


# -- the model file -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def model_doc(tmp_path_factory, mk3s):
    path = tmp_path_factory.mktemp("model") / "m.json"
    arm = ArmModel(mk3s.servo, Timing(), true_estimates(mk3s), source="documented")
    save_model(path, mk3s, arm)
    return json.loads(path.read_text())


def _write(tmp_path: Path, doc: object) -> Path:
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))
    return path


def test_the_model_file_records_its_robot_and_comes_back(model_doc, tmp_path, mk3s):
    assert model_doc["robot"] == "mk3s" and model_doc["joints"] == mk3s.joint_names
    assert set(model_doc["documentation"]) == {"kp", "kv", "ktau", "ti", "monitor_scale"}
    back = load_model(_write(tmp_path, model_doc), mk3s)
    np.testing.assert_array_equal(back.servo.kp, mk3s.servo.kp)
    assert back.timing == Timing()


def test_a_ur5_model_is_refused_for_a_ur10(tmp_path):
    import ffn

    ur5, ur10 = ffn.load_robot("ur5"), ffn.load_robot("ur10")
    assert ur5.joint_names == ur10.joint_names  # the joints alone cannot tell them apart
    path = save_model(tmp_path / "ur5.json", ur5, true_estimates(ur5))
    with pytest.raises(ConfigurationError, match="for robot 'ur5', not 'ur10'"):
        load_estimates(path, ur10)


def _damaged(doc: dict, change) -> dict:
    doc = json.loads(json.dumps(doc))
    change(doc)
    return doc


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda d: d.update(gravity=[1, 2]), "'gravity' must be a table"),
        (lambda d: d.update(friction="none"), "'friction' must be a table"),
        (lambda d: d["friction"].update(viscous="1.0"), "friction.viscous must be a list of"),
        (lambda d: d["friction"].update(viscous=["1", "2"]), "friction.viscous must be a list"),
        (lambda d: d["friction"].update(viscous=[1.0]), "friction.viscous must have 2 values"),
        (lambda d: d["friction"].update(coulomb=[True, 1.0]), "friction.coulomb must be a list"),
        (lambda d: d["gravity"].update(a={"x": 1}), "gravity.a must be a list of numbers"),
        (lambda d: d["gravity"].update(b=[10**400, 0]), "gravity.b must be finite"),
        (lambda d: d["gravity"].update(parameters="a"), "gravity.parameters must be a list"),
        (lambda d: d["friction"].update(viscous=[-1.0, 0.0]), "viscous friction D must be >= 0"),
        (lambda d: d.pop("friction"), "missing key 'friction'"),
        (lambda d: d["servo"].update(kp="fast"), "servo.kp must be a list of numbers"),
        (lambda d: d["servo"].update(controller_period_s="1ms"), "servo.controller_period_s"),
        (lambda d: d["servo"].update(servo_period_s=3e-4), "whole multiple of the servo period"),
        (lambda d: d["servo"].update(reference_delay_periods=1.5), "whole number in 0..8"),
        (lambda d: d["servo"].update(monitor_sampling=1), "monitor_sampling must be a string"),
        (lambda d: d.update(servo=[]), "'servo' must be a table"),
        (lambda d: d["documentation"].update(kp=[1.0, 1.0]), "identified with documentation.kp"),
        (lambda d: d.update(monitor_scale=[1.0, 1.0]), "identified with monitor_scale"),
        (lambda d: d.update(format="ffn-identified-model/9"), "not an identified model"),
    ],
)
def test_a_damaged_model_file_names_the_key(model_doc, tmp_path, mk3s, change, words):
    path = _write(tmp_path, _damaged(model_doc, change))
    with pytest.raises(ConfigurationError, match=words) as err:
        load_model(path, mk3s)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b"\xff\xfe\x00binary", "not UTF-8 text"),
        (b"[1, 2, 3]", "not an identified model"),
        (b"{", "not JSON"),
        (b"[" * 100000, "not JSON"),
    ],
)
def test_a_file_that_is_no_model_is_refused(tmp_path, mk3s, content, words):
    path = tmp_path / "m.json"
    path.write_bytes(content)
    with pytest.raises(ConfigurationError, match=words):
        load_estimates(path, mk3s)


def test_a_model_file_of_the_first_format_is_still_read(model_doc, tmp_path, mk3s):
    doc = _damaged(model_doc, lambda d: [d.pop("servo"), d.pop("documentation")])
    doc["format"] = "ffn-identified-model/1"
    np.testing.assert_array_equal(
        load_estimates(_write(tmp_path, doc), mk3s).friction.viscous,
        true_estimates(mk3s).friction.viscous,
    )


def test_a_folder_given_as_a_model_is_a_file_error(tmp_path, mk3s):
    with pytest.raises(FileError, match="cannot read the model"):
        load_estimates(tmp_path, mk3s)


# -- saved runs ----------------------------------------------------------------------------


@pytest.fixture
def runs_file(tmp_path, mk3s):
    runs = [ReplayRun("one", _trajectory(2), _trajectory(2), None)]
    return save_runs(tmp_path / "r.npz", "mk3s", runs, joints=mk3s.joint_names)


def test_saved_runs_record_robot_joints_and_version(runs_file, mk3s):
    assert saved_robot(runs_file) == "mk3s"
    spec, runs = load_runs(runs_file, robot=mk3s)
    assert spec == "mk3s" and runs[0].realised.q.shape == (5, 2)
    with np.load(runs_file) as data:
        header = json.loads(str(data["header"]))
    assert header["format"] == FORMAT and header["joints"] == mk3s.joint_names


def test_saved_runs_of_another_robot_are_refused(runs_file, kr6):
    with pytest.raises(ParameterError, match="the runs are of joints"):
        load_runs(runs_file, robot=kr6)


def _npz(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


def _header(**change) -> np.ndarray:
    header = {
        "format": FORMAT,
        "robot": "mk3s",
        "runs": [{"label": "x", "force_frame": None, "has_ideal": False, "realised_stable": True}],
    }
    header.update(change)
    return np.array(json.dumps(header))


def _arrays(n: int = 2, samples: int = 4, **change) -> dict[str, np.ndarray]:
    out = {f"run0_realised_{k}": np.zeros((samples, n)) for k in ("q", "dq", "qd", "tau_monitor")}
    out |= {f"run0_realised_{k}": np.zeros((samples, 3)) for k in ("force", "tip")}
    out["run0_realised_t"] = np.arange(samples, dtype=float)
    return out | change


@pytest.mark.parametrize(
    ("arrays", "words"),
    [
        ({"header": np.array([1, 2])}, "bad header"),
        ({"header": np.array(json.dumps([1]))}, "bad header"),
        ({"header": _header(format="ffn-runs/99")}, "format 'ffn-runs/99'"),
        ({"header": _header(robot=3)}, "names no robot"),
        ({"header": _header(runs={"a": 1})}, "runs must be a list of tables"),
        ({"header": _header(runs=[{"label": "x"}])}, "run 1 of the header is damaged"),
        ({"header": _header()}, "no 'run0_realised_t'"),
        ({"header": _header(), **_arrays(run0_realised_q=np.zeros((3, 2)))}, "expected"),
        ({"header": _header(), **_arrays(run0_realised_t=np.arange(4.0)[::-1])}, "increasing"),
        ({"header": _header(), **_arrays(run0_realised_q=np.full((4, 2), "a"))}, "numbers"),
        ({"header": _header(), **_arrays(n=3)}, "has 3 joints"),
    ],
)
def test_a_damaged_runs_file_is_refused(tmp_path, mk3s, arrays, words):
    path = _npz(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ParameterError, match=words) as err:
        load_runs(path, robot=mk3s)
    assert "\n" not in str(err.value)


def test_runs_loading_never_unpickles_nor_suggests_it(tmp_path):
    pickled = _npz(tmp_path / "p.npz", header=np.array([{"format": FORMAT}], dtype=object))
    with pytest.raises(ParameterError, match="holds Python objects") as err:
        load_runs(pickled)
    one_array = tmp_path / "a.npy"
    np.save(one_array, np.zeros(3))
    with pytest.raises(ParameterError, match=r"not an \.npz archive") as err2:
        load_runs(one_array)
    raw_pickle = tmp_path / "r.npz"
    import pickle

    raw_pickle.write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(ParameterError, match="not a file of saved runs") as err3:
        load_runs(raw_pickle)
    for e in (err, err2, err3):
        assert "pickle" not in str(e.value).lower() and "allow" not in str(e.value)
