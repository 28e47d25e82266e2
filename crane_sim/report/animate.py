"""`crane-sim animate`: a video of a bag, the crane drawn from its URDF.

The crane's links are placed by crane_sim's own forward kinematics
(crane_sim.description.kinematics, the code that fills /tf, checked against yourdfpy in the
tests) of the bag's robot_description at the bag's joint_states; bags without a description
(written before it existed) use the URDF of the parameters stored in the bag. The rope runs
from the boom tip to the hook (load/hook), the load box sits at load/pose with the size of the
load marker, and the hook leaves a trail that fades over TRAIL_S. The view is a cube centred on
the load, large enough to hold the crane over the whole run, turning with the slew.

Frames are taken at the bag's simulated time: frame k shows the last step at or before
t0 + k speed / fps. MP4 goes through ffmpeg (the binary of the imageio-ffmpeg package, else
`ffmpeg` on PATH; H.264, yuv420p); GIF through Pillow. Without any ffmpeg an .mp4 request is
written as a GIF beside it, and the result says so. The file appears only when complete: it is
drawn into a temporary file in the same folder and moved into place.
"""
from __future__ import annotations

import math
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.bag.errors import BagError
from crane_sim.bag.reader import BagReader
from crane_sim.description.kinematics import (
    ForwardKinematics,
    crane_joint_positions,
    matrix,
    quat_from_rpy,
)
from crane_sim.description.urdf import (
    CraneDescription,
    DescriptionError,
    Visual,
    crane_description,
)
from crane_sim.errors import CraneSimError, ParameterError
from crane_sim.model.params import DynamicsParams, NodeOptions
from crane_sim.model.rotations import from_ros_quaternion, quaternion_matrix
from crane_sim.output_path import check_output
from crane_sim.timebase import NS, stamp_ns

Vec = npt.NDArray[np.float64]

TRAIL_S = 6.0
"""The hook's trail covers this much simulated time, s."""
FIGURE_IN = (6.4, 4.8)
DPI = 100
CYLINDER_SIDES = 12
_NEEDED = ('joint_states', 'load/pose', 'load/hook', 'markers')


class AnimationError(CraneSimError):
    """An animation cannot be made: the output cannot be written, or no ffmpeg."""


@dataclass(frozen=True)
class AnimationResult:
    """What animate_bag wrote: the file, its frames, its length (s), the time it took (s)."""

    path: Path
    frames: int
    duration_s: float
    wall_s: float
    note: str = ''


@dataclass
class BagRun:
    """The series animate draws, one row per step of the bag (SI units)."""

    t_s: Vec
    positions: list[dict[str, float]]
    com: Vec            # (n, 3) load centre of mass
    rotation: Vec       # (n, 3, 3) load body to world
    hook: Vec           # (n, 3) the rope's end: hook-up point, or hook block K
    box_m: tuple[float, float, float]
    description: CraneDescription
    four_slings: bool
    slew: Vec = field(default_factory=lambda: np.zeros(0))


