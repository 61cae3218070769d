"""ffn.viz: the replay's scene and animation against independent kinematics, the saved-run
file, the loopback-only live server, the CLI, and the page in a real browser."""

import base64
import dataclasses
import json
import os
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from ffn import load_robot
from ffn.cli import main
from ffn.demo import demo_push
from ffn.errors import ConfigurationError, ParameterError
from ffn.sim import run_forcefree, run_ideal
from ffn.viz import ANIMATION_FPS, ReplayRun, Scene, link_shapes, replay_html
from ffn.viz.browser import INSTALL_HINT, PageError, find_chromium, screenshot
from ffn.viz.live import LiveServer, LiveView
from ffn.viz.replay import record
from ffn.viz.scene import GHOST_RGBA
from ffn.viz.store import load_runs, save_runs

DURATION_S = 0.3  # long enough for the push (ends at 0.1 s) and a visible swing


def _runs(robot, cases=((1.0, 0.0, 0.0), (1.0, 0.5, 0.0))):
    push = demo_push(robot)
    out = []
    for cf, cd, cg in cases:
        common = {"cf": cf, "cd": cd, "cg": cg, "duration_s": DURATION_S, "force": push}
        out.append(
            ReplayRun(
                f"cf {cf:g}, cd {cd:g}", run_forcefree(robot, **common), run_ideal(robot, **common)
            )
        )
    return out


@pytest.fixture(scope="module")
def mk3s_runs(mk3s):
    return _runs(mk3s)


@pytest.fixture(scope="module")
def commands(mk3s, mk3s_runs):
    return [umsgpack.unpackb(c) for c in record(mk3s, mk3s_runs).commands]


def _animation(commands):
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    return {a["path"]: a["clip"] for a in anim["animations"]}


def _track(clip, name):
    (track,) = [t for t in clip["tracks"] if t["name"] == name]
    return track["keys"]


def _geometry_positions(robot, q):
    """World positions of the visual geometries at q: Pinocchio's placements, computed anew."""
    data = robot.model.createData()
    gdata = pin.GeometryData(robot.visual_model)
    pin.forwardKinematics(robot.model, data, q)
    pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
    return {
        g.name: np.array(gdata.oMg[i].translation)
        for i, g in enumerate(robot.visual_model.geometryObjects)
    }


def test_the_arm_and_its_ghost_follow_the_runs_at_simulated_time(mk3s, mk3s_runs, commands):
    clips = _animation(commands)
    run = mk3s_runs[0]
    for part, traj in (("arm", run.realised), ("ghost", run.ideal)):
        for name in _geometry_positions(mk3s, mk3s.home):
            clip = clips[f"/meshcat/ffn/slot0/{part}/visuals/{name}"]
            assert clip["fps"] == ANIMATION_FPS
            keys = _track(clip, ".position")
            assert len(keys) == int(DURATION_S * ANIMATION_FPS) + 1
            for key in keys[::7]:
                t = key["time"] / ANIMATION_FPS
                k = int(np.argmin(np.abs(traj.t - t)))
                expected = _geometry_positions(mk3s, traj.q[k])[name]
                np.testing.assert_allclose(key["value"], expected, atol=1e-9)
    # the realised arm moved during the replay, or the check above proves little
    keys = _track(clips["/meshcat/ffn/slot0/arm/visuals/link2_0"], ".position")
    assert np.linalg.norm(np.subtract(keys[-1]["value"], keys[0]["value"])) > 0.01


def test_the_arrow_sits_on_the_tip_and_scales_with_the_force(mk3s, mk3s_runs, commands):
    clip = _animation(commands)["/meshcat/ffn/slot1/force"]
    run = mk3s_runs[1].realised
    peak = max(np.max(np.linalg.norm(r.realised.force, axis=1)) for r in mk3s_runs)
    visible = _track(clip, ".visible")
    scales = _track(clip, ".scale")
    positions = _track(clip, ".position")
    shown = 0
    for vis_key, scale_key, pos_key in zip(visible, scales, positions, strict=True):
        t = vis_key["time"] / ANIMATION_FPS
        k = int(np.argmin(np.abs(run.t - t)))
        magnitude = np.linalg.norm(run.force[k])
        assert vis_key["value"] == (magnitude > 0)
        np.testing.assert_allclose(pos_key["value"], run.tip[k], atol=1e-9)
        if magnitude > 0:
            shown += 1
            np.testing.assert_allclose(scale_key["value"], [magnitude / peak] * 3, rtol=1e-9)
    assert shown >= 3  # the 50 ms push spans several 10 ms keys


