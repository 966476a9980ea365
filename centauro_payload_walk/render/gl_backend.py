"""Which offscreen OpenGL MuJoCo renders with: EGL (Mesa's software EGL works without a GPU), else OSMesa.

MuJoCo and PyOpenGL fix their platform when first imported, so each candidate is tried in a child process and the
winner is set in MUJOCO_GL / PYOPENGL_PLATFORM before this process imports mujoco.
"""

from __future__ import annotations

import os
import subprocess
import sys

from centauro_payload_walk.errors import RenderError

CANDIDATES = ("egl", "osmesa")
_PROBE = "import mujoco; context = mujoco.GLContext(16, 16); context.make_current(); context.free()"
_HINT = ("install Mesa's EGL (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri) or OSMesa (libosmesa6), "
         "or set MUJOCO_GL to a working backend")


def probe(backend: str, timeout_s: float = 60.0) -> str | None:
    """None if MuJoCo can make an offscreen context with `backend`, else the reason (last line of its error)."""
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        done = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True,
                              timeout=timeout_s, check=False)
    except (OSError, subprocess.TimeoutExpired) as err:
        return str(err)
    if done.returncode == 0:
        return None
    lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit status {done.returncode}"


def select_gl_backend(candidates: tuple[str, ...] | None = None) -> str:
    """Sets and returns the first working backend, MUJOCO_GL's first if set; RenderError if none works."""
    requested = os.environ.get("MUJOCO_GL")
    if "mujoco" in sys.modules:  # its platform is fixed already (e.g. by a test session): keep what it has
        if requested:
            return requested
        raise RenderError("mujoco was imported without MUJOCO_GL: set MUJOCO_GL=egl (or osmesa) before the import")
    order = candidates or tuple(dict.fromkeys([requested, *CANDIDATES] if requested else CANDIDATES))
    failures = []
    for backend in order:
        reason = probe(backend)
        if reason is None:
            os.environ["MUJOCO_GL"] = backend
            os.environ["PYOPENGL_PLATFORM"] = backend
            return backend
        failures.append(f"{backend}: {reason}")
    raise RenderError(f"no offscreen OpenGL for MuJoCo ({'; '.join(failures)}); {_HINT}")
