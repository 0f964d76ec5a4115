"""``robosquad run --gif/--mp4/--html/--mcap``: the hooks ``run`` calls (:mod:`robosquad.cli`)."""

from __future__ import annotations

from pathlib import Path

from .common import CliError


def write_exports(result, out_dir: Path, flags: dict[str, bool]) -> list[Path]:
    """Write animation.gif / animation.mp4 / replay.html into ``out_dir`` as asked (each
    atomically, by the export itself)."""
    from ..export import export_gif, export_html, export_mp4

    out_dir = Path(out_dir)
    written = []
    for key, name, fn in (
        ("gif", "animation.gif", export_gif),
        ("mp4", "animation.mp4", export_mp4),
        ("html", "replay.html", export_html),
    ):
        if not flags.get(key):
            continue
        if key == "mp4":
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise CliError(
                    "--mp4 needs the ffmpeg that imageio-ffmpeg ships: "
                    "pip install 'robosquad[video]'"
                ) from None
        written.append(fn(result, out_dir / name).path)
    return written


def check_mcap(path: Path) -> None:
    """Fail before the run, not after it, when the ``ros`` extra is missing or the
    target is a folder."""
    if Path(path).is_dir():
        raise CliError(f"--mcap {path}: is a folder; expected a file name such as run.mcap")
    try:
        import mcap  # noqa: F401
        import mcap_ros2  # noqa: F401
    except ImportError:
        raise CliError(
            "--mcap needs the mcap and mcap-ros2-support packages: pip install 'robosquad[ros]'"
        ) from None


def write_mcap(result, path: Path) -> Path:
    """The run as ROS 2 messages in an MCAP file (docs/ros.md), written atomically."""
    from ..export import export_mcap
    from .common import run_metadata

    meta = {k.removeprefix("robosquad."): v for k, v in run_metadata(result).items()}
    return export_mcap(result, path, meta).path
