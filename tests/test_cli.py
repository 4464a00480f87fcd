"""The command line: check, interpolate, exit codes and one-line errors."""
import json
import os
import re
import signal
import subprocess
import sys
import warnings

import numpy as np
import pytest

from gpumorph import SolverWarning, gallery
from gpumorph.cli import main
from gpumorph.cli.output import warnings_to_stderr


def run_cli(*args, cwd=None):
    """The installed entry point in a subprocess: what a user or a farm sees."""
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "gpumorph", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


@pytest.fixture
def curl_npz(tmp_path):
    path = tmp_path / "curl.npz"
    gallery.example("curl", 800).save(path)
    return path


def test_check_json_reports_components_violations_winding(curl_npz):
    result = run_cli("check", curl_npz, "--json", "--device", "cpu")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert len(report["components"]) == 1
    assert report["violations"] > 0 and not report["coherent"]
    loop = report["loops"][0]
    assert sorted([abs(loop["winding_source"]), abs(loop["winding_target"])]) == [1.0, 2.0]


def test_check_text_and_strict(curl_npz, capsys):
    assert main(["check", str(curl_npz), "--device", "cpu"]) == 0
    out = capsys.readouterr().out
    assert "NOT coherent" in out and "times in the source" in out
    assert main(["check", str(curl_npz), "--device", "cpu", "--strict"]) == 1
    assert main(["check", "--example", "spiral", "--example-size", "600", "--device", "cpu", "--strict"]) == 0


def test_interpolate_writes_contract_npz(tmp_path):
    pair = gallery.example("spiral", 600)
    src = tmp_path / "pair.npz"
    pair.save(src)
    out = tmp_path / "out.npz"
    result = run_cli("interpolate", src, "--times", "0,0.5,1", "-o", out, "--device", "cpu")
    assert result.returncode == 0, result.stderr
    data = np.load(out)
    assert data["t"].tolist() == [0.0, 0.5, 1.0]
    assert data["V"].shape == (3, pair.n_vertices, 2)
    assert data["angles"].shape == (pair.n_triangles,)
    np.testing.assert_allclose(data["V"][0], pair.source, atol=1e-9)
    np.testing.assert_allclose(data["V"][2], pair.target, atol=1e-9)


def test_interpolate_two_mesh_files_and_options(tmp_path):
    pair = gallery.example("vortex", 400)
    pair.save(tmp_path / "a.obj", tmp_path / "b.obj")
    out = tmp_path / "o.npz"
    assert main(["interpolate", str(tmp_path / "a.obj"), str(tmp_path / "b.obj"), "--times", "0.5", "-o", str(out),
                 "--device", "cpu", "--angles", "naive", "--weights", "area", "--anchor", "vertex:3",
                 "--solver", "cg"]) == 0
    V = np.load(out)["V"][0]
    np.testing.assert_allclose(V[3], 0.5 * (pair.source[3] + pair.target[3]), atol=1e-9)


@pytest.mark.parametrize(
    "args, message",
    [
        (["check", "missing.npz"], "missing.npz"),
        (["check"], "no input"),
        (["check", "--example", "nope"], "nope"),
        (["check", "--example", "spiral", "--example-size", "0"], "triangles"),
        (["interpolate", "--example", "rigid", "--times", "x", "-o", "o.npz"], "--times"),
        (["interpolate", "--example", "rigid", "-o", "o.txt"], ".npz"),
        (["interpolate", "--example", "rigid", "-o", "o.npz", "--anchor", "vertex:-4"], "vertex"),
        (["interpolate", "--example", "rigid", "-o", "o.npz", "--device", "cuda:7"], "cuda:7"),
        (["check", "--example", "rigid", "--root", "999999"], "--root"),
        (["check", "--bogus"], "bogus"),
        (["check", "bad.npz"], "bad.npz"),
        (["interpolate", "--example", "rigid", "-o", "o.npz", "--solver", "direct", "--tol", "1e-3"],
         "the solver here is direct"),
        (["interpolate", "--example", "rigid", "-o", "o.npz", "--device", "cpu", "--max-iter", "5"],
         "direct (auto on cpu)"),
        (["interpolate", "--example", "rigid", "-o", "o.npz", "--solver", "cg", "--max-iter", "0"], "--max-iter"),
        (["interpolate", "--example", "rigid", "-o", "o.npz", "--solver", "cg", "--tol", "-1"], "--tol"),
    ],
)
def test_bad_input_exit_2_one_line(tmp_path, args, message):
    (tmp_path / "bad.npz").write_bytes(b"not a zip file")
    result = run_cli(*args, cwd=tmp_path)
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip() and "CUDA" not in ln]
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    assert message in lines[0]


