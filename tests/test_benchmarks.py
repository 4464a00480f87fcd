"""The benchmark scripts the GPU machine runs: each runs to its end at a small size (a crash
there costs device minutes), and prints the rows it promises."""
import importlib.util
import json
import pathlib
import subprocess

import pytest

from gpumorph import gallery

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bench_setup_measures_each_hierarchy(host_device, tmp_path, capsys):
    out = tmp_path / "rows.json"
    load("bench_setup").main(["--sizes", "3000", "--layouts", "grid", "--device", host_device,
                              "--hierarchies", "host,device,mis", "--json", str(out)])
    printed = [line for line in capsys.readouterr().out.splitlines() if line.startswith("  grid")]
    rows = json.loads(out.read_text())
    assert len(printed) == 3 and [row["hierarchy"] for row in rows] == ["host", "device", "mis"]
    host, device, mis = rows
    assert host["levels"] == device["levels"] != mis["levels"]  # pyamg's aggregates, or the device's own
    assert device["diff_rel_diameter"] < 1e-9 and mis["diff_rel_diameter"] < 1e-5
    for row in rows:
        assert row["setup_s"] > row["keys_s"] > 0 and row["frame_ms"] > 0 and row["iterations"] >= 1
        assert row["hier"] > 0 and row["dual"] > 0


@pytest.mark.parametrize("script", ["gpu_perf.sh", "gpu_smoke.sh", "gpu_signal.sh"])
def test_gpu_scripts_parse(script):
    assert subprocess.run(["bash", "-n", str(ROOT / "benchmarks" / script)]).returncode == 0


def test_count_arrays_counts_the_morphs_device_arrays(host_device, capsys):
    result = load("count_arrays").main(["--triangles", "3000", "--device", host_device])
    # at least the four CG vectors of a block of 8 (16 B a vertex each) and the L matrix
    assert result["bytes_per_triangle"] > 4 * 8 * 16 * 0.5 and result["arrays"] > 20
    assert "B a triangle" in capsys.readouterr().out


def test_bench_guesses_residuals_fall_with_more_keys(tmp_path):
    out = tmp_path / "rows.json"
    rows = load("bench_guesses").main(["--triangles", "3000", "--points", "2,4,8", "--json", str(out)])
    assert [row["keys"] for row in rows] == [2, 4, 8] == [row["keys"] for row in json.loads(out.read_text())]
    residuals = [row["max_residual"] for row in rows]
    assert residuals[0] > residuals[1] > residuals[2] > 0


def test_bench_morph_takes_the_strength_the_key_points_and_the_coarsest_level(host_device, tmp_path, capsys, monkeypatch):
    from gpumorph.morph import guesses

    monkeypatch.setattr(guesses, "KEY_POINTS", guesses.KEY_POINTS)  # restored after the script sets it
    out = tmp_path / "rows.json"
    load("bench_morph").main(["--sizes", "3000", "--frames", "40", "--devices", host_device, "--solvers", "amg",
                              "--batches", "4", "--strength", "symmetric:0.1", "--key-points", "4", "--max-coarse", "200",
                              "--json", str(out)])
    printed = capsys.readouterr().out
    assert "strength: ('symmetric', {'theta': 0.1})  key points: 4  max coarse: 200" in printed
    rows = json.loads(out.read_text())
    assert [row["solver"] for row in rows] == ["direct", "amg", "amg b4", "amg b4k"]
    assert all(row["error_rel_diameter"] <= 1e-6 for row in rows)


def test_bench_endpoints_times_the_setups_solves(host_device, tmp_path, capsys):
    out = tmp_path / "rows.json"
    rows = load("bench_endpoints").main(["--triangles", "3000", "--layouts", "grid", "--device", host_device,
                                         "--json", str(out)])
    assert [row["layout"] for row in json.loads(out.read_text())] == ["grid"]
    row = rows[0]
    assert row["setup_s"] > row["ends_again_s"] > 0 and row["keys"] > 2 and row["keys_again_s"] > 0
    # a cold solve's iterations depend on its frames alone: the block's are at least the one frame's
    assert row["block2_iterations"] >= row["one_iterations"] >= 1
    assert row["block8_iterations"] == row["block2_iterations"]  # t = 0 and t = 1, repeated
    assert "bench_endpoints" in capsys.readouterr().out


