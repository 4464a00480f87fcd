"""Frames read back through pixel buffers mapped for good ("persistent") and lent to the PNG
encoder threads, and exports that keep their context current: the same frames, bytes and
files as the default route, and a lent buffer reused only once given back."""
import os

import moderngl
import numpy as np
import pytest

from gpumorph import Morph, gallery
from gpumorph.export import PngSequence, animation, plan_frames, png, render_animation
from gpumorph.render import Renderer, readback


@pytest.fixture
def ctx(egl_ctx):
    return egl_ctx


def square(n=5):
    xs = np.linspace(-1.0, 1.0, n)
    V = np.array([(x, y) for y in xs for x in xs])
    F = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            F += [(a, a + 1, a + n + 1), (a, a + n + 1, a + n)]
    return V, np.array(F)


def test_a_lent_frame_is_the_pixel_buffer_until_given_back(ctx, monkeypatch):
    """collect(lend=True) on the persistent route: the pixels are those collect() copies, in
    the buffer itself; a buffer not given back is not read into again, one given back is."""
    monkeypatch.setattr(readback, "HOST_COPY", "persistent")
    V, F = square()
    with Renderer(ctx, F, np.linspace(0, 4, len(F)), size=(40, 30), view=(-1.5, 1.5, -1.125, 1.125)) as r:
        assert r.lends_frames
        expected = r.render(V, 0.5)
        r.submit(V, 0.5)
        first, release_first = r.collect(lend=True)
        assert not first.flags.owndata
        np.testing.assert_array_equal(first, expected)
        r.submit(0.5 * V, 0.5)  # another buffer: the first is still lent
        second, release_second = r.collect(lend=True)
        np.testing.assert_array_equal(first, expected)
        assert not np.array_equal(second, expected)
        release_first()
        r.submit(0.25 * V, 0.5)  # into the first buffer again
        third, _ = r.collect(lend=True)
        assert third.ctypes.data == first.ctypes.data
        np.testing.assert_array_equal(first, third)
        assert not np.array_equal(first, expected)


def test_buffers_made_before_the_persistent_route_gave_out_still_read_right(ctx, monkeypatch):
    """A persistent buffer that cannot be made (the third, here) leaves moderngl's buffers for
    the frames after it; those made before keep their fences and mapping, in flight and reused."""
    monkeypatch.setattr(readback, "HOST_COPY", "persistent")
    made = []
    real = readback.PersistentBuffers.make

    def make(self, ctx, nbytes):
        if len(made) == 2:
            raise moderngl.Error("out of pinned memory")
        made.append(nbytes)
        return real(self, ctx, nbytes)

    monkeypatch.setattr(readback.PersistentBuffers, "make", make)
    V, F = square()
    angles, options = np.linspace(0, 4, len(F)), {"size": (40, 30), "view": (-1.5, 1.5, -1.125, 1.125)}
    scales = [1.0, 0.5, 0.25, 0.75, 0.6]
    frames = []
    with Renderer(ctx, F, angles, **options) as r:
        first, _ = (r.submit(V, 0.5), r.collect(lend=True))[1]  # lent, never given back
        for scale in scales:
            r.submit(scale * V, 0.5)
            r.submit(0.9 * scale * V, 0.5)  # two in flight: more buffers than the two made
            lent, release = r.collect(lend=True)
            frames.append(lent.copy())
            release()
            frames.append(r.collect())
        assert len(made) == 2 and r.lends_frames and r._readback._persistent.holds_any
    monkeypatch.setattr(readback, "HOST_COPY", "moderngl")
    with Renderer(ctx, F, angles, **options) as plain:
        expected = [plain.render(s * V, 0.5) for scale in scales for s in (scale, 0.9 * scale)]
    for ours, theirs in zip(frames, expected, strict=True):
        np.testing.assert_array_equal(ours, theirs)


def test_frames_left_in_flight_have_their_fences_deleted(ctx, monkeypatch):
    monkeypatch.setattr(readback, "HOST_COPY", "persistent")
    V, F = square()
    r = Renderer(ctx, F, np.zeros(len(F)), size=(16, 12), view=(-1.5, 1.5, -1.125, 1.125))
    r.submit(V, 0.0)
    r.submit(V, 0.0)
    persistent = r._readback._persistent
    assert len(persistent.fences) == 2
    r.release()
    assert not persistent.fences


def test_a_buffer_given_back_after_the_renderer_let_go_of_its_buffers_is_not_reused(ctx, monkeypatch):
    monkeypatch.setattr(readback, "HOST_COPY", "persistent")
    V, F = square()
    with Renderer(ctx, F, np.zeros(len(F)), size=(16, 12), view=(-1.5, 1.5, -1.125, 1.125)) as r:
        r.submit(V, 0.0)
        _, release = r.collect(lend=True)
        r._readback.clear()  # as release() does, after which its buffers are gone
        release()
        assert not r._readback._free


def test_the_default_route_lends_nothing(ctx, monkeypatch):
    monkeypatch.setattr(readback, "HOST_COPY", "moderngl")
    V, F = square()
    with Renderer(ctx, F, np.zeros(len(F)), size=(16, 12), view=(-1.5, 1.5, -1.125, 1.125)) as r:
        assert not r.lends_frames
        r.submit(V, 0.0)
        image, release = r.collect(lend=True)
        assert image.flags.owndata
        release()