def read_run(bag: str | Path, namespace: str | None = None) -> BagRun:
    """The crane's joints, the load and the hook of every step of a crane_sim bag.

    Raises:
        BagError: unreadable, or not a crane_sim bag (no namespace with joint_states,
            load/pose, load/hook and markers), or neither robot_description nor parameters.
    """
    from crane_sim.runs.trajectory import crane_prefix, given_parameters, stored_parameters

    with BagReader(bag) as reader:
        names = {t.name for t in reader.topics}
        if namespace is not None:
            namespace = '/' + namespace.strip('/') if namespace.strip('/') else ''
        prefix = crane_prefix(names, _NEEDED, namespace)
        if prefix is None:
            raise BagError(f'{bag}: not a crane_sim bag: no namespace holds '
                           + ', '.join(_NEEDED))
        data: dict[str, dict[int, Any]] = {t: {} for t in _NEEDED}
        description_text = None
        box = None
        wanted = [prefix + t for t in _NEEDED] + [prefix + 'robot_description']
        for msg in reader.messages(topics=wanted):
            decoded = reader.deserialize(msg.cdr, msg.msgtype)
            topic = msg.topic[len(prefix):]
            if topic == 'robot_description':
                description_text = decoded.data
            elif topic == 'markers':
                if box is None:
                    cube = next((m for m in decoded.markers if m.ns == 'load'), None)
                    if cube is not None:
                        box = (float(cube.scale.x), float(cube.scale.y), float(cube.scale.z))
            else:
                data[topic][stamp_ns(decoded.header.stamp)] = decoded
        parameters = stored_parameters(reader.metadata.custom_data, bag)
        four_slings = prefix + 'load/sling_1/wrench' in names
    given = given_parameters(parameters, bag) if parameters else None
    params = DynamicsParams.from_parameters(given) if given is not None else None
    if description_text is not None:
        description = CraneDescription.from_urdf(description_text)
    elif params is not None:
        description = crane_description(
            params, NodeOptions.from_parameters(given or {}).frame_prefix)
    else:
        raise BagError(f"{bag}: holds neither robot_description nor the run's parameters: "
                       'the crane cannot be drawn')
    if box is None:
        box = params.load.size_m if params is not None else (0.5, 0.5, 0.5)
    stamps = sorted(set(data['joint_states']) & set(data['load/pose']) & set(data['load/hook']))
    if len(stamps) < 2:
        raise BagError(f'{bag}: fewer than two steps with joint_states, load/pose and load/hook')
    moving = [j.name for j in description.joints if j.kind != 'fixed']
    positions = []
    for t in stamps:
        js = data['joint_states'][t]
        given = dict(zip(js.name, (float(v) for v in js.position)))
        if description_text is None and params is not None:
            given = crane_joint_positions(params.crane, given['slew'], given['luff_cylinder'],
                                          given['boom_angle'], given['telescope'])
        missing = [name for name in moving if name not in given]
        if missing:
            raise BagError(f'{bag}: joint_states lack the URDF joints {", ".join(missing)}')
        positions.append(given)
    poses = [data['load/pose'][t].pose for t in stamps]
    return BagRun(
        t_s=np.array(stamps, dtype=np.float64) / NS, positions=positions,
        com=np.array([[p.position.x, p.position.y, p.position.z] for p in poses]),
        rotation=np.array([quaternion_matrix(from_ros_quaternion(p.orientation))
                           for p in poses]),
        hook=np.array([[h.point.x, h.point.y, h.point.z]
                       for h in (data['load/hook'][t] for t in stamps)]),
        box_m=box, description=description, four_slings=four_slings,
        slew=np.array([p.get('slew', 0.0) for p in positions]))


def _visual_faces(vis: Visual) -> list[Vec]:
    """Polygons (each (k, 3)) of a visual in its link frame."""
    if vis.shape == 'box':
        hx, hy, hz = (0.5 * v for v in vis.size)
        corners = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1)
                            for sz in (-1, 1)])
        index = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4),
                 (1, 3, 7, 5)]
        faces = [corners[list(f)] for f in index]
    else:
        radius, length = vis.size
        angles = np.linspace(0.0, 2 * math.pi, CYLINDER_SIDES, endpoint=False)
        ring = np.column_stack([radius * np.cos(angles), radius * np.sin(angles),
                                np.zeros(CYLINDER_SIDES)])
        low, high = ring - [0, 0, length / 2], ring + [0, 0, length / 2]
        faces = [np.array([low[i], low[(i + 1) % CYLINDER_SIDES], high[(i + 1) % CYLINDER_SIDES],
                           high[i]]) for i in range(CYLINDER_SIDES)] + [low, high]
    place = matrix(vis.xyz, quat_from_rpy(vis.rpy))
    return [f @ place[:3, :3].T + place[:3, 3] for f in faces]


def _box_faces(size: tuple[float, float, float]) -> list[Vec]:
    return _visual_faces(Visual('box', size, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                (0, 0, 0, 1)))


def _shade(rgba: tuple[float, ...], normal: Vec) -> tuple[float, float, float, float]:
    """A face's colour lit from above and the side (Lambert plus ambient)."""
    light = np.array([0.3, -0.4, 0.87])
    n = normal / max(float(np.linalg.norm(normal)), 1e-12)
    k = 0.55 + 0.45 * abs(float(n @ light))
    return (rgba[0] * k, rgba[1] * k, rgba[2] * k, rgba[3])


def _normal(face: Vec) -> Vec:
    return np.cross(face[1] - face[0], face[2] - face[0])


