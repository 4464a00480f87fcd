"""Compatible pairs from shapes: readers, correspondence, validity in both shapes, quality bounds,
landmarks, holes, errors and the `gpumorph pair` command.

The quality bounds are the ones docs/shapes.md states: outlines whose corners are pinned to
each other by landmarks (bars, hooks, spirals) get triangles of at least MIN_ANGLE_PINNED
degrees in both shapes; random star-shaped polygons and a disc with a hole, without
landmarks, at least MIN_ANGLE_STARS; every pair, whatever its correspondence, is valid in
both shapes.
"""
import argparse
import json
import re

import imageio.v3 as iio
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gpumorph import MeshPair
from gpumorph.errors import UsageError
from gpumorph.mesh import MeshError
from gpumorph.morph import check
from gpumorph.shapes import compatible_pair, correspond, load_provenance, make_outline, read_outline, save_pair

MIN_ANGLE_PINNED = 20.0
MIN_ANGLE_STARS = 5.0
SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------------------------------------
# Outlines


def star(weights, radii):
    """Star-shaped polygon: corner k at angle (cumulative weights, scaled to a full turn) and
    radius radii[k]; weights in [1, 3] keep every gap below half a turn."""
    w = np.asarray(weights, dtype=float)
    angle = 2 * np.pi * np.cumsum(w) / w.sum()
    r = np.asarray(radii, dtype=float)
    return np.stack([r * np.cos(angle), r * np.sin(angle)], axis=1)


def bar(length=8.0, width=1.0, turn=0.0, bend=0.0, n=60):
    """A bar along a curve whose direction turns by turn*s + bend*s^2 (s in [0, 1]): straight,
    a hook or an S. Points 0, n-1, n, 2n-1 are its corners."""
    s = np.linspace(0.0, 1.0, n)
    angle = turn * s + bend * s * s
    centre = np.cumsum(np.stack([np.cos(angle), np.sin(angle)], axis=1) * length / (n - 1), axis=0)
    normal = np.stack([-np.sin(angle), np.cos(angle)], axis=1)
    return np.concatenate([centre - normal * width / 2, (centre + normal * width / 2)[::-1]])


def spiral(turns=1.5, width=1.0, n=60, inner=2.0):
    """A bar wound into a spiral (radius growing 1.5 widths a turn), numbered like bar()."""
    t = np.linspace(0.0, 2 * np.pi * turns, n)
    r = inner + 1.5 * width * t / (2 * np.pi)
    centre = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
    d = np.gradient(centre, axis=0)
    d /= np.hypot(*d.T)[:, None]
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1)
    return np.concatenate([centre - normal * width / 2, (centre + normal * width / 2)[::-1]])


def corners(n=60):
    return [[0, 0], [n - 1, n - 1], [n, n], [2 * n - 1, 2 * n - 1]]


def circle(radius=1.0, centre=(0.0, 0.0), n=64, stretch=(1.0, 1.0)):
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.stack([centre[0] + radius * stretch[0] * np.cos(t), centre[1] + radius * stretch[1] * np.sin(t)], axis=1)


# ---------------------------------------------------------------------------------------------
# What every pair must satisfy, checked here independently of the builder's own verification


def min_angles(X, F):
    p = X[F]
    e = np.roll(p, -1, axis=1) - p
    prev = -np.roll(e, 1, axis=1)
    c = e[..., 0] * prev[..., 1] - e[..., 1] * prev[..., 0]
    d = (e * prev).sum(axis=-1)
    return np.degrees(np.arctan2(c, d)).min(axis=1)


def doubled_areas(X, F):
    a, b, c = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def boundary_loops(F):
    """Directed boundary edges (domain on the left) chained into loops of vertex ids."""
    half = {(int(a), int(b)) for t in F for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    succ = {a: b for a, b in half if (b, a) not in half}
    loops, seen = [], set()
    for start in succ:
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            loop.append(v)
            v = succ[v]
        loops.append(loop)
    return loops


def arc_params(points, ring):
    """Arc-length fraction along the closed ring of the closest point to each point, and the
    distance to it."""
    a, b = ring, np.roll(ring, -1, axis=0)
    d = b - a
    length = np.hypot(*d.T)
    start = np.concatenate([[0.0], np.cumsum(length)[:-1]])
    t = np.clip(((points[:, None, :] - a[None]) * d[None]).sum(-1) / np.maximum(length**2, 1e-300), 0, 1)
    foot = a[None] + t[..., None] * d[None]
    dist = np.hypot(*(points[:, None, :] - foot).transpose(2, 0, 1))
    k = dist.argmin(axis=1)
    return (start[k] + t[np.arange(len(points)), k] * length[k]) / length.sum(), dist[np.arange(len(points)), k]


def oriented(ring, counter_clockwise):
    ring = np.asarray(ring, dtype=float)
    x, y = ring[:, 0], ring[:, 1]
    area = np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)
    return ring if (area > 0) == counter_clockwise else ring[::-1]


def assert_valid(pair, source_rings, target_rings, min_angle=0.0):
    """Positive in both shapes, boundary loops on the outlines in order, angle bound, check()."""
    F = pair.triangles
    for X in (pair.source, pair.target):
        assert (doubled_areas(X, F) > 0).all()
        assert min_angles(X, F).min() > min_angle
    assert len(pair.inverted) == 0
    loops = boundary_loops(F)
    assert len(loops) == len(source_rings)
    for X, rings in ((pair.source, source_rings), (pair.target, target_rings)):
        # The domain is on the left of each loop: the outline counter-clockwise, holes clockwise.
        rings = [oriented(r, k == 0) for k, r in enumerate(rings)]
        scale = np.ptp(np.concatenate(rings), axis=0).max()
        for loop in loops:
            dists = [arc_params(X[loop], np.asarray(r, dtype=float)) for r in rings]
            which = int(np.argmin([d.max() for _, d in dists]))
            t, d = dists[which]
            # On its outline (a chord between outline points never strays far from it)...
            assert d.max() < 0.05 * scale
            # ...and once round it, in order (up to where a chord cuts a corner and its points'
            # nearest outline points step back a little), the same loop in both shapes.
            steps = (np.diff(np.append(t, t[0])) + 0.5) % 1.0 - 0.5
            assert abs(steps.sum() - 1.0) < 1e-6 and (steps > -0.01).all()
    report = check(pair, device="cpu")
    assert report["coherent"] and report["violations"] == 0 and not report["inverted"]


