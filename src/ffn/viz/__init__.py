"""Meshcat views of simulated runs: a replay page that plays offline, and a live server.

A run is shown as the realised arm, a translucent ghost following the ideal eq. (6) motion,
the external force as an arrow at its point of application (length proportional to the
magnitude) and the tip path as a line; replay time is simulated time.
"""

from ffn.viz.replay import replay_html, runs_from_demo, write_replay_html
from ffn.viz.scene import ANIMATION_FPS, ReplayRun, Scene, link_shapes

__all__ = [
    "ANIMATION_FPS",
    "ReplayRun",
    "Scene",
    "link_shapes",
    "replay_html",
    "runs_from_demo",
    "write_replay_html",
]
