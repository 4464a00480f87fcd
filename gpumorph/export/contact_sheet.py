"""Contact sheets: a grid of up to 4 x 4 frames of one render, chosen evenly from the frames it
was asked for, each downscaled and labelled with its frame number and t, written as one PNG
after the render. Rendered frames are taken as the renderer reads them back (RGB, RGBA, or an
MP4's YUV 4:2:0 bytes, turned back into RGB here), so a tile is the frame that was written,
downscaled (for an MP4: before the encoder's loss); PNG frames skipped because they exist are
read from their files."""
from __future__ import annotations

import math
import os
from collections import deque

import numpy as np

from gpumorph.export.files import replaced_atomically
from gpumorph.plots.canvas import TEXT, font
from gpumorph.render.readback import unpremultiply

__all__ = ["MAX_TILES", "TILE_WIDTH", "ContactSheet", "downscale", "yuv420_to_rgb"]

MAX_TILES = 16
COLUMNS = 4
TILE_WIDTH = 320
GAP = 8
LABEL = 22
SHEET_BACKGROUND = (235, 235, 238)


def yuv420_to_rgb(data: np.ndarray, size) -> np.ndarray:
    """(H, W, 3) uint8 of planar YUV 4:2:0 bytes (BT.601, limited range; Y top row first)."""
    width, height = size
    data = np.asarray(data, dtype=np.float32).ravel()
    luma, chroma = width * height, (width // 2) * (height // 2)
    y = (data[:luma].reshape(height, width) - 16.0) / 219.0
    u = (data[luma:luma + chroma].reshape(height // 2, width // 2) - 128.0) / 224.0
    v = (data[luma + chroma:luma + 2 * chroma].reshape(height // 2, width // 2) - 128.0) / 224.0
    u, v = (np.repeat(np.repeat(c, 2, axis=0), 2, axis=1) for c in (u, v))
    rgb = np.stack([y + 1.402 * v, y - 0.344136 * u - 0.714136 * v, y + 1.772 * u], axis=-1)
    return np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)


def downscale(image: np.ndarray, width: int) -> np.ndarray:
    """``image`` (H, W, 3 or 4) as RGB of ``width`` columns (at most W) and the same aspect,
    each pixel the mean of the pixels it covers (Pillow's box filter); RGBA over white."""
    from PIL import Image

    image = np.asarray(image)
    if image.shape[2] == 4:
        alpha = image[..., 3:4].astype(np.float32) / 255.0
        image = (image[..., :3] * alpha + 255.0 * (1 - alpha) + 0.5).astype(np.uint8)
    height, full = image.shape[:2]
    width = max(1, min(int(width), full))
    rows = max(1, round(width * height / full))
    return np.asarray(Image.fromarray(np.ascontiguousarray(image)).resize((width, rows), Image.Resampling.BOX))


class ContactSheet:
    """The contact sheet of one render, written to ``path`` by :meth:`write`.

    render_animation(..., contact_sheet=sheet) calls :meth:`choose` with the frames requested
    (entries of plan_frames, to render or to skip) and :meth:`watch` with its renderer.
    :attr:`chosen`: the frames the sheet shows; :attr:`tiles` {frame: (t, tile image)} those it
    has: frames rendered in this run (a frame that failed before it was read back has none) and,
    from :meth:`write`, frames skipped because their PNG file was there, read from it.
    :attr:`planned`: the frames to render; :attr:`rendered`: those read back; :attr:`read`: the
    tiles read from files."""

    def __init__(self, path, max_tiles: int = MAX_TILES, tile_width: int = TILE_WIDTH):
        self.path = os.fspath(path)
        self.max_tiles = int(max_tiles)
        self.tile_width = int(tile_width)
        self.chosen = []
        self._items = []
        self.requested = self.planned = self.rendered = self.read = 0
        self.tiles = {}
        self.layout = {}  # frame: (x, y) of its tile's top-left corner in the sheet, set by image()

    def choose(self, items) -> None:
        """Pick up to max_tiles of ``items`` (the frames requested), evenly, first and last among them."""
        items = list(items)
        self._items = [item for item in items if item.get("action", "render") == "render"]
        self.requested, self.planned, self.rendered, self.read, self.tiles = len(items), len(self._items), 0, 0, {}
        if not items:
            self.chosen = []
            return
        picks = np.unique(np.round(np.linspace(0, len(items) - 1, min(self.max_tiles, len(items)))).astype(int))
        self.chosen = [items[i] for i in picks]

    def watch(self, renderer):
        """``renderer`` wrapped so that the frames it reads back reach :meth:`add`."""
        tap = _Tap(renderer, self)
        tap.plan(self._items)
        return tap

    def add(self, item, image, size=None) -> None:
        """Count frame ``item`` rendered; keep its ``image`` (YUV 4:2:0 bytes where 1-D, of
        ``size``) if chosen."""
        self.rendered += 1
        if item["frame"] not in {chosen["frame"] for chosen in self.chosen}:
            return
        if image.ndim == 1:
            image = yuv420_to_rgb(image, size)
        self.tiles[item["frame"]] = (float(item["t"]), downscale(image, self.tile_width))

    def read_skipped(self) -> None:
        """Tiles of the chosen frames that were skipped, from their PNG files (those still there)."""
        import imageio.v3 as iio

        for item in self.chosen:
            if item.get("action") == "skip" and item["frame"] not in self.tiles and os.path.isfile(item["path"]):
                self.tiles[item["frame"]] = (float(item["t"]), downscale(iio.imread(item["path"]), self.tile_width))
                self.read += 1

    def image(self) -> np.ndarray | None:
        """The sheet (H, W, 3) uint8 of the tiles got, in frame order, row by row; None without tiles."""
        from PIL import Image, ImageDraw

        if not self.tiles:
            return None
        frames = sorted(self.tiles)
        tile_h = max(tile.shape[0] for _, tile in self.tiles.values())
        tile_w = max(tile.shape[1] for _, tile in self.tiles.values())
        columns = min(COLUMNS, len(frames))
        rows = math.ceil(len(frames) / columns)
        sheet = Image.new("RGB", (GAP + columns * (tile_w + GAP), GAP + rows * (tile_h + LABEL + GAP)),
                          SHEET_BACKGROUND)
        draw = ImageDraw.Draw(sheet)
        self.layout = {}
        for n, frame in enumerate(frames):
            t, tile = self.tiles[frame]
            x = GAP + (n % columns) * (tile_w + GAP)
            y = GAP + (n // columns) * (tile_h + LABEL + GAP)
            sheet.paste(Image.fromarray(tile), (x, y))
            self.layout[frame] = (x, y)
            draw.text((x + 2, y + tile_h + 4), f"frame {frame}   t = {t:.4g}", fill=TEXT, font=font(13))
        return np.asarray(sheet)

    def write(self) -> bool:
        """Write the sheet to :attr:`path` atomically, its folder made where missing; False
        (nothing written) without tiles."""
        import imageio.v3 as iio

        self.read_skipped()
        image = self.image()
        if image is None:
            return False
        os.makedirs(os.path.dirname(os.path.abspath(self.path)), exist_ok=True)  # as a PNG sequence's folder is
        with replaced_atomically(self.path, "png") as temporary:
            iio.imwrite(temporary, image, extension=".png")
        return True


class _Tap:
    """A renderer whose read-back frames also go to a ContactSheet. The frames submitted are the
    sheet's planned frames in order, less any that failed before submission: each submit is
    matched to the next planned frame of its t."""

    def __init__(self, renderer, sheet: ContactSheet):
        self._renderer = renderer
        self._sheet = sheet
        self._planned = deque()
        self._submitted = deque()

    def plan(self, items) -> None:
        self._planned = deque(items)

    def __getattr__(self, name):
        return getattr(self._renderer, name)

    def submit(self, V, t, *args, **kwargs):
        self._renderer.submit(V, t, *args, **kwargs)
        while self._planned and float(self._planned[0]["t"]) != float(t):
            self._planned.popleft()
        self._submitted.append(self._planned.popleft() if self._planned else None)

    def collect(self, lend: bool = False):
        """The renderer's collect (lent pixels and their release too); the sheet keeps a tile,
        made before the pixels go on."""
        item = self._submitted.popleft() if self._submitted else None
        frame = self._renderer.collect(lend=True) if lend else self._renderer.collect()
        if item is not None:
            image = frame[0] if lend else frame
            if lend and image.ndim == 3 and image.shape[2] == 4:
                image = unpremultiply(image)  # lent pixels are premultiplied
            self._sheet.add(item, image, self._renderer.size)
        return frame
