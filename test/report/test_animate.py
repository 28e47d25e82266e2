"""crane-sim animate: a short offline bag to GIF and MP4, decoded back; bad input."""
from __future__ import annotations

import math
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from crane_sim.bag.writer import BagWriter
from crane_sim.cli import main
from crane_sim.report import animate
from crane_sim.report.animate import animate_bag
from crane_sim.runs.offline import serialize, write_trajectory_bag
from crane_sim.runs.trajectory import PARAMETERS_KEY, parameters_yaml

REPO = Path(__file__).resolve().parents[2]
DURATION_S = 3.0


@pytest.fixture(scope='module')
def bag(tmp_path_factory):  # type: ignore[no-untyped-def]
    """3 s of the paper's cycle (the slew is moving), offline, with the run's parameters."""
    from crane_sim.model.scenario import load_scenario
    from crane_sim.model.system import simulate
    sc = load_scenario([REPO / 'config' / 'paper_cycle.yaml'])
    run = simulate(sc.dynamics, sc.cycle, duration_s=DURATION_S, method='fixed_step')
    return write_trajectory_bag(tmp_path_factory.mktemp('anim') / 'bag', sc.dynamics, run,
                                custom_data={PARAMETERS_KEY: parameters_yaml(sc.parameters)})


def _frames(speed: float, fps: int) -> int:
    return int(math.floor(DURATION_S * fps / speed + 1e-9)) + 1


def test_gif_has_one_frame_per_period_of_simulated_time(bag, tmp_path):  # type: ignore[no-untyped-def]  # noqa: E501
    out = tmp_path / 'run.gif'
    result = animate_bag(bag, out, speed=1.0, fps=5, progress=False)
    assert result.path == out and result.frames == _frames(1.0, 5) == 16
    with Image.open(out) as gif:
        assert gif.n_frames == 16
        assert gif.size == (640, 480)
        durations = []
        pixels = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info['duration'])
            pixels.append(np.asarray(gif.convert('RGB'), dtype=float))
    assert durations == [200] * 16              # 1 / fps
    # The crane moves: first and last frames differ; a frame is not blank.
    assert np.abs(pixels[0] - pixels[-1]).mean() > 0.5
    assert pixels[0].std() > 10.0
    assert not list(tmp_path.glob('.*partial*'))


def test_mp4_decodes_with_frames_and_duration_of_speed_and_fps(bag, tmp_path):  # type: ignore[no-untyped-def]  # noqa: E501
    out = tmp_path / 'run.mp4'
    assert main(['animate', str(bag), '--output', str(out), '--speed', '2', '--fps', '10']) == 0
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == _frames(2.0, 10) == 16
    assert seconds == pytest.approx(16 / 10, abs=0.11)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert tuple(meta['size']) == (640, 480)
    first = np.frombuffer(next(reader), dtype=np.uint8)
    assert first.std() > 10.0
    reader.close()


def test_mp4_without_ffmpeg_falls_back_to_gif(bag, tmp_path, monkeypatch):  # type: ignore[no-untyped-def]  # noqa: E501
    monkeypatch.setattr(animate, 'ffmpeg_path', lambda: None)
    result = animate_bag(bag, tmp_path / 'run.mp4', speed=3.0, fps=2, progress=False)
    assert result.path == tmp_path / 'run.gif' and 'GIF' in result.note
    with Image.open(result.path) as gif:
        assert gif.n_frames == _frames(3.0, 2) == 3


def _foreign_bag(path: Path) -> Path:
    with BagWriter(path) as writer:
        topic = writer.add_topic('/chatter', 'std_msgs/msg/String')
        writer.write(topic, 0, serialize('std_msgs/msg/String', {'data': 'hello'}))
    return path


@pytest.mark.parametrize('case, words', [
    ('foreign', 'not a crane_sim bag'),
    ('missing', 'does not exist'),
    ('under /proc', 'cannot write in /proc'),
    ('file as folder', 'is a file, and a folder is wanted'),
    ('suffix', "unknown video type '.avi'"),
    ('speed', '--speed = 0.0'),
])
def test_bad_input_is_one_line_and_keeps_the_old_file(bag, tmp_path, capsys, case, words):  # type: ignore[no-untyped-def]  # noqa: E501
    old = tmp_path / 'old.gif'
    old.write_bytes(b'old animation')
    source, output, extra = str(bag), str(old), []
    if case == 'foreign':
        source = str(_foreign_bag(tmp_path / 'foreign'))
    elif case == 'missing':
        source = str(tmp_path / 'nothing')
    elif case == 'under /proc':
        output = '/proc/crane_sim_absent/x.mp4'
    elif case == 'file as folder':
        output = str(old / 'x.mp4')
    elif case == 'suffix':
        output = str(tmp_path / 'x.avi')
    else:
        extra = ['--speed', '0']
    assert main(['animate', source, '--output', output, *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('crane-sim: error:') and '\n' not in err, err
    assert words in err, err
    assert old.read_bytes() == b'old animation'


def test_a_bag_without_robot_description_is_drawn_from_its_parameters(bag, tmp_path):  # type: ignore[no-untyped-def]  # noqa: E501
    """Bags written before robot_description existed: the URDF of the stored parameters."""
    from crane_sim.bag.reader import BagReader
    old = tmp_path / 'old_bag'
    with BagReader(bag) as reader, BagWriter(old, custom_data=reader.metadata.custom_data) as out:
        ids = {t.name: out.add_topic(t.name, t.msgtype) for t in reader.topics
               if t.name != '/robot_description'}
        for msg in reader.messages(topics=list(ids)):
            out.write(ids[msg.topic], msg.log_time_ns, msg.cdr)
    run = animate.read_run(old)
    assert [link.name for link in run.description.links][:2] == ['world', 'base_link']
    result = animate_bag(old, tmp_path / 'old.gif', speed=3.0, fps=2, progress=False)
    assert result.frames == _frames(3.0, 2)
