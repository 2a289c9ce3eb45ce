"""The OpenGL context: one offscreen EGL context per process, created on first use.

EGL needs no display server. On a machine without a GPU, Mesa's llvmpipe rasterises on the
CPU; where a GPU and its EGL driver are installed, EGL's default device is the GPU. Set
``GLCONTEXT_DEVICE_INDEX`` (read by moderngl's ``glcontext``) to choose another EGL device.

When the Python package or the system libraries are missing, :func:`gl_context` raises
:class:`RenderBackendError` with the command that fixes it, never a traceback from inside the
driver.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from vdanim.errors import VdanimError
from vdanim.render import shaders as s

__all__ = ["RenderBackendError", "APT_PACKAGES", "gl_context", "programs"]

#: Debian/Ubuntu packages that provide EGL and Mesa's drivers (llvmpipe on CPU).
APT_PACKAGES = ("libegl1", "libegl-mesa0", "libgl1-mesa-dri", "libgl1")

_INSTALL_HINT = (
    "install the system libraries with `sudo apt-get install " + " ".join(APT_PACKAGES) + "` "
    "(or run scripts/install-system-deps.sh from the repository)"
)


class RenderBackendError(VdanimError, RuntimeError):
    """OpenGL cannot be used here: a Python package or a system library is missing.

    The message says what to install.
    """


#: one context (and its programs) per thread: an EGL context is current in the thread that
#: made it, so a render in another thread (the editor's background render) needs its own
_local = threading.local()


#: the signals vdanim handles in Python (Ctrl-C, kill); held while Mesa works
HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@contextmanager
def signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM in this thread while OpenGL works; a signal that comes
    meanwhile is delivered when the block ends (and then raises as usual). Python's handlers
    interrupt system calls, and Mesa's shader compiler and llvmpipe's threads do not survive
    one interrupted mid-way: a Ctrl-C that landed there crashed the process (SIGSEGV, found by
    the soak test)."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, HELD_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def gl_context() -> Any:
    """Return this thread's shared ``moderngl.Context`` (EGL, OpenGL ≥ 3.3 core), creating it.

    Objects made in one thread's context (renderers, buffers) are used in that thread.
    """
    if getattr(_local, "context", None) is not None:
        return _local.context
    try:
        import moderngl
    except ImportError as exc:
        raise RenderBackendError(
            f"the renderer needs the Python package moderngl ({exc}); "
            "install it with `pip install moderngl`"
        ) from None
    try:
        with signals_held():
            ctx = moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as exc:  # glcontext raises bare Exceptions for missing libraries
        raise RenderBackendError(
            f"could not create an offscreen OpenGL 3.3 context through EGL ({exc}); "
            + _INSTALL_HINT
        ) from None
    _local.context = ctx
    _local.programs = {}
    return ctx


def programs() -> dict[str, Any]:
    """The compiled shader programs, by name, compiled once per thread (its context).

    ``mesh:TC`` for T (toon) and C (per-vertex colour) in {0, 1}, ``composite:OI`` for O
    (outline) and I (background image) in {0, 1}, ``outline`` (the lines alone, blended over
    the frame), ``background``, ``lines`` and ``dots``.
    """
    ctx = gl_context()
    if not _local.programs:
        with signals_held():
            _local.programs = _compile(ctx)
    return _local.programs


def _compile(ctx: Any) -> dict[str, Any]:
    _programs: dict[str, Any] = {}
    for toon in (False, True):
        for vcol in (False, True):
            header = "#version 330\n" + ("#define TOON\n" if toon else "")
            header += "#define VERTEX_COLOR\n" if vcol else ""
            _programs[f"mesh:{int(toon)}{int(vcol)}"] = ctx.program(
                vertex_shader=header + s.MESH_VS, fragment_shader=header + s.MESH_FS
            )
    gather = "#version 330\n#extension GL_ARB_texture_gather : enable\n"
    for outline in (False, True):
        for image in (False, True):
            header = gather + ("#define OUTLINE\n" if outline else "")
            header += "#define BACKGROUND_IMAGE\n" if image else ""
            _programs[f"composite:{int(outline)}{int(image)}"] = ctx.program(
                vertex_shader=s.FULLSCREEN_VS, fragment_shader=header + s.COMPOSITE_FS
            )
    _programs["outline"] = ctx.program(
        vertex_shader=s.FULLSCREEN_VS,
        fragment_shader=gather + "#define OUTLINE\n#define OUTLINE_ONLY\n" + s.COMPOSITE_FS)
    _programs["background"] = ctx.program(
        vertex_shader=s.FULLSCREEN_VS, fragment_shader=s.BACKGROUND_FS
    )
    _programs["lines"] = ctx.program(
        vertex_shader=s.OVERLAY_VS, geometry_shader=s.LINES_GS, fragment_shader=s.LINES_FS
    )
    _programs["dots"] = ctx.program(
        vertex_shader=s.OVERLAY_VS, geometry_shader=s.DOTS_GS, fragment_shader=s.DOTS_FS
    )
    return _programs


def renderer_name() -> str:
    """The OpenGL renderer string, e.g. ``'llvmpipe (LLVM 15.0.6, 256 bits)'``."""
    return str(gl_context().info["GL_RENDERER"])
