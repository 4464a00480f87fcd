"""Headless OpenGL contexts (EGL; OSMesa through ctypes) and what a context can render."""
from __future__ import annotations

import ctypes
import ctypes.util
import re

import moderngl

from gpumorph.errors import RenderError, UsageError

__all__ = [
    "BACKENDS",
    "REQUIRED_GL_VERSION",
    "OSMesaLoader",
    "check_image_size",
    "color_target",
    "create_context",
    "create_egl_context",
    "create_osmesa_context",
    "image_size_limits",
    "max_image_size",
    "msaa_samples",
]

BACKENDS = ("auto", "egl", "osmesa")
# SSBOs and gl_PrimitiveID in the fragment stage.
REQUIRED_GL_VERSION = 430

_MISSING_PACKAGES_HINT = (
    "install the Debian packages libegl1 libgl1 (EGL) or libosmesa6 (OSMesa), "
    "e.g. apt-get install -y --no-install-recommends libegl1 libgl1 libosmesa6"
)


class OSMesaLoader:
    """moderngl's loader protocol over Debian's libOSMesa.so.8 (glcontext has no OSMesa backend).

    library: the shared library to load (default: libOSMesa.so.8, then what ctypes finds).
    The context draws into its own framebuffers; OSMesa's buffer is a 1x1 placeholder.
    Raises RenderError where the library is missing or makes no OpenGL 4.3+ core context.
    """

    _FORMAT, _RGBA = 0x22, 0x1908
    _DEPTH_BITS, _STENCIL_BITS = 0x30, 0x31
    _PROFILE, _CORE_PROFILE = 0x33, 0x34
    _MAJOR, _MINOR = 0x36, 0x37
    _UNSIGNED_BYTE = 0x1401

    def __init__(self, library: str | None = None):
        names = [library] if library else ["libOSMesa.so.8", ctypes.util.find_library("OSMesa"), "libOSMesa.so"]
        self._lib = None
        errors = []
        for candidate in filter(None, names):
            try:
                self._lib = ctypes.CDLL(candidate)
                break
            except OSError as error:
                errors.append(str(error))
        if self._lib is None:
            raise RenderError(f"OSMesa library not found ({'; '.join(errors) or 'no candidates'})")
        lib = self._lib
        lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
        lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
        lib.OSMesaMakeCurrent.restype = ctypes.c_ubyte
        lib.OSMesaMakeCurrent.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_int]
        lib.OSMesaGetProcAddress.restype = ctypes.c_void_p
        lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
        lib.OSMesaDestroyContext.restype = None
        lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
        attributes = [
            self._FORMAT, self._RGBA, self._DEPTH_BITS, 24, self._STENCIL_BITS, 8,
            self._PROFILE, self._CORE_PROFILE, self._MAJOR, 4, self._MINOR, 5, 0,
        ]  # fmt: skip
        self._context = None
        for major, minor in ((4, 5), (4, 3)):
            attributes[9], attributes[11] = major, minor
            self._context = lib.OSMesaCreateContextAttribs((ctypes.c_int * len(attributes))(*attributes), None)
            if self._context:
                break
        if not self._context:
            raise RenderError("OSMesaCreateContextAttribs could not make an OpenGL 4.3+ core context")
        self._buffer = ctypes.create_string_buffer(4)
        self._make_current()

    def _make_current(self):
        if not self._lib.OSMesaMakeCurrent(self._context, self._buffer, self._UNSIGNED_BYTE, 1, 1):
            raise RenderError("OSMesaMakeCurrent failed")

    def load_opengl_function(self, name: str) -> int:
        return self._lib.OSMesaGetProcAddress(name.encode("ascii")) or 0

    def __enter__(self):
        self._make_current()

    def __exit__(self, *args):
        pass

    def release(self):
        if self._context:
            self._lib.OSMesaDestroyContext(self._context)
            self._context = None


def create_egl_context(device_index: int | None = None) -> moderngl.Context:
    """An EGL context (device_index picks the EGL device); RenderError where EGL fails."""
    try:
        return moderngl.create_standalone_context(
            backend="egl", require=REQUIRED_GL_VERSION, device_index=device_index
        )
    except Exception as error:  # glcontext raises bare Exception subclasses for every failure
        # an index past the devices EGL lists is the caller's mistake, not missing packages
        found = re.search(r"requested device index (\d+), but found (\d+) devices", str(error))
        if found and int(found.group(2)) > 0:
            index, count = map(int, found.groups())
            raise UsageError(f"GL device index {index} is not there: EGL lists {count} device(s), "
                             f"0 to {count - 1}") from None
        raise RenderError(f"EGL: {error}".strip()) from None


def create_osmesa_context() -> moderngl.Context:
    """An OSMesa context through :class:`OSMesaLoader`; RenderError where OSMesa fails."""
    loader = OSMesaLoader()
    try:
        moderngl.init_context(loader=loader)
        ctx = moderngl.get_context()
    except Exception as error:
        loader.release()
        raise RenderError(f"OSMesa: {error}") from None
    return ctx


