"""SVG as tools write it: path data, transforms and exporters' files (a robustness sweep)."""
import time

import numpy as np
import pytest

from gpumorph.errors import MeshError
from gpumorph.shapes.readers import read_outline


def _read(tmp_path, body, **kwargs):
    svg = tmp_path / "drawing.svg"
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg">{body}</svg>')
    return read_outline(svg, **kwargs)


@pytest.mark.parametrize("gap", [0.1, 1e-6])
def test_an_arc_whose_end_points_nearly_meet_is_sampled_by_its_own_size(tmp_path, gap):
    # The sampling's spacing came from the end points alone: a gap of 0.1 gave 313k points (minutes),
    # 1e-6 a MemoryError. The arc's own extent counts now.
    start = time.perf_counter()
    outline = _read(tmp_path, f'<path d="M0 0A5 5 0 1 0 {gap} 0z"/>')
    assert time.perf_counter() - start < 5
    assert len(outline.outer) < 10000
    assert outline.area == pytest.approx(np.pi * 25, rel=1e-4)
    assert np.ptp(outline.outer, axis=0) == pytest.approx([10, 10], rel=1e-4)


def test_path_data_grammar(tmp_path):
    cases = {
        "M0 0 10 0 10 10 0 10z": 100,  # pairs after a moveto are linetos
        "m0 0 10 0 0 10 -10 0z": 100,
        "M-.5.5L.5.5.5-.5-.5-.5z": 1,  # numbers glued together
        "M0 0L10-5 20 0z": 50,
        "M0,0L1e-3-2 3,0z": 3,
        "M0 0L10. 0L10. .1e2z": 50,
        "M0 0a1 1 0 102 0a1 1 0 10-2 0z": np.pi,  # compact arc flags
        "M0 0a1 1 0 0110 0a1 1 0 01-10 0z": np.pi * 25,
        "M0 0A1 1 0 0 0 10 0z": np.pi * 25 / 2,  # radii too small: scaled up
        "M0 0A0 5 0 0 1 10 0L10 10L0 10z": 100,  # a radius of 0: a line
        "M0 0h10v10h-10z m2 2 v2 h2 v-2 z": 96,  # relative after z: from the subpath's start
        "M0 0L10 0T0 10z": 50,  # T after a line: its control point is the current point
    }
    for d, area in cases.items():
        outline = _read(tmp_path, f'<path d="{d}"/>')
        assert outline.area == pytest.approx(area, rel=1e-4), d


def test_transform_lists(tmp_path):
    shape = 'd="M0 0H10V5H0Z"'
    cases = {
        "rotate(90 5 5)": (5, -10, 10, 0),
        "translate(5)": (5, -5, 15, 0),
        "scale(2)": (0, -10, 20, 0),
        "translate(10,0),scale(2)": (10, -10, 30, 0),
        "scale(2) translate(10,0)": (20, -10, 40, 0),
        "matrix(1,0,0,1,-3-4)": (-3, -1, 7, 4),
    }
    for transform, box in cases.items():
        X = _read(tmp_path, f'<g transform="translate(0)"><path transform="{transform}" {shape}/></g>').outer
        assert [X[:, 0].min(), X[:, 1].min(), X[:, 0].max(), X[:, 1].max()] == pytest.approx(box, abs=1e-9), transform


def test_a_flat_path_before_the_shape_is_passed_over(tmp_path):
    # A closed subpath of no area (a stroked line) was the outline and failed; basic shapes of no
    # area were already passed over.
    outline = _read(tmp_path, '<path d="M0 0L10 0Z"/><polygon points="0,0 5,0"/><path d="M0 0h10v10h-10z"/>')
    assert outline.area == pytest.approx(100)
    with pytest.raises(MeshError, match="passed over path, which encloses no area"):
        _read(tmp_path, '<path d="M0 0L10 0Z"/>')
    with pytest.raises(MeshError, match="encloses no area"):  # named, it is still refused
        _read(tmp_path, '<path id="line" d="M0 0L10 0L20 0Z"/><path d="M0 0h10v10h-10z"/>', path_id="line")


