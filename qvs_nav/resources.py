"""Where qvs_nav's installed data lives: config/ in a source tree, share/qvs_nav/config
installed."""

import os
import sys
from pathlib import Path

_SOURCE_CONFIG = Path(__file__).resolve().parent.parent / "config"


def config_dir() -> Path:
    """The config directory of the shipped scenes and scenarios: the source tree's, or
    <prefix>/share/qvs_nav/config (a user's own come in by path and --scenarios)."""
    candidates = [_SOURCE_CONFIG]
    prefixes = [sys.prefix] + os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    candidates += [Path(p) / "share" / "qvs_nav" / "config" for p in prefixes if p]
    for candidate in candidates:
        if (candidate / "scenes").is_dir():
            return candidate
    raise FileNotFoundError(
        f"qvs_nav config directory not found; looked in {[str(c) for c in candidates]}"
    )


def scene_path(name_or_path: str) -> Path:
    """A scene file: an existing path as given, else config/scenes/<name>.yaml."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return path
    shipped = config_dir() / "scenes" / f"{name_or_path}.yaml"
    if not shipped.exists():
        raise FileNotFoundError(
            f"unknown scene {name_or_path!r}; shipped scenes: {', '.join(scene_names())}"
        )
    return shipped


def scene_names() -> list:
    """Names of the scenes shipped in config/scenes."""
    return sorted(p.stem for p in (config_dir() / "scenes").glob("*.yaml"))