def test_the_ghost_is_translucent_and_the_paths_are_drawn(commands, mk3s_runs):
    ghosts = [c for c in commands if c["type"] == "set_object" and "/ghost/" in c["path"]]
    assert ghosts
    for c in ghosts:
        (material,) = c["object"]["materials"]
        assert material["transparent"] and 0 < material["opacity"] < 1
    lines = {c["path"]: c for c in commands if c["type"] == "set_object" and "path_" in c["path"]}
    assert set(lines) == {
        f"/meshcat/ffn/slot{s}/path_{k}/{part}"
        for s in (0, 1)
        for k in ("realised", "ideal")
        for part in ("line", "dots")
    }
    points = lines["/meshcat/ffn/slot0/path_realised/line"]["object"]["geometries"][0]["data"]
    position = points["attributes"]["position"]
    values = np.frombuffer(position["array"].data, dtype=np.float32).reshape(-1, 3)
    np.testing.assert_allclose(values, mk3s_runs[0].realised.tip, atol=1e-6)


def test_the_page_is_one_offline_file(mk3s, mk3s_runs):
    page = replay_html(mk3s, mk3s_runs, title="t <1>")
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", page))
    assert urls <= {"http://www.w3.org/1999/xhtml"}  # a namespace name, never fetched
    assert "<script src" not in page and "<link" not in page
    assert "MeshCat.Viewer" in page and "t &lt;1&gt;" in page
    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", page).group(1))
    decoded = [umsgpack.unpackb(base64.b64decode(c)) for c in encoded]
    assert decoded[-1]["type"] == "set_animation"


def test_link_shapes_join_the_joints_when_a_urdf_has_no_visuals(mk3s, kr6):
    for robot in (mk3s, kr6):
        bare = dataclasses.replace(robot, visual_model=None)
        geoms = link_shapes(bare)
        model = robot.model
        balls = [g for g in geoms.geometryObjects if g.name.endswith("_ball")]
        assert len(balls) == model.njoints - 1
        # each link cylinder spans its joint to the next joint (or the tip)
        for g in geoms.geometryObjects:
            if g.name.endswith("_ball"):
                continue
            j = g.parentJoint
            ends = [
                model.jointPlacements[c].translation
                for c in range(1, model.njoints)
                if model.parents[c] == j
            ]
            tip = model.frames[robot.tip_frame_id]
            if tip.parentJoint == j:
                ends.append(tip.placement.translation)
            lengths = [np.linalg.norm(e) for e in ends]
            assert any(abs(g.geometry.halfLength * 2 - L) < 1e-9 for L in lengths)
            np.testing.assert_allclose(
                np.linalg.norm(g.placement.translation) * 2,
                g.geometry.halfLength * 2,
                atol=1e-9,
            )
    bare = dataclasses.replace(mk3s, visual_model=None)
    cmds = [umsgpack.unpackb(c) for c in record(bare, _runs(bare, ((1.0, 0.0, 0.0),))).commands]
    assert any("/arm/visuals/link1_0" in c["path"] for c in cmds if c["type"] == "set_object")