def test_path_id_of_a_group_says_so(tmp_path):
    # It said the group was "not drawn (inside <defs>, ...)".
    with pytest.raises(MeshError, match=r"'grp' is a <g>, not a <path>"):
        _read(tmp_path, '<g id="grp"><path id="p" d="M0 0h10v10h-10z"/></g>', path_id="grp")
    with pytest.raises(MeshError, match="is not drawn"):
        _read(tmp_path, '<g style="display:none"><path id="h" d="M0 0h10v10h-10z"/></g><path d="M0 0h1v1h-1z"/>',
              path_id="h")


@pytest.mark.parametrize("style", ["display: none !important", "DISPLAY:NONE", "opacity:1;display:none;"])
def test_hidden_layer_styles(tmp_path, style):
    outline = _read(tmp_path, f'<g style="{style}"><path d="M0 0h500v500h-500z"/></g><path d="M0 0h10v10h-10z"/>')
    assert outline.area == pytest.approx(100)


INKSCAPE = """<?xml version="1.0" encoding="UTF-8" standalone="no"?>
<!-- Created with Inkscape (http://www.inkscape.org/) -->
<svg width="210mm" height="297mm" viewBox="0 0 210 297" version="1.1" id="svg5"
   xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"
   xmlns:sodipodi="http://sodipodi.sourceforge.net/DTD/sodipodi-0.dtd"
   xmlns="http://www.w3.org/2000/svg" xmlns:svg="http://www.w3.org/2000/svg">
  <sodipodi:namedview id="namedview7" pagecolor="#ffffff" inkscape:document-units="mm"/>
  <defs id="defs2"><rect x="0" y="0" width="999" height="999" id="rect-in-defs"/></defs>
  <g inkscape:label="Hidden" inkscape:groupmode="layer" id="layer0" style="display:none">
    <path style="fill:#ff0000" d="M 0,0 H 500 V 500 H 0 Z" id="hiddenpath"/>
  </g>
  <g inkscape:label="Layer 1" inkscape:groupmode="layer" id="layer1" transform="translate(-10.5,-20.25)">
    <path style="fill:#000000;stroke:none" d="m 20.5,30.25 h 40 v 30 h -40 z m 10,10 v 10 h 20 v -10 z" id="path111"/>
  </g>
</svg>"""

ILLUSTRATOR = """<?xml version="1.0" encoding="utf-8"?>
<!-- Generator: Adobe Illustrator 27.0.0, SVG Export Plug-In . SVG Version: 6.00 Build 0)  -->
<!DOCTYPE svg PUBLIC "-//W3C//DTD SVG 1.1//EN" "http://www.w3.org/Graphics/SVG/1.1/DTD/svg11.dtd" [
	<!ENTITY ns_ai "http://ns.adobe.com/AdobeIllustrator/10.0/">
	<!ENTITY ns_svg "http://www.w3.org/2000/svg">
	<!ENTITY ns_xlink "http://www.w3.org/1999/xlink">
]>
<svg version="1.1" xmlns:i="&ns_ai;" xmlns="&ns_svg;" xmlns:xlink="&ns_xlink;" x="0px" y="0px"
	 viewBox="0 0 200 100" style="enable-background:new 0 0 200 100;" xml:space="preserve">
<style type="text/css"><![CDATA[
	.st0{fill:#FFFFFF;}
	.st1{clip-path:url(#SVGID_2_);}
]]></style>
<rect class="st0" width="200" height="100"/>
<g>
	<defs><rect id="SVGID_1_" x="10" y="10" width="180" height="80"/></defs>
	<clipPath id="SVGID_2_"><use xlink:href="#SVGID_1_"  style="overflow:visible;"/></clipPath>
	<g class="st1"><polygon points="20,20 60,20 60,80 20,80 	"/></g>
</g>
</svg>"""