def _check_output(output: Path) -> None:
    if output.suffix.lower() not in ('.mp4', '.gif'):
        raise ParameterError(f'--output {output}: unknown video type {output.suffix!r}; '
                             'allowed: .mp4 or .gif')
    check_output(output, '--output', folder=False)


def ffmpeg_path() -> str | None:
    """The ffmpeg binary: imageio-ffmpeg's, else one on PATH, else None."""
    try:
        import imageio_ffmpeg
        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except (ImportError, RuntimeError):
        return shutil.which('ffmpeg')


class _GifWriter:
    """Frames into a GIF by Pillow, each quantised to a palette as it comes (a few hundred
    KB per frame in memory, not the RGBA frames matplotlib's PillowWriter keeps)."""

    def __init__(self, fps: int) -> None:
        self.fps = fps
        self._frames: list[Any] = []

    def setup(self, fig: Any, path: str, dpi: float) -> None:
        self._fig, self._path, self._dpi = fig, path, dpi

    def grab_frame(self) -> None:
        from PIL import Image
        self._fig.canvas.draw()
        rgba = np.asarray(self._fig.canvas.buffer_rgba())
        image = Image.fromarray(rgba[..., :3].copy())
        self._frames.append(image.quantize(colors=128, method=Image.Quantize.MEDIANCUT))

    def finish(self) -> None:
        first, *rest = self._frames
        # GIF delays are whole hundredths of a second.
        first.save(self._path, format='GIF', save_all=True, append_images=rest, loop=0,
                   duration=int(round(100.0 / self.fps)) * 10, disposal=1)


def animate_bag(bag: str | Path, output: str | Path, *, speed: float = 1.0, fps: int = 10,
                namespace: str | None = None, progress: bool = True,
                figure_in: tuple[float, float] = FIGURE_IN, dpi: int = DPI) -> AnimationResult:
    """Draw a bag's run into a video.

    Args:
        bag: bag folder or .mcap file of crane_sim's topics.
        output: FILE.mp4 or FILE.gif (replaced only once the new one is complete).
        speed: simulated seconds per video second (> 0).
        fps: video frames per second (1 .. 60).
        namespace: the crane's namespace (default the first that has the topics).
        progress: show a tqdm progress bar on stderr.
        figure_in, dpi: the figure's size (inch) and resolution (dots per inch).
    Returns:
        The file written, its frame count and length (s), and the wall time it took (s).
    Raises:
        ParameterError: speed or fps out of range, an unknown file type.
        AnimationError: the output cannot be written (OutputError: checked first).
        BagError: the bag is unreadable or not crane_sim's.
    """
    if not (math.isfinite(speed) and speed > 0):
        raise ParameterError(f'--speed = {speed!r} (simulated s per video s): allowed: > 0')
    if not 1 <= fps <= 60:
        raise ParameterError(f'--fps = {fps!r} frames/s: allowed: 1 .. 60')
    output = Path(output)
    _check_output(output)
    try:
        run = read_run(bag, namespace)
    except DescriptionError as err:
        raise BagError(f'{bag}: {err}') from err
    started = time.perf_counter()
    note = ''
    use_gif = output.suffix.lower() == '.gif'
    ffmpeg = None if use_gif else ffmpeg_path()
    if not use_gif and ffmpeg is None:
        output = output.with_suffix('.gif')
        _check_output(output)
        use_gif = True
        note = 'no ffmpeg found (imageio-ffmpeg or PATH): written as GIF'

    frame_dt = speed / fps
    span = run.t_s[-1] - run.t_s[0]
    n_frames = int(math.floor(span / frame_dt + 1e-9)) + 1
    frame_t = run.t_s[0] + frame_dt * np.arange(n_frames)
    rows = np.clip(np.searchsorted(run.t_s, frame_t + 1e-9, side='right') - 1, 0,
                   len(run.t_s) - 1)

    temp = output.with_name(f'.{output.stem}.partial{output.suffix}')
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        _render(run, rows, frame_t, temp, fps=fps, speed=speed, gif=use_gif, ffmpeg=ffmpeg,
                figure_in=figure_in, dpi=dpi, progress=progress)
        os.replace(temp, output)
    except OSError as err:
        raise AnimationError(f'--output {output}: cannot write: {err.strerror or err}') from err
    except Exception as err:
        if type(err).__name__ == 'CalledProcessError':
            raise AnimationError(f'--output {output}: ffmpeg failed ({err})') from err
        raise
    finally:
        temp.unlink(missing_ok=True)
    return AnimationResult(output, n_frames, n_frames / fps, time.perf_counter() - started,
                           note)


