"""The memory estimate of a job and its refusal before any work (--max-memory)."""
import pytest

from gpumorph import gallery
from gpumorph.cli import main
from gpumorph.errors import UsageError
from gpumorph.export.memory import (
    CUDA_DEVICE_BYTES_PER_TRIANGLE,
    MORPH_BYTES_PER_TRIANGLE,
    X264_FRAMES,
    available_memory,
    check_memory,
    estimate_job,
    format_bytes,
)


def test_the_estimate_counts_the_morph_and_the_buffers_of_the_output():
    m = 10**6
    png = estimate_job(m, device="cpu", output_kind="png", size=(3840, 2160), samples=4, count=10**6)
    assert png.parts["the morph"] == ("host", MORPH_BYTES_PER_TRIANGLE[("cpu", "direct")] * m)
    assert png.parts["the framebuffers"] == ("host", 4 * 3840 * 2160 * 5)  # 4 samples + the resolve
    assert png.device == 0 and "the GIF's frames" not in png.parts
    assert png.host < 2 * 2**30  # a PNG sequence holds a few frames, whatever the count
    gif = estimate_job(m, device="cpu", output_kind="gif", size=(640, 360), count=1000)
    assert gif.parts["the GIF's frames"] == ("host", 4 * 640 * 360 * 1000)
    mp4 = estimate_job(m, device="cuda:0", output_kind="mp4", size=(1920, 1080), preset="veryfast")
    assert mp4.parts["the x264 encoder"] == ("host", int(1.5 * 1920 * 1080 * X264_FRAMES["veryfast"]))
    assert mp4.parts["the morph on the GPU"] == ("device", CUDA_DEVICE_BYTES_PER_TRIANGLE * m)
    assert mp4.parts["the framebuffers"][0] == "device"  # NVIDIA's EGL draws in GPU memory
    amg = estimate_job(m, device="cpu", solver="amg")
    assert amg.parts["the morph"][1] == MORPH_BYTES_PER_TRIANGLE[("cpu", "iterative")] * m
    kept = estimate_job(1000, n_vertices=600, kept_frames=50)
    assert kept.parts["the frames kept"] == ("host", 16 * 600 * 50)
    assert estimate_job(1000, build_example=True).parts["building the example"][1] > 0


def test_check_memory_refuses_in_one_line_naming_the_largest_part():
    estimate = estimate_job(10**6, device="cpu", output_kind="gif", size=(1920, 1080), count=2000)
    with pytest.raises(UsageError) as error:
        check_memory(estimate, "cpu", max_memory=2**30)
    message = str(error.value)
    assert "\n" not in message
    assert f"about {format_bytes(estimate.host)} of host memory" in message
    assert "mostly the GIF's frames" in message and "--max-memory allows 1 GiB" in message
    check_memory(estimate, "cpu", max_memory=2**44)  # enough: no error
    host, device = available_memory("cpu")
    assert device is None and host is not None and host > 0


def test_format_bytes():
    assert format_bytes(1536 * 2**20) == "1.5 GiB"
    assert format_bytes(3 * 2**40) == "3 TiB"
    assert format_bytes(512) == "512 B"


def test_render_refuses_a_job_too_big_before_building_anything(tmp_path, capsys, monkeypatch):
    def no_example(*args, **kwargs):
        raise AssertionError("the example was built before the memory check")

    monkeypatch.setattr(gallery, "example", no_example)
    out = tmp_path / "out.gif"
    code = main(["render", "--example", "vortex", "--example-size", "100000", "-o", str(out), "--count", "500",
                 "--size", "1080p", "--device", "cpu", "--max-memory", "1G"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "of host memory, mostly the GIF's frames" in err and "--max-memory allows 1 GiB" in err
    assert not list(tmp_path.iterdir())


def test_a_loaded_pair_is_checked_before_the_morph_and_max_memory_lets_a_job_through(tmp_path, capsys):
    path = tmp_path / "pair.npz"
    gallery.example("spiral", 400).save(path)
    code = main(["interpolate", str(path), "--times", "0,0.5,1", "-o", str(tmp_path / "v.npz"), "--device", "cpu",
                 "--max-memory", "100K"])
    err = capsys.readouterr().err
    assert code == 2 and "mostly Python, Warp and its kernels" in err and err.count("\n") == 1
    assert not (tmp_path / "v.npz").exists()
    code = main(["interpolate", str(path), "--times", "0,0.5,1", "-o", str(tmp_path / "v.npz"), "--device", "cpu",
                 "--max-memory", "1G"])
    assert code == 0 and (tmp_path / "v.npz").exists()
    assert main(["check", str(path), "--device", "cpu", "--max-memory", "lots"]) == 2
    assert "--max-memory" in capsys.readouterr().err


def test_a_local_farm_counts_each_worker(tmp_path, capsys):
    """Two local workers each hold a Morph and a renderer: twice a one-process job's need."""
    args = ["render", "--example", "spiral", "--example-size", "200000", "-o", str(tmp_path / "f_####.png"),
            "--count", "4", "--size", "64x64", "--device", "cpu", "--dry-run"]
    need = estimate_job(200000, device="cpu", build_example=True, output_kind="png", size=(64, 64), samples=4)
    between = need.host + need.host // 2  # more than one job, less than two
    assert main(args + ["--max-memory", str(between)]) == 0
    capsys.readouterr()
    assert main(args + ["--max-memory", str(between), "--workers", "2"]) == 2
    expected = 2 * need.host - need.parts["building the example"][1]  # each worker, one example
    assert f"needs about {format_bytes(expected)} of host memory" in capsys.readouterr().err
