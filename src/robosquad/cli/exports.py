"""``robosquad run --gif/--mp4/--html``: the hook ``run`` calls (see :mod:`robosquad.cli`)."""

from __future__ import annotations

from pathlib import Path

from .common import CliError, atomic_write_with


def write_exports(result, out_dir: Path, flags: dict[str, bool]) -> list[Path]:
    """Write animation.gif / animation.mp4 / replay.html into ``out_dir`` as asked."""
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
        written.append(atomic_write_with(out_dir / name, lambda tmp, fn=fn: fn(result, tmp)))
    return written