# ---------------------------------------------------------------------------------------------
# Readers


def test_point_list_and_json_readers(tmp_path):
    path = tmp_path / "square.csv"
    path.write_text("x,y\n# a square with a hole\n0,0\n2;0\n2 2\n0,2\n0,0\n\n0.5,0.5\n1,0.5\n1,1\n")
    outline = read_outline(path)
    assert outline.kind == "points" and len(outline.outer) == 4 and len(outline.holes) == 1
    assert outline.area == pytest.approx(4 - 0.125)
    (tmp_path / "a.json").write_text(json.dumps([[0, 0], [0, 1], [1, 0]]))  # clockwise: flipped
    assert read_outline(tmp_path / "a.json").area == pytest.approx(0.5)
    (tmp_path / "b.json").write_text(json.dumps({"outer": [[0, 0], [3, 0], [3, 3], [0, 3]], "holes": [[[1, 1], [2, 1], [2, 2]]]}))
    assert read_outline(tmp_path / "b.json").area == pytest.approx(9 - 0.5)


def test_point_lists_as_spreadsheets_write_them(tmp_path):
    """Excel's "CSV UTF-8" starts with a byte-order mark: its first point was taken for a
    header and silently dropped (a square became a triangle). Quoted cells are numbers; a
    first line with any number in it is a point, never a header; a blank line that splits an
    outline says so."""
    square = "0,0\n4,0\n4,3\n0,3\n"
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf" + square.encode())
    assert read_outline(tmp_path / "bom.csv").area == pytest.approx(12.0)
    (tmp_path / "bom.json").write_bytes(b"\xef\xbb\xbf[[0, 0], [4, 0], [4, 3]]")
    assert read_outline(tmp_path / "bom.json").area == pytest.approx(6.0)
    (tmp_path / "quoted.csv").write_text('"x","y"\n' + "".join(f'"{a}","{b}"\n' for a, b in
                                                               (p.split(",") for p in square.split())))
    assert read_outline(tmp_path / "quoted.csv").area == pytest.approx(12.0)
    (tmp_path / "typo.csv").write_text("0,0a\n" + square[4:])
    with pytest.raises(MeshError, match=r"typo.csv line 1: cannot read '0,0a' as x,y numbers"):
        read_outline(tmp_path / "typo.csv")
    (tmp_path / "split.csv").write_text("# a comment\n0,0\n4,0\n\n4,3\n0,3\n")
    with pytest.raises(MeshError, match=r"split.csv lines 2-3: the outline has 2 distinct point\(s\).* a blank line ends a ring"):
        read_outline(tmp_path / "split.csv")


def test_svg_reader_commands_and_transforms(tmp_path):
    svg = tmp_path / "shapes.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg">'
        '<g transform="translate(100,0)"><path id="box" transform="scale(2)" d="M0,0 h10 v10 H0 Z m2,2 v2 h2 v-2 z"/></g>'
        '<path id="disc" d="M 0 0 A 10 10 0 1 0 20 0 a 10 10 0 1 0 -20 0 Z"/>'
        '<path id="curvy" d="M0 0 C 10 0 10 10 0 10 S -10 0 0 0 Z"/>'
        '<polygon id="tri" points="0,0 4,0 0,3"/>'
        '<path id="qt" d="M0 0 Q 1 1 2 0 T 4 0 L 4 -1 L 0 -1 z"/>'
        '<path id="open" d="M0 0 L 5 5"/>'
        "</svg>"
    )
    box = read_outline(svg)  # the first closed path
    assert box.area == pytest.approx(4 * (100 - 4))
    assert len(box.holes) == 1 and box.outer[:, 0].min() == pytest.approx(100)
    assert box.outer[:, 1].max() == pytest.approx(0)  # y points up: the box hangs below 0
    assert len(box.nodes) == 4
    disc = read_outline(svg, path_id="disc")
    assert disc.area == pytest.approx(np.pi * 100, rel=1e-3)
    curvy = read_outline(svg, path_id="curvy")  # two cubic halves, the second reflected (S)
    assert curvy.area == pytest.approx(2 * 60.0, rel=1e-4) and len(curvy.nodes) == 2
    assert read_outline(svg, path_id="tri").area == pytest.approx(6.0)
    # Q bulges one way, T reflects its control point: the bumps cancel over the 4 x 1 block.
    assert read_outline(svg, path_id="qt").area == pytest.approx(4.0, rel=1e-4)
    with pytest.raises(MeshError, match="no closed subpath"):
        read_outline(svg, path_id="open")
    with pytest.raises(MeshError, match="no <path>, <polygon>, <polyline>, <rect>, <circle> or <ellipse> with id 'nope'"):
        read_outline(svg, path_id="nope")