def test_invalid_mesh_exit_2(tmp_path):
    P = np.array([[0.0, 0], [1, 0], [0, 1], [1, 1]])
    np.savez(tmp_path / "p.npz", source=P, target=P, triangles=np.array([[0, 1, 2], [1, 2, 2]]))
    result = run_cli("check", tmp_path / "p.npz")
    assert result.returncode == 2
    assert "triangle 1" in result.stderr


def test_example_writes_a_pair_that_loads(tmp_path, capsys):
    out = tmp_path / "ring.npz"
    assert main(["example", "ring", "--triangles", "800", "-o", str(out)]) == 0
    from gpumorph import MeshPair

    pair = MeshPair.load(out)
    np.testing.assert_array_equal(pair.triangles, gallery.example("ring", 800).triangles)
    assert main(["example", "spiral", "--triangles", "500", "-o", str(tmp_path / "a.off"), str(tmp_path / "b.off")]) == 0
    assert MeshPair.load(tmp_path / "a.off", tmp_path / "b.off").n_triangles == gallery.example("spiral", 500).n_triangles
    assert main(["example", "--list"]) == 0
    assert "vortex" in capsys.readouterr().out
    assert main(["example", "ring", "-o", str(tmp_path / "x.obj")]) == 2
    assert main(["example", "nope", "-o", str(tmp_path / "new.npz")]) == 2
    assert main(["example", "ring", "-o", str(out)]) == 2  # it exists
    assert main(["example", "ring", "-o", str(out), "--overwrite"]) == 0


def test_render_warns_when_no_morph_without_degenerate_triangles_exists(tmp_path, capsys):
    assert main(["render", "--example", "curl", "--example-size", "800", "-o", str(tmp_path / "c.gif"),
                 "--count", "3", "--size", "64x48", "--device", "cpu"]) == 0
    err = capsys.readouterr().err
    # the signed winding numbers, as check prints them
    assert "not coherent" in err and "winds -1 times in the source and -2 in the target" in err
    assert main(["render", "--example", "spiral", "--example-size", "600", "-o", str(tmp_path / "s.gif"),
                 "--count", "3", "--size", "64x48", "--device", "cpu"]) == 0
    assert "not coherent" not in capsys.readouterr().err