class FrameDrawer:
    """Draws one frame of the crane, its rope, the load and the hook's trail, as `crane-sim
    animate` draws every frame (and the environments' render() theirs).

    Args:
        description: the crane's URDF (links placed by ForwardKinematics).
        box_m: the load box's size (3,), m.
        four_slings: draw four slings from the hook (the hook block) to the box's top corners.
        half_m: half the view's width in x and y, m; z_low_m, z_high_m: its floor and top, m.
        figure_in: the figure's size, inches; dpi: its dots per inch.
    """

    def __init__(self, description: CraneDescription, box_m: tuple[float, float, float],
                 four_slings: bool, half_m: float, z_low_m: float, z_high_m: float,
                 figure_in: tuple[float, float], dpi: int) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.ticker import MaxNLocator
        from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

        self.fk = ForwardKinematics(description)
        self.links = [(link.name, [(face, vis.rgba) for vis in link.visuals
                                   for face in _visual_faces(vis)])
                      for link in description.links if link.visuals]
        self.box_faces = _box_faces(box_m)
        self.tip_link = next(j.child for j in description.joints
                             if j.child.endswith('boom_tip'))
        self.corners = np.array([[sx * box_m[0] / 2, sy * box_m[1] / 2, box_m[2] / 2]
                                 for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))])
        self.four_slings = four_slings
        self.half, self.z_low, self.z_high = half_m, z_low_m, z_high_m
        fig = Figure(figsize=figure_in, dpi=dpi)
        self.canvas = FigureCanvasAgg(fig)
        self.fig = fig
        ax: Any = fig.add_axes((0.04, 0.03, 0.94, 0.90), projection='3d')   # an Axes3D
        ax.set_box_aspect((2 * half_m, 2 * half_m, z_high_m - z_low_m), zoom=1.0)
        ax.computed_zorder = False
        ax.zaxis.set_pane_color((0.80, 0.85, 0.78, 1.0))   # the floor: the ground, or below
        ax.set_xlabel('x, m', labelpad=0)
        ax.set_ylabel('y, m', labelpad=0)
        ax.set_zlabel('z, m', labelpad=0)
        ax.tick_params(labelsize=7, pad=0)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):   # few ticks: axis text is most of a frame
            axis.set_major_locator(MaxNLocator(4))
        self.ax = ax
        self.trail = Line3DCollection([], linewidths=1.5, zorder=1)
        self.bodies = Poly3DCollection([], edgecolor=(0.15, 0.15, 0.15, 0.35), linewidths=0.3,
                                       zorder=2)
        ax.add_collection3d(self.trail, autolim=False)
        ax.add_collection3d(self.bodies, autolim=False)
        (self.rope,) = ax.plot([], [], [], color='black', linewidth=1.0, zorder=3)
        self.slings = Line3DCollection([], colors='black', linewidths=0.7, zorder=3)
        ax.add_collection3d(self.slings, autolim=False)
        self.title = fig.text(0.02, 0.95, '', fontsize=10, family='monospace')

    def crane_points(self, positions: dict[str, float]) -> Vec:
        """Every vertex of the crane's visuals at joint positions (k, 3), m."""
        poses = self.fk.link_poses(positions)
        return np.concatenate([face @ poses[name][:3, :3].T + poses[name][:3, 3]
                               for name, link_faces in self.links for face, _ in link_faces])

    def draw(self, positions: dict[str, float], com: Vec, rotation: Vec, hook: Vec,
             slew_rad: float, trail: Vec, title: str) -> None:
        """Draw one frame: the crane at joint positions, the load's centre of mass com (3,) and
        rotation (3, 3) (body to world), the rope's end hook (3,), the view turned with the
        slew, the hook's recent path trail (m, 3) (oldest first), the title text."""
        poses = self.fk.link_poses(positions)
        faces, colors = [], []
        for name, link_faces in self.links:
            pose = poses[name]
            for face, rgba in link_faces:
                world = face @ pose[:3, :3].T + pose[:3, 3]
                faces.append(world)
                colors.append(_shade(rgba, _normal(world)))
        for face in self.box_faces:
            world = face @ rotation.T + com
            faces.append(world)
            colors.append(_shade(BOX_RGBA, _normal(world)))
        self.bodies.set_verts(faces)
        self.bodies.set_facecolor(colors)
        tip = poses[self.tip_link][:3, 3]
        self.rope.set_data_3d([tip[0], hook[0]], [tip[1], hook[1]], [tip[2], hook[2]])
        if self.four_slings:
            self.slings.set_segments([[hook, com + rotation @ c] for c in self.corners])
        segments = np.stack([trail[:-1], trail[1:]], axis=1) if len(trail) > 1 \
            else np.zeros((0, 2, 3))
        alpha = np.linspace(0.05, 0.9, len(segments)) if len(segments) else np.zeros(0)
        self.trail.set_segments(list(segments))
        self.trail.set_color([(0.85, 0.15, 0.1, a) for a in alpha])
        cx, cy = _centre(np.vstack(faces))
        self.ax.set_xlim(cx - self.half, cx + self.half)
        self.ax.set_ylim(cy - self.half, cy + self.half)
        self.ax.set_zlim(self.z_low, self.z_high)
        self.ax.view_init(elev=22.0, azim=math.degrees(slew_rad) - 60.0)
        self.title.set_text(title)

    def rgb(self) -> npt.NDArray[np.uint8]:
        """The frame drawn last as an RGB image (height, width, 3)."""
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()