def test_png_reader_alpha_threshold_and_holes(tmp_path):
    yy, xx = np.mgrid[:120, :160]
    r = np.hypot(xx - 80, yy - 60)
    alpha = (np.clip(45.5 - r, 0, 1) * np.clip(r - 15.5, 0, 1) * 255).astype(np.uint8)
    rgba = np.zeros((120, 160, 4), dtype=np.uint8)
    rgba[..., 3] = alpha
    rgba[5:9, 5:9, 3] = 255  # a speck: not the largest region
    iio.imwrite(tmp_path / "ring.png", rgba)
    ring = read_outline(tmp_path / "ring.png")
    assert len(ring.holes) == 1 and ring.left_out == 1  # the speck
    assert ring.area == pytest.approx(np.pi * (45**2 - 16**2), rel=0.03)
    grey = np.full((120, 160), 255, dtype=np.uint8)
    grey[r < 30] = 0  # a dark disc on white, no alpha
    iio.imwrite(tmp_path / "disc.png", grey)
    disc = read_outline(tmp_path / "disc.png", threshold=0.5)
    assert disc.area == pytest.approx(np.pi * 30**2, rel=0.03) and not disc.holes and disc.left_out == 0
    grey[58:62, 78:82] = 255  # a hole with a dot inside: a speck, under 0.2 % of the shape, not a part
    grey[60, 80] = 0
    iio.imwrite(tmp_path / "dot.png", grey)
    dot = read_outline(tmp_path / "dot.png", threshold=0.5)
    assert len(dot.holes) == 1 and dot.left_out == 0
    block = np.full((120, 160), 255, dtype=np.uint8)
    block[10:110, 30:130] = 0  # 10,000 pixels: a hole under 20 is a speck, filled
    block[50:54, 50:54] = 255
    block[52, 52] = 0  # its dot joins the shape with it
    block[2:4, 2:4] = block[115, 150] = 0  # specks (under 20 pixels): not parts
    block[112:118, 2:6] = 0  # 24 pixels: a part
    iio.imwrite(tmp_path / "speck.png", block)
    speck = read_outline(tmp_path / "speck.png", threshold=0.5)
    assert not speck.holes and speck.left_out == 1
    iio.imwrite(tmp_path / "empty.png", np.zeros((20, 20, 4), dtype=np.uint8))
    with pytest.raises(MeshError, match="empty.png: the silhouette is empty"):
        read_outline(tmp_path / "empty.png")
    (tmp_path / "junk.png").write_bytes(b"not a png at all")
    with pytest.raises(MeshError, match="junk.png: cannot read it as an image"):
        read_outline(tmp_path / "junk.png")


@pytest.mark.parametrize("suffix", [".jpg", ".webp", ".bmp", ".tif", ".gif"])
def test_silhouettes_from_other_pictures(tmp_path, suffix):
    """A scanned drawing is a JPEG, not a PNG: dark on light, traced by luminance like a PNG
    without alpha."""
    from PIL import Image

    grey = np.full((60, 80), 250, np.uint8)
    grey[10:40, 20:70] = 5  # a dark 50 x 30 block
    Image.fromarray(grey).save(tmp_path / f"scan{suffix}")
    block = read_outline(tmp_path / f"scan{suffix}")
    assert block.area == pytest.approx(50 * 30, rel=0.03) and not block.holes


def test_a_float_picture_beyond_0_1_is_refused_not_misread(tmp_path):
    from PIL import Image

    Image.fromarray(np.full((20, 30), 200.0, np.float32)).save(tmp_path / "float.tif")
    with pytest.raises(MeshError, match=r"float.tif: its floating-point values reach 200"):
        read_outline(tmp_path / "float.tif")


def test_an_opaque_alpha_channel_is_no_silhouette(tmp_path):
    """An RGBA export whose alpha is 255 everywhere traced the whole image's border; its
    luminance holds the drawing."""
    rgba = np.full((60, 80, 4), 250, np.uint8)
    rgba[..., 3] = 255
    rgba[10:40, 20:70, :3] = 5
    iio.imwrite(tmp_path / "opaque.png", rgba)
    assert read_outline(tmp_path / "opaque.png").area == pytest.approx(50 * 30, rel=0.03)


def test_png_silhouettes_are_read_as_viewers_show_them(tmp_path):
    """A PNG with an EXIF orientation is traced upright, as its texture is read (pictures.py):
    a pair made from it and textured from it (--uv pixels) line up."""
    from PIL import Image

    from gpumorph.render import load_image

    rgba = np.zeros((40, 60, 4), np.uint8)
    rgba[2:12, 3:33] = (255, 0, 0, 255)  # a 30 x 10 bar near the top left of a 60 x 40 image
    picture = Image.fromarray(rgba)
    exif = picture.getexif()
    exif[0x0112] = 6  # shown turned a quarter clockwise: 40 wide, 60 high
    picture.save(tmp_path / "turned.png", exif=exif)
    bar = read_outline(tmp_path / "turned.png")
    (x0, y0), (x1, y1) = bar.outer.min(axis=0), bar.outer.max(axis=0)
    assert x1 - x0 == pytest.approx(10, abs=1.5) and y1 - y0 == pytest.approx(30, abs=1.5)  # upright: tall
    shown = load_image(tmp_path / "turned.png")
    assert shown.shape[:2] == (60, 40)
    rows, columns = np.nonzero(shown[..., 3])
    height = shown.shape[0]  # pixels with y up, as --uv pixels reads them
    assert x0 == pytest.approx(columns.min(), abs=1.5) and y1 == pytest.approx(height - rows.min(), abs=1.5)