def test_bench_encode_solves_the_export_path_before_its_rows(host_device, tmp_path, capsys, monkeypatch):
    from gpumorph.export import png
    from gpumorph.render import readback

    # the benchmark sets these module settings for its process: restored after the test
    monkeypatch.setattr(readback, "HOST_COPY", readback.HOST_COPY)
    monkeypatch.setattr(png, "PENDING_EXTRA", png.PENDING_EXTRA)
    load("bench_encode").main(["--size", "64x36", "--frames", "6", "--triangles", "500", "--samples", "0",
                               "--device", host_device, "--presets", "", "--jobs", "", "--cold-png",
                               "--host-copy", "ctypes", "--pending-extra", "5",
                               "--folder", str(tmp_path)])
    out = capsys.readouterr().out
    assert "the export's way (its key frames:" in out and "and 5 frames more" in out
    rows = {line.strip().split("  ")[0]: line.split() for line in out.splitlines()
            if line.strip().startswith("png")}
    assert set(rows) == {"png", "png, cold Morph"}
    assert all(float(fields[-4]) > 0 for fields in rows.values())  # export / ceiling
    assert all(0 <= float(fields[-2]) < float(fields[-1]) for fields in rows.values())  # first frames ready
    main = [line.split(":", 1)[1] for line in out.splitlines() if "the export's main thread:" in line]
    assert len(main) == 2 and all(line.endswith("(host copy: ctypes)") for line in main)  # one per PNG export
    for line in main:
        pieces = dict(part.strip().rsplit(" ", 2)[:2] for part in line.split(" of ")[0].split(","))
        whole = float(line.split(" of ")[1].split()[0])
        assert set(pieces) == {"submit", "collect", "write", "other"}
        # submit was timed: its first call named the host copy above (6 tiny frames' submits
        # may print as 0.000 s on a fast machine)
        assert all(float(v) >= 0 for v in pieces.values())
        assert abs(sum(map(float, pieces.values())) - whole) < 0.05
    assert len(list(tmp_path.glob("e_cold_*.png"))) == 6 and len(list(tmp_path.glob("e_*.png"))) == 12


def test_bench_morph_runs_any_gallery_pair(host_device, tmp_path, capsys):
    out = tmp_path / "rows.json"
    load("bench_morph").main(["--example", "ring", "--sizes", "2000", "--frames", "8", "--devices", host_device,
                              "--solvers", "direct,amg", "--json", str(out)])
    assert "example: ring" in capsys.readouterr().out
    rows = json.loads(out.read_text())
    ring = gallery.example("ring", 2000)
    assert [row["triangles"] for row in rows] == [ring.n_triangles] * 2
    assert rows[1]["error_rel_diameter"] <= 1e-6


def test_bench_draw_prints_every_variant(gl_context, capsys):
    gl_context("egl")  # skips where EGL is missing
    load("bench_draw").main(["--triangles", "500", "--size", "64x36", "--repeat", "2", "--frames", "4",
                             "--device", "cpu"])
    rows = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in capsys.readouterr().out.splitlines()
            if line.startswith("| ") and not line.startswith("| draw") and "---" not in line}
    assert {"fill", "constant", "per-tri", "resolve", "pbo rgb", "pbo rgba", "pbo"} <= set(rows)
    assert float(rows["pbo"][0]) > 0 and float(rows["fill"][1]) > 0  # frames/s; wall ms


def test_bench_shapes_rows_per_outline_point_count(capsys):
    assert load("bench_shapes").main(["--shapes", "blobs", "--sizes", "500", "--points", "30,60", "--no-morph"]) == 0
    lines = capsys.readouterr().out.splitlines()
    head = lines[1].split("  ")
    rows = [dict(zip(head, line.split("  "))) for line in lines[2:]]
    assert [row["points"] for row in rows] == ["30", "60"] and all(row["asked"] == "500" for row in rows)
    assert all(int(row["triangles"]) > 0 and int(row["levels"]) >= 0 for row in rows)
