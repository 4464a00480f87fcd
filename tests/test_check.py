"""Each statement of `gpumorph check` (and the warnings of interpolate and render) is said where
the report has tested it, and only there."""
import json

import numpy as np
import pytest

from gpumorph import gallery
from gpumorph.cli import main
from gpumorph.cli.output import format_check, pair_findings
from gpumorph.morph import check

NO_MORPH = "no morph without degenerate triangles exists"
KEEPS = "no triangle degenerates"


def run(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err




def test_a_coherent_pair_is_said_to_keep_its_triangles_only_after_sampling(capsys, tmp_path):
    path = tmp_path / "spiral.npz"
    gallery.example("spiral", 800).save(path)
    code, out, _ = run(capsys, "check", str(path), "--device", "cpu", "--strict")
    assert code == 0
    assert "every dual edge is coherent" in out and KEEPS in out and NO_MORPH not in out
    code, out, _ = run(capsys, "check", str(path), "--device", "cpu", "--sample-frames", "0")
    assert code == 0 and KEEPS not in out and "nothing is said about degenerate triangles" in out


def test_differing_winding_numbers_are_shown_and_only_then_no_morph_is_claimed(capsys, tmp_path):
    path = tmp_path / "curl.npz"
    gallery.example("curl", 800).save(path)
    code, out, _ = run(capsys, "check", str(path), "--device", "cpu")
    assert code == 0 and NO_MORPH in out and "(they differ)" in out and KEEPS not in out
    code, out, _ = run(capsys, "check", str(path), "--device", "cpu", "--json")
    report = json.loads(out)
    assert report["winding_differs"] and all("winding_differs" in loop for loop in report["loops"])
    assert report["sampled"]["triangle_frames"] > 0
    assert run(capsys, "check", str(path), "--device", "cpu", "--strict")[0] == 1


def test_loops_that_wind_the_same_never_claim_that_no_morph_exists():
    pair = gallery.example("curl", 800)
    report = check(pair, device="cpu")
    for loop in report["loops"]:
        loop["winding_target"] = loop["winding_source"]
        loop["winding_differs"] = False
    report["winding_differs"] = False
    text = format_check(report)
    assert NO_MORPH not in text and "wind the same way" in text
    assert not any(NO_MORPH in line for line in pair_findings(report))
    assert any("may degenerate" in line for line in pair_findings(report))


def test_inverted_target_triangles_are_listed_and_no_sampled_frame_is_called_clean(capsys, tmp_path, reflected_patch):
    pair = reflected_patch(gallery.vortex(2000, layout="grid", twist=np.pi))
    path = tmp_path / "reflected.npz"
    pair.save(path)
    code, out, _ = run(capsys, "check", str(path), "--device", "cpu", "--json")
    report = json.loads(out)
    assert len(report["inverted"]) > 0 and report["sampled"]["triangle_frames"] > 0
    code, out, _ = run(capsys, "check", str(path), "--device", "cpu")
    assert "inverted relative to the source" in out and KEEPS not in out
    loops = report["loops"]
    # each loop's verdict is its own: some wind the same in source and target here
    assert any(not loop["winding_differs"] for loop in loops)
    assert all(loop["winding_differs"] == (abs(loop["winding_source"] - loop["winding_target"]) > 0.5)
               for loop in loops)


def test_area_weights_that_fold_triangles_are_reported_for_that_morph(capsys, tmp_path):
    path = tmp_path / "ring.npz"
    gallery.example("ring", 3000).save(path)
    code, out, _ = run(capsys, "check", str(path), "--device", "cpu")
    assert code == 0 and KEEPS in out
    code, out, _ = run(capsys, "check", str(path), "--device", "cpu", "--weights", "area")
    assert "area-weight" in out and "degenerate triangle-frame(s)" in out and KEEPS not in out
    assert run(capsys, "check", str(path), "--device", "cpu", "--weights", "area", "--strict")[0] == 1


def test_interpolate_and_render_warn_as_check_does_and_strict_writes_nothing(capsys, tmp_path):
    path = tmp_path / "curl.npz"
    gallery.example("curl", 800).save(path)
    out_npz = tmp_path / "v.npz"
    code, _, err = run(capsys, "interpolate", str(path), "--device", "cpu", "-o", str(out_npz))
    assert code == 0 and out_npz.exists() and "warning: " in err and NO_MORPH in err
    strict_npz = tmp_path / "strict.npz"
    code, _, err = run(capsys, "interpolate", str(path), "--device", "cpu", "-o", str(strict_npz), "--strict")
    assert code == 1 and not strict_npz.exists() and "--strict" in err
    frames = tmp_path / "frames"
    code, _, err = run(capsys, "render", str(path), "--device", "cpu", "-o", str(frames / "f_####.png"),
                       "--count", "2", "--size", "32x24", "--strict")
    assert code == 1 and NO_MORPH in err and not list(frames.glob("*.png"))


@pytest.mark.parametrize("angles", ["naive"])
def test_naive_angles_list_no_meaningless_loops(angles):
    report = check(gallery.example("spiral", 600), angles=angles, device="cpu")
    assert not report["coherent"] and report["loops"] == [] and not report["winding_differs"]


@pytest.mark.parametrize("json_report", [False, True])
def test_check_strict_says_in_one_line_why_it_failed(capsys, tmp_path, reflected_patch, json_report):
    pair = reflected_patch(gallery.vortex(2000, layout="grid", twist=np.pi))
    path = tmp_path / "reflected.npz"
    pair.save(path)
    extra = ["--json"] if json_report else []
    code, out, err = run(capsys, "check", str(path), "--device", "cpu", "--strict", "--sample-frames", "2", *extra)
    findings = pair_findings(json.loads(out)) if json_report else None
    lines = [line for line in err.splitlines() if line.strip()]
    where = "the JSON report on stdout" if json_report else "the report above"
    assert code == 1 and len(lines) == 1 and lines[0].startswith("gpumorph: failed: --strict: ")
    assert lines[0].endswith(f"finding(s) about the pair (see {where})")
    if findings is not None:
        assert lines[0] == f"gpumorph: failed: --strict: {len(findings)} finding(s) about the pair (see {where})"


def test_one_sampled_frame_is_said_to_be_at_t_0(capsys, tmp_path):
    path = tmp_path / "spiral.npz"
    gallery.example("spiral", 300).save(path)
    code, out, _ = run(capsys, "check", str(path), "--device", "cpu", "--sample-frames", "1")
    assert code == 0 and "1 sampled frame (t = 0) of the coherent-angle" in out and "k/0" not in out
    code, out, _ = run(capsys, "check", str(path), "--device", "cpu", "--sample-frames", "3")
    assert code == 0 and "3 sampled frames (t = k/2)" in out