FIGMA = """<svg width="100" height="100" viewBox="0 0 100 100" fill="none" xmlns="http://www.w3.org/2000/svg">
<g clip-path="url(#clip0_1_2)">
<rect width="100" height="100" fill="white"/>
<path fill-rule="evenodd" clip-rule="evenodd" d="M10 10H90V90H10V10ZM30 30V70H70V30H30Z" fill="#D9D9D9"/>
</g>
<defs><clipPath id="clip0_1_2"><rect width="100" height="100" fill="white"/></clipPath></defs>
</svg>"""


@pytest.mark.parametrize("text, area, holes, box", [
    (INKSCAPE, 1000, 1, (10, -40, 50, -10)),
    ("\ufeff" + ILLUSTRATOR, 2400, 0, (20, -80, 60, -20)),
    (FIGMA, 4800, 1, (10, -90, 90, -10)),
])
def test_exporters_files(tmp_path, text, area, holes, box):
    svg = tmp_path / "exported.svg"
    svg.write_bytes(text.encode("utf-8"))
    outline = read_outline(svg)
    X = outline.outer
    assert outline.area == pytest.approx(area) and len(outline.holes) == holes
    assert [X[:, 0].min(), X[:, 1].min(), X[:, 0].max(), X[:, 1].max()] == pytest.approx(box)
    x, y = X[:, 0], X[:, 1]
    assert np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # counter-clockwise


@pytest.mark.parametrize("d, fill_rule, left_out", [
    ("M10 10 H40 V40 H10 Z", "nonzero", 0),
    ("M10 10 H40 V40 H10 Z M60 60 H90 V90 H60 Z M60 10 H70 V20 H60 Z", "nonzero", 2),  # two apart
    ("M10 10 H90 V90 H10 Z M30 30 V70 H70 V30 Z M40 40 H60 V60 H40 Z M45 45 V55 H55 V45 Z", "nonzero", 1),  # island
    ("M10 10 H90 V90 H10 Z M30 30 H70 V70 H30 Z", "nonzero", 0),  # winds the same way: filled, one piece
    ("M10 10 H90 V90 H10 Z M30 30 H70 V70 H30 Z M40 40 H60 V60 H40 Z", "evenodd", 1),  # island in a hole
    ("M10 10 H40 V40 H10 Z M60 60 H90 V90 H60 Z", "evenodd", 1),  # two apart
    ("M10 10 H40 V40 H10 Z M60 60 L90 60 Z", "evenodd", 0),  # a flat subpath paints no area
    ("M10 10 H40 V40 H10 Z M60 60 L90 60 Z", "nonzero", 0),
])
def test_an_outline_counts_the_other_parts_it_leaves_out(tmp_path, d, fill_rule, left_out):
    outline = _read(tmp_path, f'<path fill-rule="{fill_rule}" d="{d}"/>')
    assert outline.left_out == left_out


def _svg(tmp_path, name, body):
    path = tmp_path / name
    path.write_text(f'<svg xmlns="http://www.w3.org/2000/svg">{body}</svg>')
    return path