@pytest.mark.parametrize(
    "text, message",
    [
        ("0,0\n1,1\n1,0\n0,1\n", "crosses itself"),
        ("0,0\n1,1\n", "at least 3"),
        ("0,0\n1,1\n2,2\n", "no area"),
        ("0,0\n1,0\nfoo,1\n", "line 3: cannot read"),
        ("", "no points"),
    ],
)
def test_bad_outlines_name_the_file(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(MeshError, match=message) as error:
        read_outline(path)
    assert str(path) in str(error.value)


@pytest.mark.parametrize("text, message", [
    ("[" * 100000 + "]" * 100000, r"the JSON nests lists or objects too deeply to read; an outline is \[\[x, y\], \.\.\.\]"),
    ('{"outer": [[0, 0], [1, 0], [0, 1]], "holes": 5}', "'holes' must be a list of rings of \\[x, y\\] points"),
    ('{"outer": [[0, 0], [1, 0], [0, 1]], "holes": null}', "'holes' must be a list"),
    ("[[0, 0], [1, 0], [0, " + "9" * 400 + "]]", "the outline holds an integer beyond the float64 range"),
    ("[[0, 0], [1, 0], [0, " + "9" * 5000 + "]]", "cannot read it as JSON: a number in it has more digits than Python converts"),
])
def test_bad_json_outlines_are_one_line_errors(tmp_path, capsys, text, message):
    from gpumorph.cli import main

    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(MeshError, match=rf"^{re.escape(str(path))}: {message}"):
        read_outline(path)
    square = tmp_path / "square.csv"
    square.write_text("0,0\n1,0\n1,1\n0,1\n")
    assert main(["pair", str(path), str(square), "-o", str(tmp_path / "p.npz")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"gpumorph: error: {path}: ") and err.count("\n") == 1, err


def test_svg_basic_shapes_are_the_paths_svg_defines(tmp_path):
    """<rect> (rounded too), <circle> and <ellipse>: what a drawing program writes for the
    simplest shapes, with their units and transforms; a shape of no area is passed over."""
    svg = tmp_path / "basic.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="200mm" height="100mm">'
        '<rect id="flat" x="1" y="1" width="0" height="5"/>'
        '<rect id="box" x="10" y="20" width="30" height="40"/>'
        '<rect id="rounded" width="40" height="20" rx="5"/>'
        '<rect id="capped" width="40" height="20" ry="50"/>'
        '<circle id="disc" cx="5" cy="5" r="10"/>'
        '<ellipse id="oval" rx="20" ry="10" transform="rotate(90)"/>'
        '<ellipse id="round" rx="3"/>'
        '<circle id="inch" r="1in"/><circle id="mm" r="25.4mm"/>'
        '<circle id="relative" r="50%"/>'
        "</svg>"
    )
    box = read_outline(svg)  # no path or polygon: the first basic shape with any area ("flat" has none)
    assert box.name.endswith("rect id='box'") and box.area == pytest.approx(1200.0) and len(box.nodes) == 4
    assert box.outer.min(axis=0) == pytest.approx([10, -60]) and box.outer.max(axis=0) == pytest.approx([40, -20])
    rounded = read_outline(svg, path_id="rounded")  # ry takes rx's value
    assert rounded.area == pytest.approx(800 - (4 - np.pi) * 25, rel=1e-5) and len(rounded.nodes) == 8
    capped = read_outline(svg, path_id="capped")  # rx = ry = 50, each clamped to half its side: an ellipse
    assert capped.area == pytest.approx(np.pi * 20 * 10, rel=1e-5)
    disc = read_outline(svg, path_id="disc")
    assert disc.area == pytest.approx(np.pi * 100, rel=1e-5) and len(disc.nodes) == 4
    assert disc.outer.max(axis=0) == pytest.approx([15, 5], abs=1e-9)
    oval = read_outline(svg, path_id="oval")  # turned a quarter: tall
    assert oval.area == pytest.approx(np.pi * 200, rel=1e-5)
    assert oval.outer.max(axis=0) == pytest.approx([10, 20], abs=1e-6)
    assert read_outline(svg, path_id="round").area == pytest.approx(np.pi * 9, rel=1e-5)
    inch = read_outline(svg, path_id="inch").area
    assert inch == pytest.approx(np.pi * 96**2, rel=1e-5) and read_outline(svg, path_id="mm").area == pytest.approx(inch)
    with pytest.raises(MeshError, match="rect id='flat' has no area"):
        read_outline(svg, path_id="flat")
    with pytest.raises(MeshError, match=r"circle id='relative': cannot read its r='50%'"):
        read_outline(svg, path_id="relative")


def test_svg_outlines_come_from_what_is_drawn(tmp_path):
    """Illustrator writes a clip path's <rect> in <defs>, Inkscape keeps hidden layers: neither
    is drawn, so neither is the outline."""
    svg = tmp_path / "exported.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg"><defs><clipPath id="clip"><rect width="500" height="500"/>'
        '</clipPath></defs><symbol id="sym"><circle r="7"/></symbol>'
        '<g id="layer1" style="fill:red; display: none"><rect width="3" height="3"/></g>'
        '<rect id="off" width="2" height="2" display="none"/>'
        '<g clip-path="url(#clip)"><circle id="drawn" cx="50" cy="50" r="40"/></g></svg>'
    )
    outline = read_outline(svg)
    assert outline.name.endswith("circle id='drawn'") and outline.area == pytest.approx(np.pi * 1600, rel=1e-5)
    for hidden in ("off", "clip", "sym"):
        with pytest.raises(MeshError, match=f"the element with id '{hidden}' is not drawn"):
            read_outline(svg, path_id=hidden)


def test_svg_paths_win_over_a_background_rectangle(tmp_path):
    """Drawings often start with a background <rect> (width="100%" or the page's size): the
    first path or polygon is the outline, as before rects were read; a rect only where the
    file has no path or polygon."""
    svg = tmp_path / "drawing.svg"
    for background in ('<rect width="100%" height="100%" fill="white"/>', '<rect width="800" height="600"/>'):
        svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg">{background}'
                       '<polygon id="shape" points="0,0 4,0 0,3"/><circle r="5"/></svg>')
        assert read_outline(svg).name.endswith("polygon id='shape'")
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><rect width="100%" height="50"/></svg>')
    with pytest.raises(MeshError, match=r"no closed .* found; passed over rect: cannot read its width='100%'"):
        read_outline(svg)
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><text x="0" y="10">Logo</text></svg>')
    with pytest.raises(MeshError, match=r"no closed .* found; its <text> is not an outline: convert it to paths"):
        read_outline(svg)