BOX_RGBA = (0.2, 0.4, 0.85, 1.0)
"""The load box's colour."""


def _centre(points: Vec) -> Vec:
    return 0.5 * (points[:, :2].min(axis=0) + points[:, :2].max(axis=0))


def _render(run: BagRun, rows: npt.NDArray[np.int64], frame_t: Vec, path: Path, *, fps: int,
            speed: float, gif: bool, ffmpeg: str | None, figure_in: tuple[float, float],
            dpi: int, progress: bool) -> None:
    import matplotlib
    from matplotlib.animation import FFMpegWriter
    from tqdm import tqdm

    drawer = FrameDrawer(run.description, run.box_m, run.four_slings, 1.0, 0.0, 1.0,
                         figure_in, dpi)
    # The view follows the load and the crane in x and y (centred on the box around both), the
    # ground at its floor, on one scale in x, y, z, large enough to hold them at every
    # (sampled) step.
    sample = np.unique(rows)[::5]
    z_low = min(0.0, float(run.com[:, 2].min()) - max(run.box_m))
    half, z_high = 0.0, 0.0
    for k in sample:
        points = np.vstack([drawer.crane_points(run.positions[int(k)]),
                            run.com[k] - max(run.box_m), run.com[k] + max(run.box_m)])
        half = max(half, float(np.abs(points[:, :2] - _centre(points)).max()))
        z_high = max(z_high, float(points[:, 2].max()))
    half *= 1.05
    z_high += 0.05 * (z_high - z_low)
    drawer.half, drawer.z_low, drawer.z_high = half, z_low, z_high
    drawer.ax.set_box_aspect((2 * half, 2 * half, z_high - z_low), zoom=1.0)
    fig = drawer.fig

    writer: Any
    if gif:
        writer = _GifWriter(fps)
    else:
        matplotlib.rcParams['animation.ffmpeg_path'] = ffmpeg
        writer = FFMpegWriter(fps=fps, codec='libx264',
                              extra_args=['-pix_fmt', 'yuv420p', '-crf', '26'])
    trail_steps = max(2, int(round(TRAIL_S / max(float(np.median(np.diff(run.t_s))), 1e-9))))
    writer.setup(fig, str(path), dpi)
    for frame, (k, t) in enumerate(tqdm(list(zip(rows, frame_t)), desc='animate',
                                        unit='frame', disable=not progress, mininterval=1.0)):
        drawer.draw(run.positions[k], run.com[k], run.rotation[k], run.hook[k],
                    float(run.slew[k]), run.hook[max(0, k - trail_steps):k + 1],
                    f't = {t:5.1f} s   x{speed:g}   frame {frame + 1}/{len(rows)}')
        writer.grab_frame()
    writer.finish()
