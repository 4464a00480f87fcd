"""Easing curves: 0 -> 0, 1 -> 1, monotone, the CSS curves, and clear errors."""
import numpy as np
import pytest

from gpumorph.cli import main
from gpumorph.easing import EASE_NAMES, Ease
from gpumorph.errors import UsageError
from gpumorph.export import FrameTimes

S = np.linspace(0.0, 1.0, 2001)
SPECS = list(EASE_NAMES) + ["cubic:0.1,0.9,0.2,1", "cubic:1,0,0,1", "cubic:0,1,1,0", "cubic:0.3,0,0.3,0"]


@pytest.mark.parametrize("spec", SPECS)
def test_eases_fix_the_ends_and_are_monotone(spec):
    f = Ease(spec)
    assert f(0.0) == 0.0 and f(1.0) == 1.0
    y = f(S)
    assert y.shape == S.shape
    assert np.all(np.diff(y) >= -1e-15), spec
    assert 0.0 <= y.min() and y.max() <= 1.0


def test_css_curves_match_their_bezier_points():
    """A Bézier's points (x(u), y(u)) lie on the curve y = ease(x)."""
    for spec, (x1, y1, x2, y2) in (("ease-in", (0.42, 0, 1, 1)), ("ease-out", (0, 0, 0.58, 1)),
                                   ("ease-in-out", (0.42, 0, 0.58, 1)), ("cubic:0.2,0.7,0.6,0.1", (0.2, 0.7, 0.6, 0.1))):
        u = np.linspace(0.0, 1.0, 101)
        x = 3 * (1 - u) ** 2 * u * x1 + 3 * (1 - u) * u**2 * x2 + u**3
        y = 3 * (1 - u) ** 2 * u * y1 + 3 * (1 - u) * u**2 * y2 + u**3
        np.testing.assert_allclose(Ease(spec)(x), y, atol=1e-12)
    # ease-in starts slowly, ease-out fast; ease-in-out is symmetric about the middle
    assert Ease("ease-in")(0.25) < 0.25 < Ease("ease-out")(0.25)
    np.testing.assert_allclose(Ease("ease-in-out")(S) + Ease("ease-in-out")(1 - S), 1.0, atol=1e-12)
    assert Ease("smoothstep")(0.25) == pytest.approx(0.15625)


def test_a_callable_is_an_ease_and_is_checked_at_the_ends():
    f = Ease(lambda s: s**2)
    np.testing.assert_allclose(f(S), S**2)
    with pytest.raises(UsageError, match="map 0 to 0 and 1 to 1"):
        Ease(lambda s: s + 0.1)


@pytest.mark.parametrize("spec, message", [("bounce", "is not linear"), ("cubic:1,2", "four numbers"),
                                           ("cubic:0.1,1.2,0.2,1", "in \\[0, 1\\]"), ("cubic:a,b,c,d", "four")])
def test_bad_eases_name_the_accepted_forms(spec, message):
    with pytest.raises(UsageError, match=message):
        Ease(spec)


def test_frame_times_ease_and_keep_linear_bits():
    assert np.array_equal(FrameTimes(11)[:], np.linspace(0.0, 1.0, 11))
    eased = FrameTimes(11, "ease-in-out")
    np.testing.assert_allclose(eased[:], Ease("ease-in-out")(np.linspace(0.0, 1.0, 11)))
    assert eased[0] == 0.0 and eased[10] == 1.0
    assert FrameTimes(11, "cubic:0,0,1,1") == FrameTimes(11, "cubic:0,0,1,1") != eased


def test_cli_takes_an_ease_spec_and_refuses_a_bad_one(tmp_path, capsys):
    out = tmp_path / "v.npz"
    assert main(["example", "spiral", "--triangles", "200", "-o", str(tmp_path / "p.npz")]) == 0
    code = main(["render", str(tmp_path / "p.npz"), "-o", str(tmp_path / "f_#.png"), "--count", "3",
                 "--size", "32x32", "--device", "cpu", "--ease", "cubic:0.4,0,0.2,1"])
    assert code == 0, capsys.readouterr().err
    assert len(list(tmp_path.glob("f_*.png"))) == 3
    capsys.readouterr()
    assert main(["render", str(tmp_path / "p.npz"), "-o", str(out), "--ease", "cubic:0,2,0,1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "in [0, 1]" in err