def test_svg_filled_shapes_win_over_outlines_drawn_with_fill_none(tmp_path):
    """A page frame or a guide drawn as a line (fill="none", as an attribute, in style or from
    a group) before the shape became the outline; a filled path or polygon wins now, then an
    unfilled one (line art), then the basic shapes likewise."""
    svg = tmp_path / "framed.svg"
    frame = '<path id="frame" d="M-50 -50 H150 V150 H-50 Z" style="fill:none;stroke:#000"/>'
    shape = '<polygon id="shape" points="0,0 40,0 0,30"/>'
    for before in (frame, '<g fill="none">' + frame.replace(' style="fill:none;stroke:#000"', "") + "</g>"):
        svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg">{before}{shape}</svg>')
        assert read_outline(svg).name.endswith("polygon id='shape'")
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" viewBox="-50 -50 200 200">'
                   '<rect x="-50" y="-50" width="200" height="200" fill="white"/>'
                   f'{frame}<path id="line" d="M0 0 H10 V10 Z" fill="none"/></svg>')
    assert read_outline(svg).name.endswith("path id='frame'")  # line art: the first, over the canvas's background
    # a filled basic shape comes before a frame drawn as a line (review), and a canvas-sized
    # background rect (Figma writes one for a frame's fill) comes last
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" width="200mm" height="100mm" viewBox="0 0 200 100">'
                   f'<rect width="200" height="100" fill="#fff"/>{frame}<circle id="dot" cx="50" cy="50" r="20"/></svg>')
    assert read_outline(svg).name.endswith("circle id='dot'")
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="200" height="100"><rect id="bg" width="200" '
                   'height="100"/></svg>')
    assert read_outline(svg).name.endswith("rect id='bg'")  # the background, where it is all there is
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><g fill="none"><rect id="guide" width="9" height="9"/>'
                   '<circle id="dot" r="2" fill="#c00"/></g></svg>')
    assert read_outline(svg).name.endswith("circle id='dot'")  # its own fill over its group's
    assert read_outline(svg, path_id="guide").area == pytest.approx(81)  # --path takes what it names


def test_svg_style_sheets_hide_and_unfill_as_exporters_write_them(tmp_path):
    """Illustrator writes its styles as classes in a <style> sheet (often in CDATA): a class
    with display:none hides a layer, one with fill:none marks a frame; an id rule outranks a
    class, a class a tag, and the style attribute all of them; an !important rule outranks
    every rule that is not."""
    svg = tmp_path / "illustrator.svg"
    svg.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg"><defs><style><![CDATA[ /* exported */ .st0{fill:none;stroke:#000;}'
        ' .st1 { fill: #C00 } .off{display: NONE !important} .gone{display: none} path{fill:none}'
        ' #keep, #forced {display:inline} ]]></style></defs>'
        '<g class="off"><polygon id="hidden" points="0,0 90,0 0,90"/></g>'
        '<polygon id="forced" class="off" points="0,0 80,0 0,80"/>'
        '<rect class="st0" id="frame" x="-9" y="-9" width="99" height="99"/>'
        '<path id="plain" d="M0 0 H5 V5 Z"/>'  # unfilled by the tag rule
        '<path id="shape" class="st1" d="M0 0 H20 V10 Z"/>'  # the class outranks the tag rule
        '<polygon id="keep" class="gone" points="0,0 7,0 0,7"/>'  # the id rule outranks the class
        "</svg>"
    )
    assert read_outline(svg).name.endswith("path id='shape'")
    for hidden in ("hidden", "forced"):  # forced: the class's !important outranks the id rule
        with pytest.raises(MeshError, match=f"the element with id '{hidden}' is not drawn"):
            read_outline(svg, path_id=hidden)
    assert read_outline(svg, path_id="keep").area == pytest.approx(24.5)
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><style>.a{fill:none}</style>'
                   '<path id="one" class="a" d="M0 0 H5 V5 Z" style="fill:red"/>'
                   '<path id="two" d="M0 0 H9 V9 Z"/></svg>')
    assert read_outline(svg).name.endswith("path id='one'")  # the style attribute outranks the sheet
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><style>@media print { .p{display:none} } .q{fill:none}'
                   '</style><path id="one" class="p" d="M0 0 H5 V5 Z"/><path class="q" d="M0 0 H9 V9 Z"/></svg>')
    assert read_outline(svg).name.endswith("path id='one'")  # a print-only rule does not hide it on screen
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><g style="visibility:hidden"><path id="off" '
                   'd="M0 0 H50 V50 Z"/><path id="back" d="M0 0 H5 V5 Z" visibility="visible"/></g></svg>')
    assert read_outline(svg).name.endswith("path id='back'")  # visibility: hidden, and a child shown again
    with pytest.raises(MeshError, match="the element with id 'off' is not drawn"):
        read_outline(svg, path_id="off")


def test_svg_holes_follow_the_fill_rule(tmp_path):
    """Under nonzero (SVG's default) an inner subpath that winds the same way as the outline is
    filled, not a hole: it was taken for one. Under evenodd (attribute, style, a class, or a
    group's) every inner subpath is a hole; one winding the other way is a hole under both."""
    same = "M0 0 H10 V10 H0 Z M2 2 H4 V4 H2 Z"  # both subpaths wind the same way
    other = "M0 0 H10 V10 H0 Z M2 2 V4 H4 V2 Z"
    svg = tmp_path / "rule.svg"
    cases = [(f'<path d="{same}"/>', 100, 0), (f'<path d="{other}"/>', 96, 1),
             (f'<path d="{same}" fill-rule="evenodd"/>', 96, 1),
             (f'<path d="{same}" style="fill-rule:evenodd"/>', 96, 1),
             (f'<style>.e{{fill-rule:evenodd}}</style><g class="e"><path d="{same}"/></g>', 96, 1),
             (f'<g fill-rule="evenodd"><path d="{same}" fill-rule="nonzero"/></g>', 100, 0),
             # a reversed ring inside a same-way one: winding 2 - 1 = 1 there, filled (review)
             ('<path d="M0 0H10V10H0Z M1 1H9V9H1Z M3 3V7H7V3Z"/>', 100, 0),
             # a reversed ring inside a reversed one (the hole's island) is no hole of the outline
             ('<path d="M0 0H10V10H0Z M1 1V9H9V1Z M3 3H7V7H3Z"/>', 100 - 64, 1)]
    for body, area, holes in cases:
        svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg">{body}</svg>')
        outline = read_outline(svg)
        assert (outline.area, len(outline.holes)) == (pytest.approx(area), holes), body


