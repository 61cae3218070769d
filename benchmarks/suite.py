"""The `ffn bench` suite: a registry of frozen robot and scenario records.

src/ffn/bench.py defines the record types and runs them; this file says what the suite is.
The installed wheel ships it as `ffn._bench_suite` (pyproject.toml, force-include), so that
`ffn bench` works without a checkout.
"""

from __future__ import annotations

from ffn.bench import BenchRobot, Scenario
from ffn.demo import DEMO_DURATION_S, PAPER_CASES

#: The robots. middle_frame is the frame of the link after the elbow joint, whose origin
#: sits on the elbow axis: a force there turns the joints before the elbow (section 4.1
#: (iii): the arm yields wherever it is pushed), and the tip still moves.
ROBOTS: tuple[BenchRobot, ...] = (
    BenchRobot("mk3s", middle_frame="link2", quick=True),
    BenchRobot("kr6r900", middle_frame="link3", quick=True, six_axis=True),
    BenchRobot("ur5", middle_frame="forearm_link"),
    BenchRobot("ur10", middle_frame="forearm_link"),
    BenchRobot("panda", middle_frame="panda_link4"),
    BenchRobot("xarm7", middle_frame="link4"),
    BenchRobot("z1", middle_frame="link03"),
    # In place of example-robot-data's Kinova, which ffn cannot load (continuous joints).
    # Its elbow frame sits where a -x push passes through both shoulder axes at home; the
    # forearm's frame near the wrist is pushed instead.
    BenchRobot("talos_arm", middle_frame="arm_left_5_link"),
)

#: Push then release: cd > 0 in every set, so that eq. (6) brings the arm to rest. The
#: paper's third case, and a lighter, more damped one (chosen: cf = 0.5 doubles the
#: response to the push, cd = 1 keeps the arm's full friction to stop it).
RELEASE_CASES: tuple[tuple[float, float, float], ...] = ((1.0, 0.5, 0.0), (0.5, 1.0, 0.0))

SCENARIOS: tuple[Scenario, ...] = (
    Scenario(
        "tip-push",
        where="tip",
        duration_s=DEMO_DURATION_S,
        coefficients=PAPER_CASES,
        measure="fidelity",
        quick=True,
        description="the paper's section 3.3 push at the tip (ffn.demo.demo_push), Fig. 6 cases",
    ),
    Scenario(
        "middle-push",
        where="middle",
        duration_s=DEMO_DURATION_S,
        coefficients=PAPER_CASES,
        measure="fidelity",
        description="the same push on a middle link (section 4.1 (iii))",
    ),
    Scenario(
        "rest",
        where="none",
        # Chosen: 10 s, the drift test; many times every servo time constant.
        duration_s=10.0,
        coefficients=PAPER_CASES,
        measure="drift",
        description="no force for 10 s: drift = largest tip displacement",
    ),
    Scenario(
        "release",
        where="tip",
        # Chosen: 4 s, several friction time constants H/(cd D) of the registry's arms.
        duration_s=4.0,
        coefficients=RELEASE_CASES,
        measure="settle",
        description="the tip push, then 4 s free: with cd > 0 the arm comes to rest",
    ),
)
