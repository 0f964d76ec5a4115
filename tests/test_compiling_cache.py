"""A compiled function whose cache entry cannot be written still runs."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import textwrap

from .bounded import ROOT, TIMEOUT

_SCRIPT = textwrap.dedent("""
    import warnings
    warnings.simplefilter("always")
    from robosquad.compiling import njit

    @njit()
    def triple(x):
        return 3.0 * x

    print(triple(2.5))
""")


def _no_file_over(limit: int):
    def pre() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit: EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


def test_a_cache_that_cannot_be_written_is_a_warning_and_the_function_runs(tmp_path):
    # an empty cache folder, and no file of the process may grow past 64 bytes: numba's
    # index and code files for `triple` are larger, so its save fails (EFBIG), as on
    # a full disk or under a quota
    (tmp_path / "script.py").write_text(_SCRIPT)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, str(tmp_path / "script.py")], capture_output=True,
                          text=True, timeout=TIMEOUT, env=env, cwd=ROOT,
                          preexec_fn=_no_file_over(64))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["7.5"]
    assert "triple: compiled, but not saved in numba's cache" in proc.stderr
    assert "File too large" in proc.stderr
    assert "Traceback" not in proc.stderr
    # the failed writes left no partial file behind: an entry is all there or absent
    left = [p.name for p in (tmp_path / "cache").rglob("*") if p.is_file()]
    assert not [n for n in left if ".tmp." in n], left