def test_svg_polylines_are_outlines_where_they_close(tmp_path):
    svg = tmp_path / "lines.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><polyline id="open" points="0,0 9,0 9,9"/>'
                   '<polyline id="closed" points="0,0 4,0 4,3 0,3 0,0"/></svg>')
    closed = read_outline(svg)  # the open one is passed over
    assert closed.name.endswith("polyline id='closed'") and closed.area == pytest.approx(12) and len(closed.nodes) == 4
    with pytest.raises(MeshError, match="polyline id='open' is open: its last point is not its first"):
        read_outline(svg, path_id="open")


def test_outlines_keep_the_drawings_colour(tmp_path):
    """The colour a drawing is painted in (render --fill auto): an SVG shape's fill as written,
    inherited or from a sheet (none for a gradient; SVG's black where no fill is given), and a
    picture's mean colour inside its silhouette."""
    svg = tmp_path / "colours.svg"
    cases = [('<path d="M0 0H4V4Z" fill="#c00"/>', (0.8, 0.0, 0.0)),
             ('<g style="fill: rgb(10%, 20%, 30%)"><path d="M0 0H4V4Z"/></g>', (0.1, 0.2, 0.3)),
             ('<style>.a{fill:navy}</style><path class="a" d="M0 0H4V4Z"/>', (0.0, 0.0, 128 / 255)),
             ('<path d="M0 0H4V4Z" fill="url(#gradient)"/>', None),
             ('<path d="M0 0H4V4Z" fill="none" stroke="#00ff00"/>', (0.0, 1.0, 0.0)),  # line art: its stroke
             ('<path d="M0 0H4V4Z" fill="none"/>', None),
             ('<path d="M0 0H4V4Z"/>', (0.0, 0.0, 0.0))]
    for body, colour in cases:
        svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg">{body}</svg>')
        got = read_outline(svg).colour
        assert (got is None) if colour is None else got == pytest.approx(colour, abs=1e-9), body
    rgb = np.full((40, 60, 3), 255, np.uint8)
    rgb[5:35, 10:50] = (20, 120, 200)
    iio.imwrite(tmp_path / "blue.png", rgb)
    assert read_outline(tmp_path / "blue.png").colour == pytest.approx((20 / 255, 120 / 255, 200 / 255), abs=1e-6)
    pair = compatible_pair(tmp_path / "blue.png", svg, triangles=200)
    assert pair.provenance["colours"] == [[round(20 / 255, 6), round(120 / 255, 6), round(200 / 255, 6)], [0, 0, 0]]


def test_svg_groups_nested_deeper_than_python_recurses(tmp_path):
    svg = tmp_path / "deep.svg"
    depth = 5000
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg">' + '<g transform="translate(1,0)">' * depth
                   + '<polygon points="0,0 4,0 0,3"/>' + "</g>" * depth + "</svg>")
    outline = read_outline(svg)
    assert outline.area == pytest.approx(6.0) and outline.outer[:, 0].min() == pytest.approx(depth)


def test_outline_files_are_read_up_to_the_limit_pipes_and_devices_too(tmp_path):
    import os
    import threading

    square = tmp_path / "square.csv"
    square.write_text("0,0\n1,0\n1,1\n0,1\n")
    size = square.stat().st_size
    assert read_outline(square, max_bytes=size).area == pytest.approx(1.0)
    # `gpumorph pair` has no --max-input: the message names no option
    with pytest.raises(MeshError, match=rf"^{re.escape(str(square))}: the file is {size} bytes, over the {size - 1} "
                                        r"bytes input limit$"):
        read_outline(square, max_bytes=size - 1)
    if os.path.exists("/dev/zero"):
        for suffix in (".csv", ".json", ".svg", ".png"):
            endless = tmp_path / f"zero{suffix}"
            endless.symlink_to("/dev/zero")  # once: "no such file", or read until memory ran out
            with pytest.raises(MeshError, match=rf"^{re.escape(str(endless))}: the file holds more than the 1\.0 KiB "
                                                r"input limit$"):
                compatible_pair(endless, square, max_bytes=1024)
    if hasattr(os, "mkfifo"):
        fifo = tmp_path / "pipe.csv"
        os.mkfifo(fifo)
        writer = threading.Thread(target=lambda: fifo.write_text(square.read_text()), daemon=True)
        writer.start()
        assert read_outline(fifo).area == pytest.approx(1.0)
        writer.join(10)
    folder = tmp_path / "folder.svg"
    folder.mkdir()
    with pytest.raises(MeshError, match=rf"^{re.escape(str(folder))}: cannot read it"):
        read_outline(folder)


def test_bad_files_and_options(tmp_path):
    with pytest.raises(MeshError, match="no such file"):
        read_outline(tmp_path / "missing.svg")
    with pytest.raises(MeshError, match="unknown outline file type"):
        read_outline(tmp_path / "shape.obj")
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    with_hole = {"outer": square * 3, "holes": [square + 1]}
    with pytest.raises(MeshError, match="hole"):
        compatible_pair(square, with_hole)
    with pytest.raises(UsageError, match="not both"):
        compatible_pair(square, square, triangles=10, max_area=0.1)
    with pytest.raises(MeshError, match="not in the same order"):
        compatible_pair(square, square, match="0:0,1:3,2:2")
    with pytest.raises(MeshError, match="out of range"):
        compatible_pair(square, square, match="0:9")
    with pytest.raises(UsageError, match="cannot read"):
        compatible_pair(square, square, match="0:1,x")


# ---------------------------------------------------------------------------------------------
# Correspondence


def test_best_start_finds_the_rotation_of_the_listing():
    ring = circle(n=40, stretch=(2.0, 1.0))
    shifted = make_outline(np.roll(ring, 13, axis=0))
    corr = correspond(make_outline(ring), shifted, 40)
    np.testing.assert_allclose(corr.target[0], corr.source[0], atol=2e-3)
    assert corr.info["start"]["mean_squared_distance"] < 1e-5


# ---------------------------------------------------------------------------------------------
# Pairs


