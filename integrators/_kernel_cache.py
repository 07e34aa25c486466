"""The name under which a compiled executor is cached on disk (numba's cache only watches the file
of the function it compiles: executors specialised to a kernel set must name the kernels' sources)."""

from __future__ import annotations

import hashlib
import inspect


def fingerprint(kern):
    """Hash of the qualnames and source files of a kernel set's kernels (12 hex digits)."""
    h = hashlib.sha256()
    files = set()
    for name in ("subflow", "generator", "exp_act", "stage_act", "dexpinv", "chart_monitor", "rhs"):
        f = getattr(kern, name, None)
        if f is None:
            continue
        py = getattr(f, "py_func", f)
        files.add(inspect.getsourcefile(py) or "")
        h.update(py.__qualname__.encode())
    for path in sorted(files):
        try:
            with open(path, "rb") as fh:
                h.update(fh.read())
        except OSError:
            h.update(path.encode())
    return h.hexdigest()[:12]
