"""The ``ffn`` command as a user runs it."""

import json

import pytest

from ffn.cli import main


def test_demo_writes_the_json_schema_and_the_plots(tmp_path, capsys):
    out = tmp_path / "plots"
    path = tmp_path / "demo.json"
    assert (
        main(
            [
                "demo",
                "--servo-profile",
                "matched",
                "--law",
                "paper",
                "--json",
                str(path),
                "--out",
                str(out),
            ]
        )
        == 0
    )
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
    assert (
        main(
            [
                "demo",
                "--servo-profile",
                "matched",
                "--model",
                str(model),
                "--no-plots",
                "--json",
                str(path),
            ]
        )
        == 0
    )
    assert str(model) in json.loads(path.read_text())["estimates"]


def test_identify_refuses_negative_noise_and_demo_refuses_two_estimate_sources(tmp_path, capsys):
    assert main(["identify", "mk3s", "--noise", "-1"]) == 2
    assert "--noise must be >= 0" in capsys.readouterr().err
    assert (
        main(
            [
                "demo",
                "--servo-profile",
                "matched",
                "--exact",
                "--model",
                str(tmp_path / "m.json"),
                "--no-plots",
            ]
        )
        == 2
    )
    assert "exclude each other" in capsys.readouterr().err


def test_demo_on_another_robot_and_servo(tmp_path):
    path = tmp_path / "d.json"
    code = main(
        [
            "demo",
            "--servo-profile",
            "matched",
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
    assert (
        main(["demo", "--servo-profile", "matched", "--robot", "ur55", "--no-plots", "--exact"])
        == 2
    )
    err = capsys.readouterr().err
    assert "unknown robot 'ur55'" in err and "mk3s" in err


def test_unknown_servo_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as info:
        main(["demo", "--servo-profile", "matched", "--servo", "pid"])
    assert info.value.code == 2
    assert "invalid choice: 'pid'" in capsys.readouterr().err


def test_robots_lists_the_registry(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    assert "mk3s" in out and "kr6r900" in out


def test_demo_runs_on_the_typical_arm_by_default(tmp_path, capsys):
    """The default demo's arm is not the law's model: commissioned, then the paper's cases."""
    path = tmp_path / "d.json"
    assert main(["demo", "--exact", "--no-plots", "--json", str(path)]) == 0
    doc = json.loads(path.read_text())
    assert doc["servo_profile"] == "typical" and doc["estimates"].startswith("exact (typical")
    assert "truth profile typical" in capsys.readouterr().out
    cf_one = [c for c in doc["cases"] if c["cf"] == 1.0]
    assert all(c["stable"] for c in cf_one)
    # measured 0.038 and 0.035 (docs/robustness.md): the typical arm's effects cost 0.04
    assert all(0.01 < c["nrmse"] < 0.1 for c in cf_one)


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (["--servo", "ideal"], "--servo ideal runs on --servo-profile matched only"),
        (["--law", "faithful-model"], "--law faithful-model needs the arm's model"),
        (["--exact", "--model", "m.json"], "exclude each other"),
    ],
)
def test_demo_on_a_profile_refuses_what_it_cannot_run(args, said, capsys):
    assert main(["demo", "--no-plots", *args]) == 2
    assert said in capsys.readouterr().err


def test_identification_table_prints_an_unknown_true_residual(capsys):
    """On a truth profile the true gravity at the held-out postures is not known (None)."""
    from ffn.cli.identify import _print_identification

    one = {"viscous": [1.0], "coulomb": [0.5]}
    gravity = {"a": [2.0], "b": [0.1], "time_constants": [0.5]}
    report = {
        "friction": one,
        "gravity": {
            **gravity,
            "condition_number": 3.0,
            "heldout_residual_pct": 0.2,
            "a_unit": "N·m",
        },
        "truth": {"friction": one, "gravity": {**gravity, "heldout_residual_pct": None}},
        "errors_pct": {k: [0.0] for k in ("viscous", "coulomb", "a", "b", "time_constants")},
    }
    _print_identification(report)
    assert "(the true model: not known on this arm)" in capsys.readouterr().out
