"""Where the shipped parameter files are: config/ beside the sources, or share/crane_sim."""
from __future__ import annotations

from pathlib import Path

PACKAGE = 'crane_sim'


def config_dir() -> Path:
    """The shipped config/ folder: beside the sources, or the installed share/crane_sim."""
    source = Path(__file__).resolve().parents[1] / 'config'
    if source.is_dir():
        return source
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(PACKAGE)) / 'config'


def config_file(name: str) -> Path:
    """A shipped params file by name (recorder.yaml, paper_cycle.yaml, ...)."""
    return config_dir() / name
