"""The paced real-time runner: the UDP protocol, the arm process, the loop as its client.

Short runs at 4 ms on mk3s, without pinning or SCHED_FIFO (other tests share the machine).
No timing assertions beyond "a miss happened when the law slept three periods".
"""

import json
import socket
import time
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ffn.cli import main
from ffn.demo import demo_push
from ffn.errors import ParameterError
from ffn.interface import RobotInterface
from ffn.realtime import (
    AlternatingPush,
    ArmProcess,
    Scheduling,
    ServerConfig,
    ServerRecord,
    Session,
    run_realtime,
    run_session,
)
from ffn.realtime.pacing import realtime_scheduling
from ffn.realtime.report import parse_period
from ffn.records import Trajectory
from ffn.runtime import UdpArm
from ffn.runtime.transport import (
    BYE,
    END,
    HELLO,
    STATE,
    TransportError,
    loopback,
    pack_control,
    pack_end,
    pack_reference,
    pack_state,
    packet_kind,
    unpack_end,
    unpack_reference,
    unpack_state,
)

PERIOD_S = 4e-3
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


# -- the protocol -------------------------------------------------------------------------


@given(
    seq=st.integers(0, 2**32 - 1),
    misses=st.integers(0, 2**32 - 1),
    arm_time=finite,
    values=st.integers(1, 12).flatmap(lambda n: st.lists(finite, min_size=3 * n, max_size=3 * n)),
)
def test_a_state_packet_round_trips_exactly(seq, misses, arm_time, values):
    n = len(values) // 3
    q, dq, mon = np.array(values[:n]), np.array(values[n : 2 * n]), np.array(values[2 * n :])
    data = pack_state(seq, arm_time, q, dq, mon, misses)
    assert len(data) == 24 + 24 * n and packet_kind(data) == STATE
    state = unpack_state(data)
    assert (state.seq, state.misses, state.arm_time_s) == (seq, misses, arm_time)
    np.testing.assert_array_equal(state.q, q)
    np.testing.assert_array_equal(state.dq, dq)
    np.testing.assert_array_equal(state.tau_monitor, mon)


@given(seq=st.integers(0, 2**32 - 1), qd=st.lists(finite, min_size=1, max_size=12))
def test_a_reference_packet_round_trips_exactly(seq, qd):
    data = pack_reference(seq, qd)
    assert len(data) == 12 + 8 * len(qd)
    got_seq, got_qd = unpack_reference(data)
    assert got_seq == seq
    np.testing.assert_array_equal(got_qd, qd)


def test_packet_sizes_for_six_joints_and_control_packets():
    assert len(pack_state(0, 0.0, np.zeros(6), np.zeros(6), np.zeros(6))) == 168
    assert len(pack_reference(0, np.zeros(6))) == 60
    assert packet_kind(pack_control(HELLO)) == HELLO
    assert packet_kind(pack_control(BYE, 7)) == BYE
    end = pack_end(41, "client silent")
    assert packet_kind(end) == END and unpack_end(end) == (41, "client silent")


def test_malformed_packets_are_refused():
    state = pack_state(3, 0.1, np.zeros(2), np.zeros(2), np.zeros(2))
    assert packet_kind(b"xx") == 0 and packet_kind(b"GG" + state[2:]) == 0
    with pytest.raises(TransportError, match="not a state packet"):
        unpack_state(pack_reference(3, np.zeros(2)))
    with pytest.raises(TransportError, match="bytes for 2 joints"):
        unpack_state(state[:-8])
    with pytest.raises(TransportError, match="not a reference packet"):
        unpack_reference(state)
    with pytest.raises(ParameterError, match="HELLO"):
        pack_control(STATE)
    with pytest.raises(ParameterError, match="unknown end reason"):
        pack_end(0, "tired")