@pytest.mark.parametrize("background", [(1.0, 1.0, 1.0), None], ids=["rgb", "rgba"])
def test_exports_write_the_same_files_on_every_route_egl(tmp_path, ctx, monkeypatch, background, device):
    """PNG frames (straight alpha where transparent) and an MP4: byte-identical whether the
    frames are copied by moderngl or lent from persistent buffers, with the context made
    current in each call or held through the loop (on CUDA: vertices filled into GL by Warp)."""
    morph = Morph(gallery.example("spiral", 150), device=device)
    written = {}
    lent, held = [], []
    collect, current = Renderer.collect, Renderer.current

    def counted_collect(self, lend=False):
        frame = collect(self, lend)
        if lend and self.lends_frames:
            lent.append(1)
        return frame

    def counted_current(self):
        held.append(1)
        return current(self)

    monkeypatch.setattr(Renderer, "collect", counted_collect)
    monkeypatch.setattr(Renderer, "current", counted_current)
    for route, hold in [("moderngl", False), ("persistent", False), ("persistent", True), ("ctypes", True)]:
        monkeypatch.setattr(readback, "HOST_COPY", route)
        monkeypatch.setattr(animation, "HOLD_CONTEXT", hold)
        lent.clear(), held.clear()
        folder = tmp_path / f"{route}_{hold}"
        render_animation(morph, folder / "f_####.png", count=5, size=(48, 36), background=background, ctx=ctx,
                         progress=False)
        outputs = {name: (folder / name).read_bytes() for name in sorted(os.listdir(folder))}
        if background is not None:
            render_animation(morph, folder / "m.mp4", count=5, size=(48, 36), ctx=ctx, progress=False)
            outputs["m.mp4"] = (folder / "m.mp4").read_bytes()
        written[route, hold] = outputs
        assert len(lent) == (5 if route == "persistent" else 0)  # the PNG frames were lent
        assert len(held) == (1 + (background is not None) if hold else 0)
    reference = written["moderngl", False]
    assert len(reference) == 5 + (background is not None)
    for key, outputs in written.items():
        assert outputs == reference, key


def test_a_lent_frame_is_given_back_once_even_when_its_write_fails(tmp_path):
    """The encoder thread gives the buffer back after reading it, or when the write fails
    before or after reading it; never twice."""
    given = []
    records = []
    writer = PngSequence(2, records.append)
    good, unwritable, unreadable = plan_frames(str(tmp_path / "f_####.png"), 3, overwrite=True)
    unwritable = {**unwritable, "path": str(tmp_path / "missing" / "f_0001.png")}  # fails after the read
    image = np.zeros((4, 6, 3), dtype=np.uint8)
    writer.write(good, image, 0.0, None, lambda: given.append("good"))
    writer.write(unwritable, image, 0.0, None, lambda: given.append("unwritable"))
    writer.write(unreadable, image.astype(np.float32), 0.0, None, lambda: given.append("unreadable"))  # before
    writer.close()
    assert sorted(given) == ["good", "unreadable", "unwritable"]
    assert [r["status"] for r in records] == ["rendered", "failed", "failed"]


def test_a_premultiplied_lent_frame_is_written_with_straight_alpha(tmp_path):
    image = np.zeros((2, 2, 4), dtype=np.uint8)
    image[0, 0] = (64, 32, 0, 128)  # premultiplied: (128, 64, 0) at half coverage
    records = []
    writer = PngSequence(1, records.append)
    (item,) = plan_frames(str(tmp_path / "a_####.png"), 1, overwrite=True)
    writer.write(item, image, 0.0, None, lambda: None, premultiplied=True)
    writer.close()
    import imageio.v3 as iio

    np.testing.assert_array_equal(iio.imread(item["path"])[0, 0], (128, 64, 0, 128))
    assert png.encode_png(readback.unpremultiply(image)) == (tmp_path / "a_0000.png").read_bytes()


@pytest.mark.parametrize("background", [(1.0, 1.0, 1.0), None], ids=["rgb", "rgba"])
def test_a_contact_sheet_of_lent_frames_is_the_sheet_of_copied_ones(tmp_path, ctx, monkeypatch, background):
    from gpumorph.export.contact_sheet import ContactSheet

    morph = Morph(gallery.example("spiral", 150), device="cpu")
    sheets = []
    for route in ("moderngl", "persistent"):
        monkeypatch.setattr(readback, "HOST_COPY", route)
        sheet = ContactSheet(tmp_path / f"sheet_{route}.png", tile_width=24)
        with Renderer(ctx, morph.triangles, morph.angles, size=(8, 6)) as renderer:
            assert sheet.watch(renderer).lends_frames == (route == "persistent")  # the tap lends as its renderer
        render_animation(morph, tmp_path / route / "f_####.png", count=6, size=(48, 36), background=background,
                         ctx=ctx, progress=False, contact_sheet=sheet)
        assert sheet.write() and sheet.rendered == 6
        sheets.append((tmp_path / f"sheet_{route}.png").read_bytes())
        assert sorted(os.listdir(tmp_path / route)) == [f"f_{k:04d}.png" for k in range(6)]
    assert sheets[0] == sheets[1]