def test_a_mesh_is_embedded_once_and_copied_in_the_page():
    ur5 = load_robot("ur5")
    runs = _runs(ur5)
    recording = record(ur5, runs)
    meshes = [g.name for g in ur5.visual_model.geometryObjects if g.meshPath.endswith(".dae")]
    assert meshes
    sent = [umsgpack.unpackb(c) for c in recording.commands]
    embedded = [
        c["path"]
        for c in sent
        if c["type"] == "set_object" and c["object"]["object"].get("type") == "_meshfile_object"
    ]
    assert sorted(embedded) == sorted(f"/meshcat/ffn/slot0/arm/visuals/{m}" for m in meshes)
    targets = {(c["dst"], c["opacity"]) for c in recording.copies}
    expected = {
        (f"/meshcat/ffn/slot{s}/{kind}/visuals/{m}", GHOST_RGBA[3] if kind == "ghost" else None)
        for s in (0, 1)
        for kind in ("arm", "ghost")
        for m in meshes
        if (s, kind) != (0, "arm")
    }
    assert targets == expected
    sources = {c["src"] for c in recording.copies}
    assert sources == {f"/meshcat/ffn/slot0/arm/visuals/{m}" for m in meshes}


def test_bad_input_is_refused(mk3s, mk3s_runs, tmp_path):
    with pytest.raises(ParameterError, match="at least one run"):
        record(mk3s, [])
    with pytest.raises(ParameterError, match="at least one run"):
        Scene(mk3s, 0)
    with pytest.raises(ParameterError, match="speed must be > 0"):
        LiveView(mk3s, 1, speed=0.0)
    with pytest.raises(ParameterError, match="not found"):
        load_runs(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    with pytest.raises(ParameterError, match="not a file of saved runs"):
        load_runs(junk)


def test_saved_runs_come_back_equal(mk3s_runs, tmp_path):
    path = save_runs(tmp_path / "r.npz", "mk3s", mk3s_runs)
    spec, runs = load_runs(path)
    assert spec == "mk3s" and [r.label for r in runs] == [r.label for r in mk3s_runs]
    for a, b in zip(runs, mk3s_runs, strict=True):
        for kind in ("realised", "ideal"):
            ta, tb = getattr(a, kind), getattr(b, kind)
            for f in ("t", "q", "force", "tip", "tau_monitor"):
                np.testing.assert_array_equal(getattr(ta, f), getattr(tb, f))
            assert (ta.stable, ta.trip_time_s) == (tb.stable, tb.trip_time_s)


def test_an_observer_sees_each_recorded_sample(mk3s):
    seen = []
    traj = run_forcefree(
        mk3s,
        cf=1.0,
        cd=0.0,
        cg=0.0,
        duration_s=0.05,
        force=demo_push(mk3s),
        observers=[lambda s: seen.append((s.t, s.q.copy(), s.force.copy()))],
    )
    assert len(seen) == len(traj.t)
    np.testing.assert_array_equal([s[0] for s in seen], traj.t)
    np.testing.assert_array_equal([s[1] for s in seen], traj.q)
    np.testing.assert_array_equal([s[2] for s in seen], traj.force)


def _listening_addresses(pid):
    """Local addresses of the TCP sockets that process ``pid`` listens on (Linux /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        target = os.readlink(fd)
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] == "0A" and cols[9] in inodes:  # 0A: LISTEN
                found.append(cols[1])
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads Linux's /proc/net/tcp")
def test_the_live_server_listens_on_loopback_only_and_takes_a_stream(mk3s, mk3s_runs):
    with LiveServer() as server:
        addresses = _listening_addresses(server.pid)
        assert len(addresses) >= 2  # the web page and the ZeroMQ socket
        for address in addresses:
            host, _ = address.split(":")
            assert host == "0100007F", f"listening on {address}, not 127.0.0.1"
        assert server.web_url.startswith("http://127.0.0.1:")
        with LiveView(mk3s, 2, speed=50.0, server=server) as view:
            view.stream(0, mk3s_runs[0])
            follow = view.follower(1, mk3s_runs[1].ideal)
            run_forcefree(
                mk3s,
                cf=1.0,
                cd=0.5,
                cg=0.0,
                duration_s=0.05,
                force=demo_push(mk3s),
                observers=[follow],
            )
            view.show_replay(mk3s_runs)
            scene = view.vis.static_html()  # the server's copy of the scene
        assert scene.count("data:application/octet-binary") > 10


def test_cli_demo_streams_live_writes_page_and_runs_and_view_reads_them(
    tmp_path, monkeypatch, capsys
):
    import ffn.demo
    import ffn.viz.live as live

    # The CLI's plumbing is under test, not the demo: a short run keeps the test fast.
    full = ffn.demo.run_demo
    monkeypatch.setattr(
        ffn.demo, "run_demo", lambda robot, **kw: full(robot, duration_s=0.15, **kw)
    )
    streamed = []
    monkeypatch.setattr(live.LiveView, "wait_for_browser", lambda self: None)
    monkeypatch.setattr(live, "hold", lambda: streamed.append("held"))
    page, saved, page2 = tmp_path / "demo.html", tmp_path / "runs.npz", tmp_path / "view.html"
    args = [
        "demo",
        "--servo-profile",
        "matched",
        "--exact",
        "--no-plots",
        "--html",
        str(page),
        "--save",
        str(saved),
        "--live",
    ]
    assert main([*args, "--speed", "100"]) == 0
    out = capsys.readouterr().out
    assert "live view: http://127.0.0.1:" in out and streamed == ["held"]
    assert main(["view", str(saved), "--runs", "3", "--html", str(page2)]) == 0
    assert "cf 0.5, cd 0, cg 0" in page.read_text()
    only = page2.read_text()
    assert "cf 1, cd 0.5, cg 0" in only and "cf 0.5, cd 0, cg 0" not in only
    assert main(["view", str(saved), "--runs", "4", "--html", str(page2)]) == 2
    assert "runs 1 to 3" in capsys.readouterr().err
    assert main(["view", str(saved), "--runs", "1", "2", "--speed", "100"]) == 0  # live
    assert streamed == ["held", "held"]
    assert "live view: http://127.0.0.1:" in capsys.readouterr().out


# -- in a real browser -------------------------------------------------------------------


def _warm(png):
    """Mask of the arm's pixels: warm colours (the URDF's orange link, also under the blue
    ghost), on meshcat's blue background, where no pixel is warm."""
    from PIL import Image

    image = Image.open(png).convert("RGB")
    rgb = np.asarray(image).astype(int)
    r, b = rgb[..., 0], rgb[..., 2]
    return (r > 120) & (r > b + 40), np.asarray(image.convert("L"), dtype=float)