@pytest.mark.parametrize("host", ["10.0.0.1", "0.0.0.0", "192.168.1.2", "localhost", "::1", ""])
def test_a_non_loopback_address_is_refused(host):
    with pytest.raises(ParameterError, match=r"127\.0\.0\.0/8"):
        loopback(host)
    with pytest.raises(ParameterError, match=r"not (an IPv4 )?loopback"):
        UdpArm(40000, n=2, period_s=PERIOD_S, host=host)


def test_loopback_addresses_are_accepted():
    assert loopback("127.0.0.1") == "127.0.0.1"
    assert loopback("127.0.0.2") == "127.0.0.2"


def test_a_client_without_an_arm_gives_up_in_time():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as silent:
        silent.bind(("127.0.0.1", 0))  # a port that never answers
        arm = UdpArm(silent.getsockname()[1], n=2, period_s=PERIOD_S, timeout_s=0.1)
        start = time.perf_counter()
        with pytest.raises(TransportError, match="no state from the arm"):
            arm.connect(timeout_s=0.2)
        assert time.perf_counter() - start < 2.0
        with pytest.raises(TransportError, match="connect"):
            arm.read_state()
        arm.close()


def test_periods_are_parsed_with_their_unit():
    assert parse_period("4ms") == pytest.approx(4e-3)
    assert parse_period("1ms") == pytest.approx(1e-3)
    assert parse_period("500us") == pytest.approx(5e-4)
    for bad in ("4", "fast", "-1ms", "0ms", "nanms"):
        with pytest.raises(ParameterError, match="like 4ms"):
            parse_period(bad)