def test_pair_says_what_it_left_out_of_which_drawing(tmp_path):
    """The pair's line names the parts left out and the shapes passed over, of the drawing they
    came from; none, no word."""
    from PIL import Image

    from gpumorph.shapes import compatible_pair

    two = _svg(tmp_path, "two.svg", '<path d="M10 10 H40 V40 H10 Z M60 60 H90 V90 H60 Z"/>')
    three = _svg(tmp_path, "three.svg", '<path d="M10 10 H40 V40 H10 Z"/><path d="M60 60 H90 V90 H60 Z"/>'
                                        '<path d="M60 10 H90 V40 H60 Z"/>')
    one = _svg(tmp_path, "one.svg", '<circle cx="50" cy="50" r="30"/>')
    blobs = np.full((60, 80), 255, np.uint8)
    blobs[10:50, 5:40] = 0
    blobs[20:30, 50:60] = blobs[40:45, 65:75] = 0  # two specks beside the shape
    Image.fromarray(blobs).save(tmp_path / "blobs.png")
    line = compatible_pair(two, one, triangles=300).notes[-1]
    assert line.endswith("; left out 1 other part of the source drawing (a pair morphs one connected shape)")
    pair = compatible_pair(one, tmp_path / "blobs.png", triangles=300)
    assert pair.notes[-1].endswith("; left out 2 other parts of the target drawing (a pair morphs one "
                                   "connected shape)")
    assert pair.provenance["pieces_left_out"] == [0, 2]
    pair = compatible_pair(one, three, triangles=300)
    assert pair.notes[-1].endswith("; passed over 2 other shapes of the target drawing (--path reads a shape by "
                                   "its id)")
    assert pair.provenance["shapes_passed_over"] == [0, 2]
    assert "left out" not in compatible_pair(one, one, triangles=300).notes[-1]


@pytest.mark.parametrize("body, passed_over", [
    ('<path d="M10 10 H40 V40 H10 Z"/>', 0),
    ('<path id="a" d="M10 10 H40 V40 H10 Z"/><path d="M60 60 H90 V90 H60 Z" fill="blue"/>'
     '<circle cx="20" cy="80" r="5" fill="none" stroke="black"/>', 2),
    ('<rect width="100" height="100" fill="white"/><path d="M10 10 H40 V40 H10 Z"/>', 0),  # a background
    ('<rect width="100%" height="100%" fill="white"/><path d="M10 10 H40 V40 H10 Z"/>', 0),
    ('<path d="M10 10 H40 V40 H10 Z"/><rect x="50" y="50" width="9" height="9" fill="none"/>'
     '<rect id="a" x="70" y="70" width="9" height="9" fill="none" stroke="red"/>', 1),  # paints nothing; a frame
    ('<defs><path id="d" d="M0 0 H5 V5 Z"/><text id="t">label</text></defs><path id="a" d="M10 10 H40 V40 H10 Z"/>'
     '<use href="#d" x="50"/><use href="#d" x="70" style="visibility: hidden"/><text x="5" y="95">label</text>'
     '<use href="#t"/><use href="#missing"/><use/>', 1),  # a clone of a shape; not of text, nothing, or hidden
    ('<path d="M10 10 H40 V40 H10 Z"/><path d="M60 60 H90 V90 H60 Z" style="visibility: hidden"/>'
     '<g style="display: none"><path d="M60 10 H90 V40 H60 Z"/></g><defs><path d="M0 0 H5 V5 Z"/></defs>', 0),
])
def test_an_svg_outline_counts_the_other_shapes_it_passed_over(tmp_path, body, passed_over):
    svg = tmp_path / "drawing.svg"
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">{body}</svg>')
    assert read_outline(svg).passed_over == passed_over
    if passed_over:  # an id chooses: nothing passed over
        assert read_outline(svg, path_id="a").passed_over == 0


