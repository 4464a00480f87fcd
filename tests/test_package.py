"""The installable package, and the rendered image against an independent rasterization."""
import json
import os
import pathlib
import subprocess
import sys
import zipfile

import imageio.v3 as iio
import numpy as np
import pytest

from gpumorph import Morph, gallery
from gpumorph.cli import main


ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel_names(tmp_path_factory):
    """The file names in a wheel built from this checkout."""
    folder = tmp_path_factory.mktemp("wheel")
    build = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(folder), str(ROOT)]
    # with this environment's setuptools where it can build wheels, else in pip's isolated
    # build environment (which needs the package index)
    results = [subprocess.run(build + ["--no-build-isolation"], capture_output=True, text=True, timeout=300)]
    if results[0].returncode != 0:
        results.append(subprocess.run(build, capture_output=True, text=True, timeout=300))
    if results[-1].returncode != 0 and "No matching distribution" in results[-1].stderr:
        pytest.skip("no package index to fetch setuptools from, and this environment cannot build wheels")
    assert results[-1].returncode == 0, results[-1].stderr[-2000:]
    wheel = next(folder.glob("gpumorph-*.whl"))
    return zipfile.ZipFile(wheel).namelist()


def test_wheel_holds_kernels_and_shaders(wheel_names):
    names = wheel_names
    assert "gpumorph/kernels/morph_kernels.py" in names
    assert "gpumorph/kernels/solver_kernels.py" in names and "gpumorph/kernels/frame_kernels.py" in names
    shaders = [n for n in names if n.startswith("gpumorph/shaders/") and n.endswith(".glsl")]
    assert len(shaders) >= 3
    assert any(n.endswith("entry_points.txt") for n in names)


def test_wheel_holds_every_subpackage(wheel_names):
    """pyproject.toml lists the packages one by one: a subpackage left out of the list would be
    missing from installs while every test of a source checkout passes."""
    packages = {path.parent.relative_to(ROOT).as_posix() for path in (ROOT / "gpumorph").rglob("__init__.py")}
    packages |= {"gpumorph/kernels", "gpumorph/shaders"}  # installed from the top-level folders
    assert {"gpumorph", "gpumorph/cli", "gpumorph/export", "gpumorph/farm"} <= packages
    missing = sorted(package for package in packages if f"{package}/__init__.py" not in wheel_names)
    assert not missing, f"not in the wheel (add them to pyproject.toml's packages): {missing}"
    modules = {path.relative_to(ROOT).as_posix() for path in (ROOT / "gpumorph").rglob("*.py")}
    assert not sorted(modules - set(wheel_names))


def rasterize(V, F, view, size):
    """Pixels whose centers lie inside some triangle (numpy, no OpenGL): (h, w) bool, row 0 on top."""
    (x0, x1, y0, y1), (w, h) = view, size
    covered = np.zeros((h, w), dtype=bool)
    px = x0 + (np.arange(w) + 0.5) / w * (x1 - x0)
    py = y1 - (np.arange(h) + 0.5) / h * (y1 - y0)
    for a, b, c in V[F]:
        lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
        cols = np.flatnonzero((px >= lo[0]) & (px <= hi[0]))
        rows = np.flatnonzero((py >= lo[1]) & (py <= hi[1]))
        if not len(cols) or not len(rows):
            continue
        X, Y = np.meshgrid(px[cols], py[rows])

        def edge(p, q):
            return (q[0] - p[0]) * (Y - p[1]) - (q[1] - p[1]) * (X - p[0])

        e0, e1, e2 = edge(a, b), edge(b, c), edge(c, a)
        inside = ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))
        covered[np.ix_(rows, cols)] |= inside
    return covered


@pytest.mark.parametrize("samples", [0, 4])
def test_render_with_explicit_view_matches_independent_rasterization(tmp_path, samples):
    pair = gallery.ring(1200, turns=1.0)
    pair.save(tmp_path / "pair.npz")
    count, frame, size = 5, 2, (640, 360)
    view = (-8.0, 8.0, -4.5, 4.5)
    code = main(["render", str(tmp_path / "pair.npz"), "-o", str(tmp_path / "f_####.png"), "--count", str(count),
                 "--size", "640x360", f"--view={','.join(map(str, view))}", "--samples", str(samples),
                 "--device", "cpu", "--background", "white"])
    assert code == 0
    image = iio.imread(tmp_path / f"f_{frame:04d}.png")
    assert image.shape[:2] == (360, 640)
    rendered = np.any(image[..., :3] != 255, axis=-1)
    V = Morph(pair, device="cpu", solver="direct").vertices(frame / (count - 1))
    expected = rasterize(V, pair.triangles, view, size)
    iou = (rendered & expected).sum() / (rendered | expected).sum()
    assert iou >= 0.97, iou


@pytest.mark.parametrize("name", ["morph_kernels", "solver_kernels", "frame_kernels", "interop", "sparse_kernels",
                                  "aggregation_kernels"])