def test_a_refused_scheduler_is_reported_and_the_loop_runs(monkeypatch):
    def refuse(*args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr("os.sched_setscheduler", refuse)
    with realtime_scheduling(cpu=None, fifo_priority=50) as in_effect:
        assert in_effect.policy == "SCHED_OTHER" and in_effect.gc_disabled
        assert any("SCHED_FIFO 50 refused: PermissionError" in n for n in in_effect.notes)


def test_the_client_is_a_robot_interface():
    arm = UdpArm(40000, n=2, period_s=PERIOD_S)
    assert isinstance(arm, RobotInterface) and arm.period_s == PERIOD_S
    arm.close()


def test_the_arm_configuration_travels_as_json_and_is_checked_first(mk3s):
    force = AlternatingPush(demo_push(mk3s), 2.0)
    config = _config(force=force, cpu=1, fifo_priority=50)
    back = ServerConfig.from_json(config.to_json())
    assert back.cycles == config.cycles and back.cpu == 1 and back.fifo_priority == 50
    for t in (0.06, 2.06, 4.07):  # the same push, with alternating sign
        np.testing.assert_array_equal(back.force.force(t, None, None), force.force(t, None, None))
    first = force.force(0.06, None, None)[0]
    assert first != 0 and force.force(2.06, None, None)[0] == pytest.approx(-first)
    with pytest.raises(ParameterError, match="cycles must be"):
        _config(cycles=0)
    with pytest.raises(ParameterError, match="answer_window"):
        _config(answer_window=1.5)
    with pytest.raises(ParameterError, match="Push or an AlternatingPush"):
        _config(force=object())


# -- the arm process ----------------------------------------------------------------------


class _RawClient:
    """A hand-written controller: it speaks the protocol packet by packet."""

    def __init__(self, port):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(2.0)
        self.server = ("127.0.0.1", port)

    def send(self, data):
        self.sock.sendto(data, self.server)

    def next_state(self):
        for _ in range(100):
            data = self.sock.recv(4096)
            if packet_kind(data) == STATE:
                return unpack_state(data)
        raise AssertionError("no state packet")

    def close(self):
        self.sock.close()


def _config(**overrides):
    return ServerConfig(**{"robot": "mk3s", "period_s": PERIOD_S, "cycles": 400, **overrides})


def test_a_reference_answering_a_stale_sequence_is_not_applied():
    stale_cycles = set(range(10, 20))
    with ArmProcess(_config()) as server:
        client = _RawClient(server.port)
        client.send(pack_control(HELLO))
        state = client.next_state()
        q0 = state.q.copy()
        client.send(pack_reference(state.seq, q0))
        wrong = q0 + 0.05
        for _ in range(30):
            state = client.next_state()
            if state.seq in stale_cycles:  # answer the state before this one
                client.send(pack_reference(state.seq - 1, wrong))
            else:
                client.send(pack_reference(state.seq, q0))
        client.send(pack_control(BYE, state.seq))
        client.close()
        record = server.result()
    assert record.reason == "client left"
    assert record.stale >= len(stale_cycles)
    for k in stale_cycles:
        assert record.missed[k]
        np.testing.assert_array_equal(record.qd_applied[k], record.qd_applied[k - 1])
    assert not np.isclose(record.qd_applied, wrong).all(axis=1).any()  # never applied


def test_the_arm_stops_by_itself_when_the_client_vanishes():
    start = time.perf_counter()
    with ArmProcess(_config(cycles=20_000, silence_s=0.3)) as server:  # 80 s if it did not
        client = _RawClient(server.port)
        client.send(pack_control(HELLO))
        for _ in range(10):
            state = client.next_state()
            client.send(pack_reference(state.seq, state.q))
        client.close()  # gone, without a BYE
        record = server.result(timeout_s=10.0)
    assert record.reason == "client silent"
    assert record.cycles < 1000
    assert time.perf_counter() - start < 30.0


def test_an_arm_without_a_client_stops_by_itself():
    with ArmProcess(_config(connect_timeout_s=0.3)) as server:
        record = server.result(timeout_s=10.0)
    assert record.reason == "no client" and record.cycles == 0


class _SlowRamp:
    """A law whose reference creeps on joint 0, and which sleeps three periods once."""

    name: ClassVar[str] = "slow ramp"
    description: ClassVar[str] = "sleeps beyond the deadline once"
    needs: ClassVar[str] = "documentation"

    def __init__(self, n, slow_step):
        self.n, self.cf_realised, self.slow_step = n, 1.0, slow_step
        self._k, self._q0 = 0, None

    def reset(self):
        self._k, self._q0 = 0, None

    def step(self, q, dq, tau_monitor):
        if self._q0 is None:
            self._q0 = np.array(q, dtype=float)
        if self._k == self.slow_step:
            time.sleep(3 * PERIOD_S)
        qd = self._q0.copy()
        qd[0] += 1e-5 * self._k
        self._k += 1
        return qd


def test_a_law_that_sleeps_past_the_deadline_makes_the_arm_hold(mk3s):
    law = _SlowRamp(mk3s.nq, slow_step=50)
    session = run_session(mk3s, law, period_s=PERIOD_S, duration_s=1.0, scheduling=False)
    record = session.server
    assert session.trajectory.stable and record.reason == "all answers received"
    assert np.isfinite(record.round_trip_s[-1])  # the session ends with the loop's last answer
    assert session.deadline_misses >= 1
    assert session.states_skipped >= 1  # states came while it slept; it took the newest
    missed = np.flatnonzero(record.missed[1:]) + 1
    answered = np.flatnonzero(~record.missed[1:]) + 1
    for k in missed:  # held: the reference of the cycle before, again
        np.testing.assert_array_equal(record.qd_applied[k], record.qd_applied[k - 1])
    for k in answered:  # every answer applied is a new step of the ramp
        assert record.qd_applied[k, 0] > record.qd_applied[k - 1, 0]


def test_the_cli_runs_the_floor_and_the_law_and_writes_the_figures(tmp_path, capsys):
    path = tmp_path / "rt.json"
    argv = ["realtime", "--robot", "mk3s", "--period", "4ms", "--duration", "1", "--blocks", "1"]
    assert main([*argv, "--json", str(path), "--no-rt-scheduling"]) == 0
    doc = json.loads(path.read_text())
    for prefix in ("", "floor_"):
        for key in ("latency_us_p50", "latency_us_p99", "latency_us_p999", "latency_us_max"):
            assert doc[prefix + key] > 0
        assert doc[prefix + "cycles"] >= 250 and doc[prefix + "deadline_misses"] >= 0
        assert isinstance(doc[prefix + "stable"], bool)  # a stall may trip it: not asserted
        assert doc[prefix + "scheduling"]["controller"]["gc_disabled"] is True
    assert doc["step_us_p999"] > 0 and 0 < doc["step_share_of_period_p999"]
    assert doc["on_miss"] == "held the last reference" and doc["law"] == "faithful"
    # an orderly end either way: every answer counted, or (when a loaded machine made answers
    # late, so not counted) the client's goodbye after its last cycle; never silence
    assert doc["floor_server_stopped"][0] in ("all answers received", "client left")
    assert len(doc["floor_server_stopped"]) == 1 and doc["blocks"] == 1
    assert len(doc["loadavg_before"]) == 3
    out = capsys.readouterr()
    assert "round trip p99.9" in out.out and "floor" in out.out
    assert "\r" not in out.err


def test_the_cli_refuses_a_bad_period(capsys):
    assert main(["realtime", "--period", "fast", "--duration", "1"]) == 2
    assert "like 4ms" in capsys.readouterr().err


def _fake_session(label, misses, cycles=100):
    n = 2
    missed = np.zeros(cycles + 1, dtype=bool)
    missed[1 : misses + 1] = True
    rtt = np.full(cycles + 1, 1e-3)
    record = ServerRecord(
        cycles=cycles + 1,
        reason="all answers received",
        window_s=3e-3,
        round_trip_s=rtt,
        missed=missed,
        overrun=np.zeros(cycles + 1, dtype=bool),
        send_late_s=np.zeros(cycles + 1),
        sim_s=np.full(cycles + 1, 1e-4),
        qd_applied=np.zeros((cycles + 1, n)),
        stale=0,
        invalid=0,
    )
    k = cycles + 1
    trajectory = Trajectory(
        t=np.arange(k) * PERIOD_S,
        q=np.zeros((k, n)),
        dq=np.zeros((k, n)),
        qd=np.zeros((k, n)),
        tau_monitor=np.zeros((k, n)),
        force=np.zeros((k, 3)),
        tip=np.zeros((k, 3)),
    )
    sched = Scheduling(cpus=(0,), policy="SCHED_OTHER", priority=0, gc_disabled=True)
    steps = np.full(k, 2e-5 if label == "law" else 1e-6)
    return Session(label, label, PERIOD_S, trajectory, record, steps, steps, 0, sched)


def test_the_floor_and_the_law_alternate_in_blocks_and_are_pooled(mk3s, monkeypatch):
    order = []
    misses = iter([1, 2, 3, 4])  # floor, law, law, floor

    def fake_run_session(robot, law, *, label, **kwargs):
        order.append(label)
        return _fake_session(label, next(misses))

    monkeypatch.setattr("ffn.realtime.report.run_session", fake_run_session)
    report = run_realtime(mk3s, period_s=PERIOD_S, duration_s=2.0, blocks=2)
    assert order == ["floor", "law", "law", "floor"]
    doc = report.as_dict()
    assert doc["floor_deadline_misses_per_block"] == [1, 4] and doc["floor_deadline_misses"] == 5
    assert doc["deadline_misses_per_block"] == [2, 3] and doc["cycles"] == 200
    assert doc["excess_misses"] == 0 and doc["law_within_floor_noise"]
    assert doc["latency_us_p50"] == pytest.approx(1000.0)
    assert doc["step_us_p999"] == pytest.approx(20.0)
    assert doc["step_share_of_period_p999"] == pytest.approx(20.0 / 4000.0)
    assert "per block" in report.table()
    with pytest.raises(ParameterError, match="blocks"):
        run_realtime(mk3s, period_s=PERIOD_S, duration_s=2.0, blocks=0)