@pytest.mark.parametrize("body, box", [
    ('<svg x="50" y="0" width="100" height="100" viewBox="0 0 10 10"><rect x="1" y="1" width="2" height="2"/></svg>',
     [60, 80, 10, 30]),  # viewBox scaled by 10 into the viewport
    ('<svg width="100" height="50" viewBox="0 0 10 10"><rect width="10" height="10"/></svg>',
     [25, 75, 0, 50]),  # xMidYMid meet: scale 5, centred across
    ('<svg width="100" height="50" viewBox="0 0 10 10" preserveAspectRatio="none"><rect width="10" height="10"/></svg>',
     [0, 100, 0, 50]),
    ('<svg width="100" height="50" viewBox="0 0 10 10" preserveAspectRatio="xMinYMin slice">'
     '<rect width="10" height="10"/></svg>', [0, 100, 0, 100]),
    ('<svg width="100" height="50" viewBox="0 0 10 10" preserveAspectRatio="xMaxYMax">'
     '<rect width="10" height="10"/></svg>', [50, 100, 0, 50]),
    ('<svg x="50%" width="50%" height="100%" viewBox="0 0 10 10"><rect width="10" height="10"/></svg>',
     [100, 200, 0, 100]),  # percentages of the root's 200 x 100
    ('<svg x="5" y="5"><rect width="10" height="10"/></svg>', [5, 15, 5, 15]),  # no viewBox: placed only
    ('<svg width="-50%" height="100" viewBox="0 0 10 10" preserveAspectRatio="none"><rect width="10" height="10"/>'
     '</svg>', [0, 200, 0, 100]),  # a negative width is invalid: the default 100 %, not a mirror
    ('<svg width="100" height="50" viewBox="0 0 10 10" preserveAspectRatio="xMinYMin foo">'
     '<rect width="10" height="10"/></svg>', [25, 75, 0, 50]),  # not of the grammar: xMidYMid meet
    ('<svg width="0" height="10"><rect width="50" height="50"/></svg><rect x="1" y="2" width="3" height="4"/>',
     [1, 4, 2, 6]),  # a viewport of width 0 draws nothing
    ('<svg viewBox="0 0 0 10"><rect width="50" height="50"/></svg><rect x="1" y="2" width="3" height="4"/>',
     [1, 4, 2, 6]),  # nor one whose viewBox has a width of 0
    ('<g transform="translate(10 0)"><svg width="20" height="20" viewBox="0 0 2 2"><svg x="1" width="1" height="1" '
     'viewBox="0 0 4 4"><rect width="4" height="4"/></svg></svg></g>', [20, 30, 0, 10]),  # nested twice
])
def test_a_nested_svg_places_its_shapes_in_its_viewport(tmp_path, body, box):
    svg = tmp_path / "nested.svg"
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 200 100">{body}</svg>')
    X = read_outline(svg).outer
    got = [X[:, 0].min(), X[:, 0].max(), -X[:, 1].max(), -X[:, 1].min()]  # x0 x1 y0 y1, y down as in SVG
    np.testing.assert_allclose(got, box, atol=1e-9)