def test_kernels_compile_for_hopper_without_a_gpu(tmp_path, name):
    """Every kernel module (all declared overloads) compiles to sm_90 code with Warp's bundled
    NVRTC, so a CUDA-only compile error shows on CPU machines too, not first on the GPU."""
    import importlib

    import warp as wp

    module = importlib.import_module(f"gpumorph.kernels.{name}")
    try:
        files = wp.compile_aot_module(module, arch=90, module_dir=str(tmp_path))
    except RuntimeError as error:
        if "NVRTC" in str(error) or "nvrtc" in str(error):
            pytest.skip(f"this Warp build cannot compile CUDA code offline: {error}")
        raise
    assert files and all(f.stat().st_size > 0 for f in files)


def test_importing_the_package_loads_neither_warp_nor_numpy():
    # so that the command line's entry point runs before they load (see the next test)
    code = "import sys, gpumorph; print(sorted({'warp', 'numpy'} & set(sys.modules)), gpumorph.Morph.__name__)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.stdout.split() == ["[]", "Morph"], result.stderr


@pytest.mark.parametrize("log_format", ["human", "json"])
def test_a_ctrl_c_while_the_command_line_loads_is_one_line(log_format):
    code = """
import sys
class Stop:  # a Ctrl-C that lands while gpumorph.cli is being imported
    def find_spec(self, name, path=None, target=None):
        if name == "gpumorph.cli":
            raise KeyboardInterrupt
sys.meta_path.insert(0, Stop())
from gpumorph.__main__ import entry
sys.argv = ["gpumorph", "render", "pair.npz", "--log-format", sys.argv[1]]
sys.exit(entry())
"""
    result = subprocess.run([sys.executable, "-c", code, log_format], capture_output=True, text=True, timeout=120)
    assert result.returncode == 130
    lines = result.stderr.splitlines()
    if log_format == "json":
        assert [json.loads(line) for line in lines] == [
            {"event": "error", "error": "interrupted", "message": "", "exit_code": 130}]
    else:
        assert lines == ["gpumorph: interrupted"]



def _run_module(tmp_path, setup: str):
    """``python -m gpumorph example --list`` (what a user or a farm runs) with ``setup`` run
    first, from a sitecustomize module: the -m route is the one where Python ends by SIGINT
    after a KeyboardInterrupt raised in an eval(), even one that was caught."""
    (tmp_path / "sitecustomize.py").write_text("import os, signal, sys\n" + setup)
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    return subprocess.run([sys.executable, "-m", "gpumorph", "example", "--list"], capture_output=True, text=True,
                          timeout=120, env=env, cwd=tmp_path)


_SIGNAL_DURING_IMPORT = """
class Stop:  # a signal that lands while gpumorph.cli is being imported
    def find_spec(self, name, path=None, target=None):
        if name == "gpumorph.cli":
            {send}
            for _ in range(100000):  # the handler runs between these bytecodes
                pass
sys.meta_path.insert(0, Stop())
"""


@pytest.mark.parametrize("send, code", [
    ("os.kill(os.getpid(), signal.SIGTERM)", 143),
    # collections.namedtuple builds its classes with eval(): a KeyboardInterrupt raised inside one
    # made Python end by SIGINT after our line, not exit 130
    ("eval('__import__(\"os\").kill(__import__(\"os\").getpid(), 2) or [0 for _ in range(100000)]')", 130),
])
def test_a_signal_while_the_command_line_loads_is_one_line_and_its_exit_code(tmp_path, send, code):
    # SIGTERM kept Python's default until a command's own handlers were set: a SIGTERM during
    # the imports (most of a short command's run) ended it at once, with no line, killed (-15).
    result = _run_module(tmp_path, _SIGNAL_DURING_IMPORT.format(send=send))
    assert result.returncode == code and result.stderr.splitlines() == ["gpumorph: interrupted"], result


def test_an_import_error_that_an_interruption_caused_is_the_interruption(tmp_path):
    # Stress sweep: a Ctrl-C inside numpy's C import of datetime came out as "ImportError:
    # PyCapsule_Import could not import module" and a traceback, exit 1.
    setup = """
class Stop:
    def find_spec(self, name, path=None, target=None):
        if name == "gpumorph.cli":
            try:
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(100000):
                    pass
            except KeyboardInterrupt:  # as a C extension's import turns it into its own error
                raise ImportError('PyCapsule_Import could not import module "datetime"') from None
sys.meta_path.insert(0, Stop())
"""
    result = _run_module(tmp_path, setup)
    assert result.returncode == 130 and result.stderr.splitlines() == ["gpumorph: interrupted"], result
    # without a signal, an import error is a real one: its traceback stays
    broken = "class Broken:\n    def find_spec(self, name, path=None, target=None):\n" \
             "        if name == 'gpumorph.cli':\n            raise ImportError('broken install')\n" \
             "sys.meta_path.insert(0, Broken())\n"
    result = _run_module(tmp_path, broken)
    assert result.returncode == 1 and "ImportError: broken install" in result.stderr


@pytest.mark.parametrize("signum", ["SIGTERM", "SIGINT"])
def test_a_signal_while_a_finished_command_exits_leaves_its_exit_code(tmp_path, signum):
    # Once a command returned, Python's defaults were back: a signal during the interpreter's
    # exit (Warp's and the GL driver's clean-up) killed a command that had finished, silently.
    setup = ("import atexit\n"
             f"atexit.register(lambda: [os.kill(os.getpid(), signal.{signum})] + [0 for _ in range(100000)])\n")
    result = _run_module(tmp_path, setup)
    assert result.returncode == 0 and "spiral" in result.stdout and result.stderr == "", result