def test_render_fill_draws_the_shape_in_one_colour(tmp_path, capsys):
    """--fill: the shape itself morphing, in the artwork's colour: without MSAA every pixel is
    the fill or the background; a fill with --colormap, or a transparent fill, is refused."""
    import imageio.v3 as iio

    picture = tmp_path / "picture.png"
    iio.imwrite(picture, np.full((8, 8, 3), 90, np.uint8))
    common = ["--example", "ring", "--example-size", "300", "--count", "3", "--size", "96x64", "--device", "cpu",
              "--samples", "0"]
    assert main(["render", *common, "-o", str(tmp_path / "f_#.png"), "--fill", "#cc3322"]) == 0
    for k in range(3):
        colours, counts = np.unique(iio.imread(tmp_path / f"f_{k}.png").reshape(-1, 3), axis=0, return_counts=True)
        assert [tuple(c) for c in colours] == [(204, 51, 34), (255, 255, 255)] and counts.min() > 300
    capsys.readouterr()
    for extra, message in ((["--fill", "red", "--colormap", "sequential"], "--fill red and --colormap sequential"),
                           (["--fill", "none"], "--fill none: give a colour"),
                           (["--fill", "2,0,0"], "colour '2,0,0'"),
                           (["--fill", "red", "--texture", str(picture)], "colours only --tint's share")):
        assert main(["render", *common, "-o", str(tmp_path / "bad" / "f_#.png"), *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "bad").exists()


def test_render_target_fill_dissolves_one_colour_into_another(tmp_path, capsys):
    """--fill A --target-fill B: the shape in A at t = 0, B at t = 1, between as --dissolve says
    (two one-texel images on the texture path)."""
    import imageio.v3 as iio

    common = ["--example", "ring", "--example-size", "300", "--count", "5", "--size", "96x64", "--device", "cpu",
              "--samples", "0", "--fill", "#ff0000", "--target-fill", "#0000ff"]
    for ease, middle in (("linear", (128, 0, 128)), ("ease-in", None)):
        out = tmp_path / ease / "f_#.png"
        assert main(["render", *common, "-o", str(out), "--dissolve", ease]) == 0
        shapes = [np.unique(iio.imread(tmp_path / ease / f"f_{k}.png").reshape(-1, 3), axis=0) for k in range(5)]
        assert all(len(colours) == 2 and tuple(colours[-1]) == (255, 255, 255) for colours in shapes)
        fills = [tuple(int(v) for v in colours[0]) for colours in shapes]
        assert fills[0] == (255, 0, 0) and fills[-1] == (0, 0, 255)
        if middle:
            assert fills[2] == middle
        else:  # ease-in: more red than blue half-way (CSS ease-in gives 0.31 of the way at t = 1/2)
            assert fills[2][0] == pytest.approx(255 * 0.69, abs=6) and fills[2][0] + fills[2][2] == pytest.approx(255, abs=2)
    capsys.readouterr()
    for extra, message in ((["--target-fill", "blue"], "give --fill COLOUR too"),
                           (["--fill", "red", "--target-fill", "none"], "--target-fill none: give a colour"),
                           (["--fill", "red", "--target-fill", "blue", "--tint", "0.5"], "--tint applies to a textured"),
                           (["--fill", "red", "--target-fill", "blue", "--workers", "2"], "--target-fill renders in one"),
                           (["--dissolve", "smoothstep"], "or --fill A --target-fill B")):
        args = ["render", "--example", "ring", "--example-size", "300", "--count", "2", "--size", "64x48",
                "--device", "cpu", "-o", str(tmp_path / "bad" / "f_#.png"), *extra]
        assert main(args) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, err


def test_render_fill_auto_takes_the_drawings_colours(tmp_path, capsys):
    """`gpumorph pair` records each drawing's colour; --fill auto draws the source's and
    dissolves into the target's; a pair that records none, or no .npz, is refused."""
    import imageio.v3 as iio

    (tmp_path / "a.svg").write_text('<svg xmlns="http://www.w3.org/2000/svg"><circle r="20" fill="#ff0000"/></svg>')
    (tmp_path / "b.svg").write_text('<svg xmlns="http://www.w3.org/2000/svg"><rect width="40" height="20" '
                                    'style="fill:#0000ff"/></svg>')
    pair = tmp_path / "pair.npz"
    assert main(["pair", str(tmp_path / "a.svg"), str(tmp_path / "b.svg"), "-o", str(pair), "--triangles", "400"]) == 0
    common = ["--count", "3", "--size", "96x64", "--device", "cpu", "--samples", "0"]
    assert main(["render", str(pair), "-o", str(tmp_path / "f_#.png"), *common, "--fill", "auto"]) == 0
    fills = [[tuple(int(v) for v in c) for c in np.unique(iio.imread(tmp_path / f"f_{k}.png").reshape(-1, 3), axis=0)]
             for k in range(3)]
    assert fills == [[(255, 0, 0), (255, 255, 255)], [(128, 0, 128), (255, 255, 255)], [(0, 0, 255), (255, 255, 255)]]
    capsys.readouterr()
    gallery.example("ring", 300).save(tmp_path / "ring.npz")
    for source, message in (([str(tmp_path / "ring.npz")], "records no colour of its source drawing"),
                            (["--example", "ring"], "takes the colours `gpumorph pair` records in a .npz")):
        assert main(["render", *source, "-o", str(tmp_path / "x" / "f_#.png"), *common, "--fill", "auto"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err, err


@pytest.mark.parametrize("name", ["out.gif", "out.mp4"])
def test_a_signal_after_the_video_is_in_place_keeps_it_and_says_so(tmp_path, capsys, monkeypatch, name):
    """The helper's stress sweep: a signal just after the video's rename reported 'was not
    written' (exit 143) beside a whole video. Now the run says it is kept and exits 0."""
    import imageio.v3 as iio

    from gpumorph.export import video
    from gpumorph.signals import interrupt

    real = video.mark_written

    def then_a_signal(path, whole=True):
        real(path, whole)
        if whole:
            interrupt(signal.SIGTERM)  # in the rename's held section: raised as it ends

    monkeypatch.setattr(video, "mark_written", then_a_signal)
    out = tmp_path / name
    code = main(["render", "--example", "ring", "--example-size", "300", "--count", "3", "--size", "64x48",
                 "--device", "cpu", "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 0 and err[-1] == f"gpumorph: SIGTERM arrived after {out} was written whole (3 frames); it is kept"
    assert len(iio.imread(out, index=None)) == 3
    # the next run of the same video in this process, stopped before its video is in place,
    # says it was not written: the first run's record does not answer for it
    monkeypatch.setattr(video, "mark_written", real)
    monkeypatch.setattr(video.VideoWriter, "write", lambda *a, **k: interrupt(signal.SIGTERM))
    code = main(["render", "--example", "ring", "--example-size", "300", "--count", "5", "--size", "64x48",
                 "--device", "cpu", "-o", str(out), "--overwrite"])
    assert code == 143 and "was not written" in capsys.readouterr().err
    assert len(iio.imread(out, index=None)) == 3  # the first run's video, untouched


def test_render_says_when_it_drew_with_fewer_msaa_samples_than_asked(tmp_path, capsys, gl_context):
    from gpumorph.render import msaa_samples

    most = msaa_samples(gl_context("egl"), 1 << 20)
    common = ["--example", "spiral", "--example-size", "300", "--count", "2", "--size", "64x48", "--device", "cpu"]
    assert main(["render", *common, "-o", str(tmp_path / "a" / "f_####.png"), "--samples", str(4 * most)]) == 0
    assert re.search(rf"^gpumorph: note: the frames drew with {most} MSAA samples, not the {4 * most} asked "
                     rf"\({most} is the most .+ offers\)$", capsys.readouterr().err, re.M)
    if most >= 4:
        assert main(["render", *common, "-o", str(tmp_path / "b" / "f_####.png"), "--samples", "3"]) == 0
        assert ("gpumorph: note: the frames drew with 2 MSAA samples, not the 3 asked (MSAA takes powers of two)"
                in capsys.readouterr().err)
    for samples in ("0", "1", str(most)):  # what was asked: nothing to say
        assert main(["render", *common, "-o", str(tmp_path / samples / "f_####.png"), "--samples", samples]) == 0
        assert "MSAA" not in capsys.readouterr().err
    # a JSON log has no notes: its summary's "samples" is the count used
    assert main(["render", *common, "-o", str(tmp_path / "j" / "f_####.png"), "--samples", str(4 * most),
                 "--log-format", "json"]) == 0
    summary = json.loads(capsys.readouterr().err.splitlines()[-1])
    assert summary["event"] == "summary" and summary["samples"] == most


def test_solver_options_reach_the_iterative_solvers(tmp_path):
    out = tmp_path / "o.npz"
    assert main(["interpolate", "--example", "rigid", "--example-size", "200", "--times", "0.5", "-o", str(out),
                 "--device", "cpu", "--solver", "cg", "--tol", "1e-9", "--max-iter", "500"]) == 0
    exact = np.load(out)["V"]
    assert main(["interpolate", "--example", "rigid", "--example-size", "200", "--times", "0.5", "-o", str(out),
                 "--device", "cpu", "--solver", "direct", "--overwrite"]) == 0
    np.testing.assert_allclose(exact, np.load(out)["V"], atol=1e-6)


def test_warnings_are_one_line_each_or_json_lines(capsys):
    with warnings_to_stderr("human"):
        warnings.warn("the solve did not converge:\n  residual 1e-3", SolverWarning)
    assert capsys.readouterr().err == "gpumorph: warning: the solve did not converge: residual 1e-3\n"
    with warnings_to_stderr("json"):
        warnings.warn("the solve did not converge", SolverWarning)
    assert json.loads(capsys.readouterr().err) == {"event": "warning", "category": "SolverWarning",
                                                   "message": "the solve did not converge"}


def test_render_fails_unconverged_frames_unless_allowed(tmp_path):
    args = ["render", "--example", "spiral", "--example-size", "600", "--device", "cpu", "--solver", "cg",
            "--max-iter", "1", "--log-format", "json", "-o", tmp_path / "f_####.png", "--count", "3", "--size", "64x48"]
    result = run_cli(*args)
    assert result.returncode == 1, result.stderr
    lines = [json.loads(line) for line in result.stderr.splitlines() if line.startswith("{")]
    assert len(lines) == len([line for line in result.stderr.splitlines() if "CUDA" not in line])  # JSON lines only
    warned = [line for line in lines if line["event"] == "warning"]
    assert any(w["category"] == "SolverWarning" and "did not converge" in w["message"] for w in warned)
    frames = [line for line in lines if line["event"] == "frame"]
    assert sorted(f["frame"] for f in frames) == [0, 1, 2]
    assert all(f["converged"] is False and f["status"] == "failed" for f in frames)
    assert lines[-1]["unconverged"] == [0, 1, 2] and lines[-1]["exit_code"] == 1
    assert os.listdir(tmp_path) == []

    result = run_cli(*args, "--allow-unconverged")
    assert result.returncode == 0, result.stderr
    frames = [json.loads(line) for line in result.stderr.splitlines() if '"event": "frame"' in line]
    assert all(f["converged"] is False and f["status"] == "rendered" for f in frames)
    assert sorted(os.listdir(tmp_path)) == ["f_0000.png", "f_0001.png", "f_0002.png"]


def test_a_video_that_fails_before_its_first_frame_says_it_once(tmp_path):
    """imageio-ffmpeg logged "No frames have been written; the written video is invalid." when
    the discarded MP4's writer closed: a plain line in a JSON log, a second line beside the
    failure in a human one."""
    args = ["render", "--example", "vortex", "--example-size", "500", "--device", "cpu", "--solver", "cg",
            "--max-iter", "1", "-o", tmp_path / "v.mp4", "--count", "3", "--size", "64x64"]
    result = run_cli(*args, "--log-format", "json")
    assert result.returncode == 1 and result.stderr, result.stderr
    assert all(json.loads(line) for line in result.stderr.splitlines()), result.stderr  # every line JSON
    result = run_cli(*args)
    assert result.returncode == 1
    assert "No frames" not in result.stderr and one_failure(result.stderr)
    assert all(line.startswith("gpumorph: ") for line in result.stderr.splitlines()), result.stderr
    assert os.listdir(tmp_path) == []


def one_failure(err: str) -> str:
    """The one `gpumorph: failed:` line of stderr (warnings may come before it)."""
    failures = [line for line in err.splitlines() if line.startswith("gpumorph: failed: ")]
    assert len(failures) == 1 and "Traceback" not in err, err
    return failures[0]


def test_interpolate_writes_no_frame_that_is_not_finite(tmp_path, capsys):
    src = tmp_path / "pair.npz"
    gallery.example("spiral", 300).save(src)
    out = tmp_path / "i.npz"
    for extra in ([], ["--allow-unconverged"], ["--solver", "cg", "--allow-unconverged"]):
        assert main(["interpolate", str(src), "--device", "cpu", "--times=0,1e308", "-o", str(out), *extra]) == 1
        assert "the vertices at t = 1e+308 are not finite" in one_failure(capsys.readouterr().err)
        assert not out.exists()
    assert main(["interpolate", str(src), "--device", "cpu", "--times=-1,2", "-o", str(out)]) == 0  # t outside [0, 1]
    assert np.all(np.isfinite(np.load(out)["V"]))


def test_interpolate_fails_on_unconverged_frames_unless_allowed(tmp_path, capsys):
    src = tmp_path / "pair.npz"
    gallery.example("spiral", 300).save(src)
    out = tmp_path / "i.npz"
    args = ["interpolate", str(src), "--device", "cpu", "--solver", "cg", "--max-iter", "1", "-o", str(out)]
    assert main(args) == 1
    line = one_failure(capsys.readouterr().err)
    assert "the cg solver did not converge at t = 0, 0.5, 1" in line and "nothing was written" in line
    assert "--allow-unconverged" in line and not out.exists()
    assert main([*args, "--allow-unconverged"]) == 0
    err = capsys.readouterr().err
    assert f"wrote {out}: 3 frame(s) of " in err and "3 of them unconverged (accepted: --allow-unconverged)" in err
    assert np.load(out)["V"].shape[0] == 3
    converged = tmp_path / "c.npz"
    assert main(["interpolate", str(src), "--device", "cpu", "--solver", "cg", "-o", str(converged)]) == 0
    assert "unconverged" not in capsys.readouterr().err


@pytest.mark.parametrize("times", ["0,,1", "0,1,", ",0"])
def test_times_with_an_empty_item_are_refused(tmp_path, capsys, times):
    src = tmp_path / "pair.npz"
    gallery.example("spiral", 50).save(src)
    assert main(["interpolate", str(src), "--device", "cpu", "--times", times, "-o", str(tmp_path / "i.npz")]) == 2
    assert f"--times {times!r} has an empty item" in capsys.readouterr().err
    assert not (tmp_path / "i.npz").exists()


@pytest.mark.parametrize("anchor, message", [("vertex:1.5", "K must be a whole number, a vertex index in 0..LAST"),
                                             ("vertex:x", "K must be a whole number"),
                                             ("vertex:COUNT", "vertex index must be in 0..LAST")])
def test_an_anchor_that_is_no_vertex_says_why(tmp_path, capsys, anchor, message):
    pair = gallery.example("spiral", 50)
    src = tmp_path / "pair.npz"
    pair.save(src)
    anchor = anchor.replace("COUNT", str(pair.n_vertices))
    message = message.replace("LAST", str(pair.n_vertices - 1))
    assert main(["interpolate", str(src), "--device", "cpu", "--anchor", anchor, "-o", str(tmp_path / "i.npz")]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("device", ["cuda", "cuda:0"])
def test_a_cuda_device_on_a_machine_without_one_is_one_line(pair_npz, device):
    import warp as wp

    from gpumorph.devices import init_quiet

    init_quiet()
    if wp.is_cuda_available():
        pytest.skip("this machine has CUDA")
    # Warp's native library printed its own CUDA errors first when asked for "cuda"
    result = run_cli("check", pair_npz, "--device", device)
    assert result.returncode == 2
    assert result.stderr.splitlines() == [f"gpumorph: error: device {device!r} is not available (Warp found: cpu)"]


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_any_command_in_one_line(pair_npz, signum, code):
    # Not only render: SIGTERM once ended other commands at once, silently, leaving what they
    # were writing; now it is Python's clean unwinding, one line and 128 + the signal.
    import time

    process = subprocess.Popen([sys.executable, "-m", "gpumorph", "report", str(pair_npz), "--device", "cpu",
                                "--samples", "100000"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6.0)  # past the imports: the samples' solves take far longer
    assert process.poll() is None, process.communicate()
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == code and err.splitlines()[-1] == "gpumorph: interrupted", err
    assert "Traceback" not in err