@pytest.mark.parametrize("body, box", [
    ('<rect width="10" height="20" style="transform: translate(5px, 7px)"/>', [5, 15, 7, 27]),
    ('<rect width="10" height="20" style="transform: rotate(90deg)"/>', [-20, 0, 0, 10]),
    ('<rect width="10" height="20" style="transform: rotate(0.25turn)"/>', [-20, 0, 0, 10]),
    ('<rect width="10" height="20" style="transform: rotate(1.5707963267948966rad)"/>', [-20, 0, 0, 10]),
    ('<rect width="10" height="20" style="transform: skew(45deg)"/>', [0, 30, 0, 20]),
    ('<style>.tall { transform: scaleY(2) translateX(3px) }</style><rect class="tall" width="10" height="20"/>',
     [3, 13, 0, 40]),
    # the style's transform is the element's, not the attribute's as well
    ('<rect width="10" height="20" transform="translate(100 0)" style="transform: translateY(5px)"/>', [0, 10, 5, 25]),
    ('<rect width="10" height="20" transform="translate(100 0)" style="transform: none"/>', [0, 10, 0, 20]),
    ('<rect width="10" height="20" transform="translate(100 0) rotate(90 5 5)"/>', [90, 110, 0, 10]),
    ('<rect width="10" height="20" style="transform: rotate(100grad)"/>', [-20, 0, 0, 10]),
    ('<rect width="10" height="10" style="transform: skew(30deg, 10deg)"/>',
     [0, 10 + 10 * np.tan(np.pi / 6), 0, 10 + 10 * np.tan(np.pi / 18)]),  # x += tan 30° y, y += tan 10° x
    ('<rect width="10" height="20" style="transform: translate(1in, 0.5in)"/>', [96, 106, 48, 68]),
    ('<rect width="10" height="20" style="transform: scale(50%)"/>', [0, 5, 0, 10]),
    # a sheet's over the attribute, the style's over the sheet's, an !important sheet's over the style's
    ('<style>#r { transform: translate(5px, 0) }</style><rect id="r" width="10" height="20" '
     'transform="translate(100 0)"/>', [5, 15, 0, 20]),
    ('<style>#r { transform: translate(5px, 0) }</style><rect id="r" width="10" height="20" '
     'style="transform: translate(50px, 0)"/>', [50, 60, 0, 20]),
    ('<style>#r { transform: translate(5px, 0) !important }</style><rect id="r" width="10" height="20" '
     'style="transform: translate(50px, 0)"/>', [5, 15, 0, 20]),
    # values CSS does not read, or cannot resolve without a box, are dropped: the attribute stays
    ('<rect width="10" height="20" transform="translate(100 0)" style="transform: rotate(90)"/>', [100, 110, 0, 20]),
    ('<rect width="10" height="20" transform="translate(100 0)" style="transform: foo"/>', [100, 110, 0, 20]),
    ('<rect width="10" height="20" transform="translate(100 0)" style="transform: translate(50%)"/>',
     [100, 110, 0, 20]),
    ('<rect width="10" height="20" transform="translate(100 0)" style="transform: rotateZ(90deg)"/>',
     [100, 110, 0, 20]),
    ('<rect width="10" height="20" transform="translate(100 0)" style="transform: rotate(45 deg)"/>',
     [100, 110, 0, 20]),
    # the attribute reads SVG's numbers as before: no units
    ('<rect width="10" height="20" transform="rotate(90)"/>', [-20, 0, 0, 10]),
    ('<rect width="10" height="20" transform="translate(1e1,2E0)"/>', [10, 20, 2, 22]),
])
def test_a_css_transform_moves_the_shape_as_a_browser_does(tmp_path, body, box):
    svg = tmp_path / "css.svg"
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 200 100">{body}</svg>')
    X = read_outline(svg).outer
    np.testing.assert_allclose([X[:, 0].min(), X[:, 0].max(), -X[:, 1].max(), -X[:, 1].min()], box, atol=1e-9)