def create_context(backend: str = "auto", device_index: int | None = None) -> moderngl.Context:
    """A headless OpenGL 4.3+ context: the one place where gpumorph makes one.

    backend: ``"egl"`` (NVIDIA's driver on a GPU machine, Mesa llvmpipe without one; device_index
    picks the EGL device), ``"osmesa"`` (Mesa's off-screen library, CPU only) or ``"auto"`` (EGL,
    then OSMesa). Raises RenderError naming the Debian packages to install when none works.
    """
    if backend not in BACKENDS:
        raise UsageError(f"GL backend {backend!r} is not one of {', '.join(BACKENDS)}")
    if device_index is not None:
        if backend == "osmesa":
            raise UsageError("a GL device index applies to the EGL backend only, not osmesa")
        if int(device_index) < 0:
            raise UsageError(f"GL device index {device_index} must be >= 0")
        device_index = int(device_index)
    # Looked up at call time, so that a test can stand in for either route.
    routes = {"egl": lambda: create_egl_context(device_index), "osmesa": create_osmesa_context}
    order = ["egl", "osmesa"] if backend == "auto" else [backend]
    if backend == "auto" and device_index is not None:
        order = ["egl"]
    failures = []
    for route in order:
        try:
            ctx = routes[route]()
        except RenderError as error:
            failures.append(str(error))
            continue
        if ctx.version_code < REQUIRED_GL_VERSION:
            version = ctx.version_code
            ctx.release()
            failures.append(f"{route}: OpenGL {version // 100}.{version % 100 // 10} is below the 4.3 needed")
            continue
        # moderngl queries ctx.info once, on first use, from whichever context is current then.
        with ctx:
            _ = ctx.info
        return ctx
    raise RenderError(f"no headless OpenGL context could be made ({'; '.join(failures)}); {_MISSING_PACKAGES_HINT}")


# An image must fit each of these, per side: the YUV pass samples the frame as a texture, the
# frame is drawn into renderbuffers, and the viewport covers it.
_SIZE_LIMITS = ("GL_MAX_TEXTURE_SIZE", "GL_MAX_RENDERBUFFER_SIZE", "GL_MAX_VIEWPORT_DIMS")
# Where a context reports none of them (OpenGL guarantees at least this much).
_FALLBACK_IMAGE_SIZE = 4096


def image_size_limits(ctx: moderngl.Context) -> dict[str, int]:
    """The context's limits on an image's side in pixels, by GL name (those it reports, > 0);
    GL_MAX_VIEWPORT_DIMS gives the smaller of its two.

    From ``ctx.info``, which moderngl reads once (:func:`create_context` reads it with the
    context current), so this needs no current context, and must not enter one: moderngl
    contexts do not nest.
    """
    info = ctx.info
    limits = {}
    for name in _SIZE_LIMITS:
        value = info.get(name)
        if isinstance(value, (tuple, list)):
            value = min(value) if value else 0
        if value and int(value) > 0:
            limits[name] = int(value)
    return limits


def max_image_size(ctx: moderngl.Context) -> int:
    """The largest width and height, in pixels, that a Renderer on ``ctx`` may have."""
    limits = image_size_limits(ctx)
    return min(limits.values()) if limits else _FALLBACK_IMAGE_SIZE


def check_image_size(ctx: moderngl.Context, size) -> None:
    """UsageError naming the limit where an image of ``size = (width, height)`` is larger than
    ``ctx`` can render (:func:`image_size_limits`)."""
    width, height = size
    limit = max_image_size(ctx)
    if max(width, height) <= limit:
        return
    names = [name for name, value in image_size_limits(ctx).items() if value == limit]
    device = ctx.info.get("GL_RENDERER", "this OpenGL device")
    raise UsageError(
        f"size {width}x{height} exceeds the largest image {device} can render ({limit} px per side"
        + (f": {', '.join(names)})" if names else ")")
    )


def msaa_samples(ctx: moderngl.Context, samples: int) -> int:
    """The MSAA sample count a Renderer on ``ctx`` draws with when asked for ``samples``.

    0 or 1: 0 (no multisampling). More: the largest power of two not above ``samples`` nor the
    context's GL_MAX_SAMPLES (multisampled targets take power-of-two counts), e.g. 3 -> 2, and
    64 -> 4 on llvmpipe. Negative: UsageError.
    """
    try:
        samples = int(samples)
    except (TypeError, ValueError):
        raise UsageError(f"samples {samples!r} must be a whole number") from None
    if samples < 0:
        raise UsageError(f"samples {samples} must be >= 0")
    most = min(samples, int(ctx.max_samples))
    return 1 << (most.bit_length() - 1) if most > 1 else 0


def color_target(ctx: moderngl.Context, size, samples: int, keep) -> moderngl.Framebuffer:
    """A framebuffer with one RGBA8 renderbuffer of ``size`` and ``samples`` (``keep(obj)``
    takes each GL object made, for its owner to release); UsageError where the driver refuses."""
    width, height = size
    color = keep(ctx.renderbuffer((width, height), 4, samples=samples))
    try:
        return keep(ctx.framebuffer(color_attachments=[color]))
    except moderngl.Error as error:
        # Within every limit GL reports, yet refused: more memory than the driver allocates.
        _ = ctx.error  # clears the error flag the refusal may have left
        gib = width * height * 4 * max(samples, 1) / 2**30
        what = f"size {width}x{height}" + (f" with {samples} samples" if samples else "")
        device = ctx.info.get("GL_RENDERER", "this OpenGL device")
        remedy = "fewer samples or a smaller size" if samples else "a smaller size"
        raise UsageError(f"{what} ({gib:.1f} GiB of pixels) is more than {device} can allocate "
                         f"({error}): use {remedy}") from None
