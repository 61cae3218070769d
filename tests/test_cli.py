"""The ``ffn`` command as a user runs it."""

import json

import pytest

from ffn.cli import main


def test_demo_writes_the_json_schema_and_the_plots(tmp_path, capsys):
    out = tmp_path / "plots"
    path = tmp_path / "demo.json"
    assert main(["demo", "--law", "paper", "--json", str(path), "--out", str(out)]) == 0
    doc = json.loads(path.read_text())
    assert doc["robot"] == "mk3s" and doc["servo"] == "ppi" and doc["law"] == "paper"
    assert [(c["cf"], c["cd"], c["cg"]) for c in doc["cases"]] == [
        (0.5, 0.0, 0.0),
        (1.0, 0.0, 0.0),
        (1.0, 0.5, 0.0),
    ]
    for case in doc["cases"]:
        assert isinstance(case["stable"], bool)
        assert isinstance(case["peak_tip_displacement_mm"], float)
        for key in ("nrmse", "max_tip_error_mm"):
            if case["stable"]:
                assert isinstance(case[key], float) and case[key] >= 0
            else:  # a run that diverged has no fidelity: null, with the trip's time and reason
                assert case[key] is None
                assert case["trip_time_s"] > 0 and case["trip_reason"]
    assert not doc["cases"][0]["stable"]  # the literal law diverges at cf = 0.5
    assert len(list(out.glob("*.png"))) == 3
    table = capsys.readouterr().out
    assert "nrmse" in table and "mk3s" in table
    # by default the demo runs on an identification of the arm, with the exact estimates
    # beside it (issue 3, item 6)
    assert doc["estimates"].startswith("identified")
    for case in doc["cases"]:
        assert set(case["exact"]) == {"nrmse", "max_tip_error_mm", "stable"}


def test_identify_writes_the_report_schema_and_a_model_the_demo_loads(tmp_path, capsys):
    model, report = tmp_path / "m.json", tmp_path / "r.json"
    assert main(["identify", "mk3s", "--out", str(model), "--json", str(report)]) == 0
    doc = json.loads(report.read_text())
    assert doc["robot"] == "mk3s"
    for part in (doc, doc["truth"]):
        assert len(part["friction"]["viscous"]) == len(part["friction"]["coulomb"]) == 2
        g = part["gravity"]
        assert len(g["a"]) == len(g["b"]) == len(g["time_constants"]) == 2
        assert isinstance(g["condition_number"], float)
        assert isinstance(g["heldout_residual_pct"], float)
    capsys.readouterr()
    path = tmp_path / "d.json"
    assert main(["demo", "--model", str(model), "--no-plots", "--json", str(path)]) == 0
    assert str(model) in json.loads(path.read_text())["estimates"]


def test_identify_refuses_negative_noise_and_demo_refuses_two_estimate_sources(tmp_path, capsys):
    assert main(["identify", "mk3s", "--noise", "-1"]) == 2
    assert "--noise must be >= 0" in capsys.readouterr().err
    assert main(["demo", "--exact", "--model", str(tmp_path / "m.json"), "--no-plots"]) == 2
    assert "exclude each other" in capsys.readouterr().err


def test_demo_on_another_robot_and_servo(tmp_path):
    path = tmp_path / "d.json"
    code = main(
        [
            "demo",
            "--robot",
            "kr6r900",
            "--servo",
            "ideal",
            "--law",
            "paper-eq8",
            "--exact",
            "--no-plots",
            "--json",
            str(path),
        ]
    )
    assert code == 0
    doc = json.loads(path.read_text())
    assert doc["robot"] == "kr6r900" and doc["servo"] == "ideal"
    assert all(c["stable"] for c in doc["cases"])


def test_unknown_robot_is_a_clear_error(capsys):
    assert main(["demo", "--robot", "ur55", "--no-plots", "--exact"]) == 2
    err = capsys.readouterr().err
    assert "unknown robot 'ur55'" in err and "mk3s" in err


def test_unknown_servo_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as info:
        main(["demo", "--servo", "pid"])
    assert info.value.code == 2
    assert "invalid choice: 'pid'" in capsys.readouterr().err


def test_robots_lists_the_registry(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    assert "mk3s" in out and "kr6r900" in out