@pytest.mark.parametrize("body, box, passed_over", [
    ('<defs><path id="p" d="M0 0 H10 V10 H0 Z"/></defs><use href="#p" x="5" y="7"/>', [5, 15, 7, 17], 0),
    ('<defs><symbol id="s" viewBox="0 0 10 10"><rect width="10" height="10"/></symbol></defs>'
     '<use xlink:href="#s" x="20" width="50" height="50"/>', [20, 70, 0, 50], 0),  # a symbol fitted into the use
    ('<defs><symbol id="s" viewBox="0 0 10 10"><rect width="10" height="10"/></symbol></defs>'
     '<use href="#s" x="20" width="50" height="20"/>', [35, 55, 0, 20], 0),  # xMidYMid meet
    ('<defs><path id="p" d="M0 0 H10 V10 H0 Z"/></defs><g transform="translate(100 0)"><use href="#p" x="5"/></g>'
     '<use href="#p" x="50" y="50"/>', [105, 115, 0, 10], 1),  # the second clone is another shape
    ('<g id="g"><use href="#g"/><rect width="3" height="3"/></g>', [0, 3, 0, 3], 0),  # a clone of itself: once
    ('<defs><path id="p" d="M0 0 H10 V10 H0 Z"/></defs><use href="#p" style="display: none"/>'
     '<rect x="1" y="2" width="3" height="4"/>', [1, 4, 2, 6], 0),
    ('<path id="p" d="M0 0 H10 V10 H0 Z"/><use href="#p"/>', [0, 10, 0, 10], 1),  # a clone in the same place
    # uses that would clone each other are not drawn (SVG 2), whichever comes first
    ('<g id="b"><use href="#a" y="50"/></g><g id="a"><rect width="3" height="3"/><use href="#b" x="50"/></g>',
     [0, 3, 0, 3], 0),
    ('<defs><symbol id="s" viewBox="0 0 10 10" style="display: none"><rect width="10" height="10"/></symbol>'
     '</defs><use href="#s" width="50" height="50"/>', [0, 50, 0, 50], 0),  # a symbol's display: none is moot
    ('<defs><svg id="s" viewBox="0 0 10 10" width="10" height="10"><rect width="10" height="10"/></svg></defs>'
     '<use href="#s" width="50" height="50"/>', [0, 50, 0, 50], 0),  # the use's size is the svg's
    ('<defs><path id="p" d="M0 0 H10 V10 H0 Z"/><path id="p" d="M0 0 H40 V40 H0 Z"/></defs><use href="#p"/>',
     [0, 10, 0, 10], 0),  # the first element of an id, as getElementById finds it
])
def test_a_use_draws_what_it_clones_where_it_stands(tmp_path, body, box, passed_over):
    svg = tmp_path / "use.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink" '
                   f'viewBox="0 0 200 100">{body}</svg>')
    outline = read_outline(svg)
    X = outline.outer
    np.testing.assert_allclose([X[:, 0].min(), X[:, 0].max(), -X[:, 1].max(), -X[:, 1].min()], box, atol=1e-9)
    assert outline.passed_over == passed_over


def test_a_shape_in_defs_is_read_by_its_id_where_a_use_draws_it(tmp_path):
    svg = tmp_path / "use.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><defs><path id="p" d="M0 0 H10 V10 H0 Z"/>'
                   '<path id="q" d="M0 0 H3 V3 Z"/></defs><use href="#p" x="5"/></svg>')
    X = read_outline(svg, path_id="p").outer
    assert X[:, 0].min() == pytest.approx(5)
    with pytest.raises(MeshError, match="the element with id 'q' is not drawn"):
        read_outline(svg, path_id="q")
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg"><use href="other.svg#p"/></svg>')
    with pytest.raises(MeshError, match="<use> references to another file: unlink the clones"):
        read_outline(svg)


def test_uses_past_the_limits_are_said_and_do_not_run_away(tmp_path):
    """A chain of uses deeper than MAX_USE_DEPTH is not drawn, and the refusal says so; uses of
    uses of ... (4 ** 12 clones in 2 kB) stop at MAX_CLONES, in seconds."""
    from gpumorph.shapes.svg_transform import MAX_USE_DEPTH

    svg = tmp_path / "deep.svg"
    chain = "".join(f'<g id="u{k}"><use href="#u{k + 1}"/></g>' for k in range(MAX_USE_DEPTH + 2))
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg"><defs>{chain}'
                   f'<rect id="u{MAX_USE_DEPTH + 2}" width="5" height="5"/></defs><use href="#u0"/></svg>')
    with pytest.raises(MeshError, match=rf"passed over 1 <use> clone\(s\) nested over {MAX_USE_DEPTH} deep"):
        read_outline(svg)
    levels = "".join(f'<g id="l{k}">' + "".join(f'<use href="#l{k + 1}" x="{i}"/>' for i in range(4)) + "</g>"
                     for k in range(12))
    svg.write_text(f'<svg xmlns="http://www.w3.org/2000/svg"><defs>{levels}<rect id="l12" width="5" height="5"/>'
                   '</defs><rect width="9" height="9"/><use href="#l0"/></svg>')
    start = time.perf_counter()
    outline = read_outline(svg)
    assert time.perf_counter() - start < 60 and outline.area == pytest.approx(81)
    assert 0 < outline.passed_over <= 100_000