@settings(max_examples=6, **SETTINGS)
@given(
    st.lists(st.tuples(st.floats(1, 3), st.floats(0.3, 1)), min_size=6, max_size=14),
    st.lists(st.tuples(st.floats(1, 3), st.floats(0.3, 1)), min_size=6, max_size=14),
)
def test_random_star_pairs(a, b):
    src, dst = star(*zip(*a)), star(*zip(*b))
    pair = compatible_pair(src, dst, triangles=300)
    assert_valid(pair, [src], [dst], MIN_ANGLE_STARS)


@settings(max_examples=6, **SETTINGS)
@given(
    st.tuples(st.floats(3, 8), st.floats(0.6, 1.2), st.floats(-3, 3), st.floats(-2, 2)),
    st.tuples(st.floats(3, 8), st.floats(0.6, 1.2), st.floats(-3, 3), st.floats(-2, 2)),
    st.booleans(),
)
def test_random_bent_bar_pairs(a, b, pinned):
    """Hooks and S-bends: not star-shaped. With the corners pinned, the angle bound holds;
    without, the pair is still valid in both shapes."""
    try:
        src, dst = make_outline(bar(*a)).outer, make_outline(bar(*b)).outer
    except MeshError:  # bent so far that the bar crosses itself
        return
    src, dst = bar(*a), bar(*b)
    pair = compatible_pair(src, dst, triangles=300, match=corners() if pinned else None)
    assert_valid(pair, [src], [dst], MIN_ANGLE_PINNED if pinned else 0.0)


def test_bar_to_spiral_and_landmarks_exact():
    src, dst = bar(length=26.0), spiral(1.5)
    pair = compatible_pair(src, dst, triangles=800, match=corners())
    assert_valid(pair, [src], [dst], MIN_ANGLE_PINNED)
    for i, j, vertex in pair.provenance["landmarks"]:
        np.testing.assert_array_equal(pair.source[vertex], src[i])
        np.testing.assert_array_equal(pair.target[vertex], dst[j])


def test_polygon_with_a_hole():
    src = {"outer": circle(1.0), "holes": [circle(0.4, (0.2, 0.0))]}
    dst = {"outer": circle(1.0, stretch=(2.0, 1.0)), "holes": [circle(0.3, (-0.8, 0.0), stretch=(1.0, 1.6))]}
    pair = compatible_pair(src, dst, triangles=600)
    assert_valid(pair, [src["outer"], src["holes"][0]], [dst["outer"], dst["holes"][0]], MIN_ANGLE_STARS)
    assert pair.provenance["holes"][0]["target_hole"] == 0 and len(pair.provenance["bridges"]) == 1


def test_big_pair_by_subdivision_and_max_area():
    src, dst = circle(1.0, n=90), star(np.ones(12), [1.0, 0.6] * 6)
    pair = compatible_pair(src, dst, triangles=20000)
    assert pair.provenance["subdivision_levels"] >= 1
    assert 0.7 * 20000 < pair.n_triangles < 1.4 * 20000
    assert_valid(pair, [src], [dst], MIN_ANGLE_STARS)
    # Points added on the boundary lie on the outline wherever that stayed valid.
    assert sum(pair.provenance["snapped_boundary_vertices"]) > 0
    capped = compatible_pair(src, dst, max_area=0.01)
    assert (doubled_areas(capped.source, capped.triangles) / 2 <= 0.01).all()


def test_many_outline_points_drop_subdivision_levels_rather_than_overshoot():
    """Outline points closer than the interior's edges make the coarse mesh finer: subdividing
    it as often as the count asked for alone says made 9,864 triangles here for 2000 asked
    (400 points) and 151,680 for 20,000. Fewer levels keep the count within OVERSHOOT times
    the count asked, or as low as the outline's points allow with no subdivision at all."""
    from gpumorph.shapes.build import OVERSHOOT

    src, dst = circle(1.0, n=90), circle(1.0, n=90, stretch=(1.5, 1.0))
    for points, triangles, before in ((400, 2000, 9864), (400, 20000, 151680)):
        pair = compatible_pair(src, dst, points=points, triangles=triangles)
        assert pair.provenance["outline_points"][0] == points
        assert pair.n_triangles <= OVERSHOOT * triangles or pair.provenance["subdivision_levels"] == 0
        assert triangles * 0.7 < pair.n_triangles < before / 2
        assert_valid(pair, [src], [dst], MIN_ANGLE_STARS)
    capped = compatible_pair(src, dst, points=400, max_area=0.01)
    assert (doubled_areas(capped.source, capped.triangles) / 2 <= 0.01).all()


def test_fewer_subdivision_levels_never_at_the_cost_of_thinner_triangles(monkeypatch):
    """Onto a star, the finer coarse mesh of fewer levels refines to thinner triangles: the
    build keeps its levels there (more triangles than asked, at the angles they had)."""
    from gpumorph.shapes import build

    src, dst = circle(1.0, n=90), star(np.ones(12), [1.0, 0.6] * 6)
    kept = compatible_pair(src, dst, points=400, triangles=2000)
    monkeypatch.setattr(build, "KEPT_ANGLE", 0.0)  # counts alone
    fewer = compatible_pair(src, dst, points=400, triangles=2000)
    assert fewer.n_triangles < kept.n_triangles
    assert fewer.provenance["subdivision_levels"] < kept.provenance["subdivision_levels"]
    smallest = [min(pair.provenance["min_angle_source"], pair.provenance["min_angle_target"]) for pair in (kept, fewer)]
    assert smallest[1] < smallest[0]
    assert_valid(kept, [src], [dst], MIN_ANGLE_STARS)


