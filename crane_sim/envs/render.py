"""Rendering of the environments: render_mode 'rgb_array' gives a frame of the crane, rope,
load and the hook's trail as `crane-sim animate` draws it (crane_sim.report.animate.
FrameDrawer), from the model's output row of the current state; Gymnasium's RecordVideo
writes such frames to a video. 'human' is not offered: crane_sim draws off screen only (its
nodes and tests run headless); a window of one's own can show the rgb_array frames."""
from __future__ import annotations

from collections import deque

import numpy as np
import numpy.typing as npt

from crane_sim.description.kinematics import crane_joint_positions
from crane_sim.description.urdf import crane_description
from crane_sim.model import kernels as kn
from crane_sim.model.enums import Suspension
from crane_sim.model.params import DynamicsParams
from crane_sim.model.rotations import quaternion_matrix

Vec = npt.NDArray[np.float64]

RENDER_MODES = ['rgb_array']
"""The render modes both environments offer."""
FRAME_PX = (640, 480)
"""A frame's width and height, pixels (as crane-sim animate's default)."""
DPI = 80
TRAIL_S = 3.0
"""The hook's trail spans this much of the episode's recent past, s."""

_OUT = kn.OUTPUTS
_BOOM_ANGLE = kn.OUTPUT_COLUMNS.index('boom_angle')


class Renderer:
    """Frames of one crane: add(row) after each reset and step, frame() the image.

    Args:
        params: the crane and load (its URDF, the box's size, the slings).
        step_s: the control period, s (the trail's length in frames).
    """

    def __init__(self, params: DynamicsParams, step_s: float) -> None:
        from crane_sim.report.animate import FrameDrawer
        self.params = params
        self.drawer = FrameDrawer(crane_description(params), params.load.size_m,
                                  params.suspension.kind == Suspension.FOUR_SLINGS, 1.0, 0.0,
                                  1.0, (FRAME_PX[0] / DPI, FRAME_PX[1] / DPI), DPI)
        self.trail: deque[Vec] = deque(maxlen=max(2, int(round(TRAIL_S / step_s))))
        self.row: Vec | None = None

    def start(self, row: Vec) -> None:
        """A new episode from output row (N_OUT,): the view sized for the crane at its
        limits and the load below the tip, the trail cleared."""
        self.trail.clear()
        p = self.params
        points = []
        for q in ((p.q0[0], p.q_high[1], p.q_high[2]), (p.q0[0], p.q_low[1], p.q_low[2]),
                  (p.q0[0], p.q_low[1], p.q_high[2])):
            points.append(self.drawer.crane_points(self._joints(row, q)))
        crane = np.vstack(points)
        box = max(p.load.size_m)
        tips = np.array([[x, y] for x in (crane[:, 0].min() - box, crane[:, 0].max() + box)
                         for y in (crane[:, 1].min() - box, crane[:, 1].max() + box)])
        reach = 0.5 * float(np.max(tips.max(axis=0) - tips.min(axis=0)))
        hook_low = float(row[_OUT.slice('tip')][2]) - p.q_high[3] - 2 * max(p.load.size_m) \
            - p.suspension.length_m
        self.drawer.half = 1.05 * reach
        self.drawer.z_low = min(0.0, hook_low)
        self.drawer.z_high = 1.05 * float(crane[:, 2].max())
        d = self.drawer
        d.ax.set_box_aspect((2 * d.half, 2 * d.half, d.z_high - d.z_low), zoom=1.0)
        self.add(row)

    def add(self, row: Vec) -> None:
        """The state after a step: output row (N_OUT,)."""
        self.row = np.array(row, dtype=float)
        self.trail.append(self.row[_OUT.slice('hook')].copy())

    def _joints(self, row: Vec, q: tuple[float, float, float]) -> dict[str, float]:
        crane = self.params.crane
        return crane_joint_positions(crane, q[0], q[1], crane.boom_angle(q[1]), q[2])

    def frame(self, t_s: float) -> npt.NDArray[np.uint8]:
        """The current state as an RGB image (480, 640, 3), uint8."""
        row = self.row
        assert row is not None
        q = row[_OUT.slice('q')]
        joints = crane_joint_positions(self.params.crane, float(q[0]), float(q[1]),
                                       float(row[_BOOM_ANGLE]), float(q[2]))
        self.drawer.draw(joints, row[_OUT.slice('com')],
                         quaternion_matrix(row[_OUT.slice('quat')]), row[_OUT.slice('hook')],
                         float(q[0]), np.array(self.trail), f't = {t_s:5.2f} s')
        return self.drawer.rgb()