def test_the_page_shows_the_arm_moving_in_headless_chromium(mk3s, mk3s_runs, tmp_path):
    if find_chromium() is None:
        if os.environ.get("FFN_REQUIRE_BROWSER"):
            pytest.fail(f"FFN_REQUIRE_BROWSER is set and there is no Chromium: {INSTALL_HINT}")
        pytest.skip(f"no Chromium, browser test not run: {INSTALL_HINT}")
    page = tmp_path / "mk3s.html"
    page.write_text(replay_html(mk3s, mk3s_runs))
    # a control: the offline check does catch a page that reaches for the network
    online = tmp_path / "online.html"
    online.write_text('<html><body><img src="https://example.com/x.png"></body></html>')

    def shoot(t):
        if t is None:
            with pytest.raises(PageError, match=r"not offline: it requested https://example\.com"):
                screenshot(online, tmp_path / "online.png")
            return None
        return screenshot(page, tmp_path / f"t{t}.png", t=t, width=640, height=360, legend=False)

    with ThreadPoolExecutor(3) as pool:
        shots = list(pool.map(shoot, (0.0, DURATION_S, None)))[:2]
    (arm0, gray0), (arm1, gray1) = (_warm(s) for s in shots)
    # not blank: the canvas varies (a failed WebGL canvas is one flat colour, std 0) and
    # shows the arms (a blank page has no warm pixel; here about 1100 at 640x360)
    assert gray0.std() > 5 and gray1.std() > 5
    assert arm0.sum() > 300 and arm1.sum() > 300, (arm0.sum(), arm1.sum())
    # the arm moved between the two times: its pixels differ (about 440 here)
    assert (arm0 ^ arm1).sum() > 100, (arm0 ^ arm1).sum()


def test_screenshot_refuses_without_chromium(monkeypatch, tmp_path):
    monkeypatch.setenv("FFN_CHROMIUM", str(tmp_path / "no-such-browser"))
    with pytest.raises(ConfigurationError, match="apt-get install -y chromium"):
        screenshot(tmp_path / "x.html", tmp_path / "x.png")