def test_identical_shapes_give_identical_meshes():
    src = bar(turn=1.0)
    pair = compatible_pair(src, src, triangles=300)
    np.testing.assert_allclose(pair.source, pair.target, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Files, the command, provenance


def write_svg(path, outline):
    d = "M " + " L ".join(f"{x:.6f},{-y:.6f}" for x, y in outline) + " Z"
    path.write_text(f'<svg xmlns="http://www.w3.org/2000/svg"><path id="shape" d="{d}"/></svg>')


def run_pair_command(argv):
    parser = argparse.ArgumentParser()
    from gpumorph.cli.pair import add_pair_command

    add_pair_command(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["pair", *argv])
    return args.run(args)


def test_pair_max_area_reads_the_source_once(tmp_path, monkeypatch, capsys):
    """pair --max-area read the source outline for its size check and again to build."""
    from gpumorph.shapes import readers

    square = tmp_path / "square.csv"
    square.write_text("0,0\n4,0\n4,4\n0,4\n")
    reads = []
    real = readers.read_bytes
    monkeypatch.setattr(readers, "read_bytes", lambda path, *a, **k: reads.append(str(path)) or real(path, *a, **k))
    out = tmp_path / "pair.npz"
    assert run_pair_command([str(square), str(square), "-o", str(out), "--max-area", "0.5"]) == 0
    assert reads == [str(square), str(square)]  # the source once, the target once
    assert MeshPair.load(out).n_triangles >= 32


def test_pair_command_svg_to_png_with_provenance(tmp_path, capsys):
    write_svg(tmp_path / "a.svg", bar(length=6.0, turn=1.0) * 20)
    yy, xx = np.mgrid[:100, :160]
    rgba = np.zeros((100, 160, 4), dtype=np.uint8)
    rgba[..., 3] = 255 * ((np.abs(xx - 80) < 60) & (np.abs(yy - 50) < 12))
    iio.imwrite(tmp_path / "b.png", rgba)
    out = tmp_path / "pair.npz"
    assert run_pair_command([str(tmp_path / "a.svg"), str(tmp_path / "b.png"), "-o", str(out), "--triangles", "400",
                             "--path", "shape"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"wrote {out}: compatible pair of") and "smallest angle" in line
    pair = MeshPair.load(out)  # an ordinary pair file: the extra key is ignored
    provenance = load_provenance(out)
    assert provenance["triangles"] == pair.n_triangles and provenance["target"].endswith("b.png")
    assert check(pair, device="cpu")["coherent"]
    with pytest.raises(UsageError, match="writes a .npz"):
        run_pair_command([str(tmp_path / "a.svg"), str(tmp_path / "b.png"), "-o", str(tmp_path / "x.obj")])


def test_save_pair_round_trip(tmp_path):
    pair = compatible_pair(circle(n=30), circle(n=30, stretch=(1.5, 1.0)), triangles=100)
    save_pair(pair, tmp_path / "p.npz")
    loaded = MeshPair.load(tmp_path / "p.npz")
    np.testing.assert_array_equal(loaded.triangles, pair.triangles)
    assert load_provenance(tmp_path / "p.npz")["method"] == pair.provenance["method"]


# ---------------------------------------------------------------------------------------------
# The examples (they render: skipped where no headless OpenGL context can be made)


def load_example(name):
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[1] / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"gpumorph_example_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name, files", [("pair_from_svg", ("pose_a.svg", "pose_b.svg")),
                                         ("pair_from_png", ("ring.png", "star.png"))])
def test_examples_draw_pair_and_render(tmp_path, capsys, name, files):
    from gpumorph.errors import RenderError
    from gpumorph.render import create_context

    try:
        create_context().release()
    except RenderError as error:
        pytest.skip(f"no headless OpenGL: {error}")
    module = load_example(name)
    out = tmp_path / "morph.mp4"
    assert module.main(["-o", str(out), "--triangles", "600", "--count", "3", "--size", "64x64", "--device", "cpu"]) == 0
    text = capsys.readouterr().out
    assert "compatible pair of" in text and "0 incoherent dual edges, 0 inverted triangles" in text
    assert "rendered 3 frames (64x64)" in text and out.exists()
    for f in files:
        assert (tmp_path / f).exists()
    pair = compatible_pair(tmp_path / files[0], tmp_path / files[1], triangles=300)
    assert check(pair, device="cpu")["coherent"]


def test_fill_holes_morphs_drawings_with_different_numbers_of_holes(tmp_path, capsys):
    """A ring into a disc is refused, naming --fill-holes; with it, the ring is morphed as a
    disc, and the line and the provenance say so."""
    from gpumorph.cli import main

    t = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
    circle = np.stack([np.cos(t), np.sin(t)], axis=1)
    ring = {"outer": 2.0 * circle, "holes": [0.8 * circle[::-1]]}
    with pytest.raises(MeshError, match=r"has 1 hole\(s\) but .* has 0: a compatible pair needs the same number "
                                        r"\(pair --fill-holes morphs both as if they had none\)"):
        compatible_pair(ring, circle, triangles=300)
    pair = compatible_pair(ring, circle, triangles=300, fill_holes=True)
    assert pair.provenance["holes_filled"] == [1, 0] and pair.notes[-1].endswith("; filled the source's 1 hole")
    assert len(pair.provenance["outline_points"]) == 1  # one ring: no hole meshed
    a, b, c = (pair.source[pair.triangles[:, k]] for k in range(3))
    area = 0.5 * np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]).sum()
    assert area == pytest.approx(4.0 * np.pi, rel=0.01)  # the whole disc of radius 2, its hole filled
    path = tmp_path / "ring.json"
    path.write_text(json.dumps({"outer": ring["outer"].tolist(), "holes": [h.tolist() for h in ring["holes"]]}))
    np.savetxt(tmp_path / "disc.csv", circle, delimiter=",")
    assert main(["pair", str(path), str(tmp_path / "disc.csv"), "-o", str(tmp_path / "p.npz"), "--triangles", "300",
                 "--fill-holes"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("; filled the source's 1 hole")
    pair = compatible_pair(circle, ring, triangles=300, fill_holes=True)
    assert pair.provenance["holes_filled"] == [0, 1] and pair.notes[-1].endswith("; filled the target's 1 hole")
    # --max-area counts the filled area: the disc's 4 pi, not the ring's 3.36 pi
    code = main(["pair", str(path), str(tmp_path / "disc.csv"), "-o", str(tmp_path / "q.npz"), "--max-area", "1e-7",
                 "--fill-holes"])
    err = capsys.readouterr().err
    assert code == 2 and "the source's area, 12.5" in err, err
