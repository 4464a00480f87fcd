"""The H.264 encoders an MP4 can be written with: x264 (libx264, on the CPU, the default) or
NVENC (h264_nvenc, the GPU's video encoder where it has one), the ffmpeg command line of one
encoder process, and the probe that says whether NVENC works on this machine."""
from __future__ import annotations

import functools
import os
import re
import subprocess
from fractions import Fraction

from gpumorph.errors import UsageError
from gpumorph.signals import held_signals

__all__ = ["ENCODERS", "crf_of", "encoder_command", "ffmpeg_executable", "nvenc_unavailable_reason", "require_encoder"]

ENCODERS = ("x264", "nvenc")
_CODECS = {"x264": "libx264", "nvenc": "h264_nvenc"}
# x264's presets mapped onto NVENC's seven (p1 fastest .. p7 slowest; p4 is NVENC's default)
_NVENC_PRESETS = {"ultrafast": "p1", "superfast": "p1", "veryfast": "p2", "faster": "p3", "fast": "p3",
                  "medium": "p4", "slow": "p5", "slower": "p6", "veryslow": "p7"}
_NO_NVENC_GPU = ("NVENC needs an NVIDIA GPU that has a video encoder (L4, A10, RTX ...); "
                 "H100 and A100 have none")


def ffmpeg_executable() -> str:
    """The ffmpeg binary that writes MP4s: imageio-ffmpeg's (IMAGEIO_FFMPEG_EXE overrides it)."""
    import imageio_ffmpeg

    # Its first call runs `ffmpeg -version`: an interruption inside that Popen, after the fork,
    # left the process running; it waits until the call is done.
    with held_signals():
        return imageio_ffmpeg.get_ffmpeg_exe()


def crf_of(quality: int) -> int:
    """x264's constant rate factor for MP4 quality 0-10, as imageio-ffmpeg maps it (10: 0)."""
    return int((1 - quality / 10.0) * 51)


def encoder_command(path, size, pixel_format: str, fps: float, quality: int, preset: str,
                    encoder: str = "x264", threads: int | None = None) -> list[str]:
    """The ffmpeg command that reads raw frames of ``size`` = (width, height) in
    ``pixel_format`` (yuv420p, rgb24, rgba) from stdin and writes an H.264 yuv420p MP4 at
    ``path``: the settings of :class:`VideoWriter` (imageio-ffmpeg's command: the same frame
    rate as a fraction, crf, preset); ``threads``: x264's threads (None: x264's own choice)."""
    rate = Fraction(fps).limit_denominator()
    command = [ffmpeg_executable(), "-y", "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{size[0]}x{size[1]}",
               "-pix_fmt", pixel_format, "-r", str(rate), "-i", "-", "-an", "-vcodec", _CODECS[encoder],
               "-pix_fmt", "yuv420p"]
    crf = crf_of(quality)
    if encoder == "x264":
        command += ["-crf", str(crf), "-preset", preset]
        if threads is not None:
            command += ["-threads", str(int(threads))]
    else:
        # constant quality: NVENC's cq 1-51 stands for x264's crf (its cq 0 means "automatic")
        command += ["-preset", _NVENC_PRESETS.get(preset, "p4"), "-rc", "vbr", "-cq", str(max(1, crf)), "-b:v", "0"]
    return command + ["-v", "error", os.fspath(path)]


@functools.lru_cache(maxsize=None)
def nvenc_unavailable_reason() -> str | None:
    """None where ffmpeg's h264_nvenc works here (a one-frame test encode succeeds), else why
    not, in words. Asked once per process."""
    executable = ffmpeg_executable()
    try:
        listed = subprocess.run([executable, "-hide_banner", "-encoders"], capture_output=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as error:
        return f"ffmpeg ({executable}) could not be run: {error}"
    if b"h264_nvenc" not in listed.stdout:
        return f"this ffmpeg ({os.path.basename(executable)}) has no h264_nvenc encoder"
    probe = [executable, "-hide_banner", "-v", "error", "-f", "lavfi", "-i", "color=black:s=256x256:r=30",
             "-frames:v", "1", "-c:v", "h264_nvenc", "-f", "null", "-"]
    try:
        result = subprocess.run(probe, capture_output=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as error:
        return f"a test encode with h264_nvenc did not finish ({error}); {_NO_NVENC_GPU}"
    if result.returncode == 0:
        return None
    lines = [re.sub(r"^(\[[^\]]*\]\s*)+", "", line).strip()
             for line in result.stderr.decode(errors="replace").splitlines()]
    first = next((line for line in lines if line), f"exit status {result.returncode}")
    return f"a test encode with h264_nvenc failed ({first}); {_NO_NVENC_GPU}"


def require_encoder(encoder: str) -> str:
    """``encoder`` checked: one of ENCODERS, and for nvenc one that works here (UsageError that
    says why not)."""
    if encoder not in ENCODERS:
        raise UsageError(f"encoder {encoder!r} is not one of {', '.join(ENCODERS)}")
    if encoder == "nvenc":
        reason = nvenc_unavailable_reason()
        if reason is not None:
            raise UsageError(f"NVENC is not available here: {reason}")
    return encoder
