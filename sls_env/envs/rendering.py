"""Fast top-down renderer of a powder bed, for ``render_mode="rgb_array"``.

The envs call :meth:`BedRenderer.render` once per frame, so everything that does
not depend on the temperatures is worked out once, when the renderer is built:

* which particle each pixel shows (a pixel -> particle index map, found with a
  z-buffer for 3D beds, because the bed does not move while it is rendered);
* the colour look-up table (LUT) that turns a temperature into a colour;
* the colour bar strip and its tick marks.

A frame is then three numpy steps: look up one colour per *particle* (N entries,
cheap), gather those colours into the image with the index map (one
``np.take``), and draw the beam outline inside a small box around the beam.

Colour scale
------------
The image is meant to answer "is this powder inside the sintering window?" at a
glance, so the scale is split into three visually unrelated bands rather than
one continuous map:

* below the window (powder that has not yet sintered): muted blue-greys, getting
  lighter as it warms, so a preheated bed reads as calm and cold;
* inside the window: a perceptual sequential map (a segment of matplotlib's
  'inferno', dark purple at the window's lower edge to pale yellow at the upper
  edge), in which brightness grows monotonically with temperature;
* above the window (thermal degradation of PA12): saturated magenta, which
  appears nowhere else in the scale, so an overheated spot cannot be mistaken
  for a merely hot one.

The colour jumps at both window edges on purpose: the edges are where the
behaviour of the material changes.

Image orientation: the bed is seen from above, with x to the right and y up,
so row 0 of the image is the bed's ``y_max`` edge. The colour bar is a strip
along the bottom of the image, below the bed, spanning ``display_range_c`` from
left to right, with white ticks under it at the two window edges. A renderer
built with ``label_height_px`` labels the ticks with their temperatures
("180 °C", "300 °C") in a band of that height under them, drawn once with the
layout; one built with ``caption_height_px`` adds a band of that height below
for a line of text per frame (the envs write the episode's time and the playback
speed there).

Both image dimensions are even, padded with background where the bed's size
would make them odd: H.264 video in 4:2:0 chroma (yuv420p), the only kind that
browsers and most players decode, needs even dimensions, and encoders fall back
to 4:4:4 on odd ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..tasks.reward import SINTERING_WINDOW_C

__all__ = [
    "BACKGROUND_RGB",
    "BEAM_RGB",
    "NAN_RGB",
    "TICK_RGB",
    "BedRenderer",
    "save_png",
]

#: Dark grey behind the particles; darker than every particle colour except the
#: very bottom of the window segment, whose purple hue still sets it apart.
BACKGROUND_RGB: tuple[int, int, int] = (30, 30, 32)
#: Beam outline colour: cyan is absent from every band of the temperature scale.
BEAM_RGB: tuple[int, int, int] = (0, 255, 255)
#: Colour of particles whose temperature is NaN: a loud green that the scale
#: never produces, so a numerical blow-up is visible instead of hidden.
NAN_RGB: tuple[int, int, int] = (0, 255, 0)
#: Colour of the tick marks under the colour bar.
TICK_RGB: tuple[int, int, int] = (235, 235, 235)

# Below-window band: blue-grey from the bottom of the display range up to the
# lower window edge.
_COOL_LOW_RGB = np.array([52, 64, 92], dtype=np.float64)
_COOL_HIGH_RGB = np.array([128, 152, 186], dtype=np.float64)
# Above-window band: saturated magenta, slightly lighter towards the top of the
# display range so "how far over" can still be read.
_HOT_LOW_RGB = np.array([235, 0, 215], dtype=np.float64)
_HOT_HIGH_RGB = np.array([255, 120, 255], dtype=np.float64)
# Part of 'inferno' used for the window: its first 15 % is nearly black (it
# would vanish against the background), and its top is a pale yellow that is
# clearly different from the magenta used above the window.
_WINDOW_CMAP_NAME = "inferno"
_WINDOW_CMAP_START = 0.15
_WINDOW_CMAP_STOP = 1.0
_WINDOW_LUT_SIZE = 256
# Resolution of the full LUT over the display range; 1024 bins over 180 K put
# each bin within 0.09 K of its centre temperature.
_DISPLAY_LUT_SIZE = 1024
# Bound on (particle, pixel) candidate pairs handled at once while rasterising,
# so very large beds do not need gigabytes of scratch memory.
_MAX_CANDIDATES_PER_CHUNK = 2_000_000
# Captions drawn, kept for reuse: an episode's frames repeat them episode after episode.
_MAX_CACHED_CAPTIONS = 4096
# The tick labels are part of the fixed layout, so their antialiased edges are palette
# entries too: this many shades from the background to the tick colour.
_LABEL_SHADES = 16


class BedRenderer:
    """Renders one static powder bed, coloured by particle temperature.

    Build it once per bed (the construction does all geometric work), then call
    :meth:`render` every frame with the particles' temperatures.

    Parameters
    ----------
    positions_m:
        Particle centres, shape (N, 2) or (N, 3), in metres. With three columns
        the bed is seen from above (looking down -z): at each pixel the particle
        whose sphere surface is highest there is shown, i.e. a z-buffer on
        ``z + sqrt(r**2 - d**2)`` (``d``: horizontal distance from the centre to
        the pixel centre). A 2D bed is treated as spheres at z = 0, which gives
        overlapping discs a sensible split instead of "last one drawn wins".
    radii_m:
        Particle radii, shape (N,), in metres.
    bounds_m:
        ``((x_min, x_max), (y_min, y_max))`` of the region to draw, in metres.
    width_px:
        Image width in pixels. The bed's height in pixels follows from the
        aspect ratio of ``bounds_m``; the colour bar strip is added below it.
    window_c:
        ``(lower, upper)`` edges of the sintering window, in degrees Celsius.
    display_range_c:
        ``(lowest, highest)`` temperature the scale distinguishes, in degrees
        Celsius; temperatures outside are drawn with the end colours. Must
        contain the window.
    beam_outline_px:
        Thickness of the beam circle, in pixels.
    caption_height_px:
        Height of a band under the colour bar for the ``caption`` text of
        :meth:`render`; 0 (the default) for none.
    label_height_px:
        Height of a band under the tick marks that names their temperatures
        (the window's edges, in °C); 0 (the default) for none.

    Attributes
    ----------
    bed_height_px, width_px:
        Size of the bed part of the image.
    image_shape:
        ``(height_px, image_width_px, 3)`` of every rendered image, colour bar and
        caption band included, both dimensions even (``image_width_px`` is
        ``width_px`` rounded up to even).
    caption_rows:
        ``slice`` of the image rows of the caption band (empty without one).
    colorbar_label_rows:
        ``slice`` of the image rows of the tick labels' band (empty without one).
    index_map:
        (bed_height_px, width_px) int array: the particle shown at each pixel,
        ``-1`` for background. Read-only.
    window_lut:
        (256, 3) uint8 colours of the window segment; every in-window
        temperature is drawn with one of these.
    colorbar_rows:
        ``slice`` of the image rows occupied by the colour bar itself.
    colorbar_tick_rows:
        ``slice`` of the image rows holding the tick marks.
    colorbar_tick_cols:
        ``(lower_edge_cols, upper_edge_cols)``: the columns of the tick marks at
        the two window edges, each a tuple of column indices.
    """

    def __init__(
        self,
        positions_m: np.ndarray,
        radii_m: np.ndarray,
        bounds_m: Sequence[Sequence[float]],
        width_px: int = 480,
        window_c: tuple[float, float] = SINTERING_WINDOW_C,
        display_range_c: tuple[float, float] = (160.0, 340.0),
        beam_outline_px: float = 2.0,
        caption_height_px: int = 0,
        label_height_px: int = 0,
    ) -> None:
        positions_m = np.asarray(positions_m, dtype=np.float64)
        radii_m = np.asarray(radii_m, dtype=np.float64)
        if positions_m.ndim != 2 or positions_m.shape[1] not in (2, 3):
            raise ValueError(f"positions_m must be (N, 2) or (N, 3), got {positions_m.shape}")
        n_particles = positions_m.shape[0]
        if radii_m.shape != (n_particles,):
            raise ValueError(f"radii_m must have shape ({n_particles},), got {radii_m.shape}")
        if np.any(~np.isfinite(positions_m)) or np.any(~np.isfinite(radii_m)) or np.any(radii_m < 0):
            raise ValueError("positions_m and radii_m must be finite and radii non-negative")
        (x_min_m, x_max_m), (y_min_m, y_max_m) = (tuple(map(float, b)) for b in bounds_m)
        if not (x_max_m > x_min_m and y_max_m > y_min_m):
            raise ValueError(f"bounds_m must be increasing, got {bounds_m}")
        width_px = int(width_px)
        if width_px < 2:
            raise ValueError(f"width_px must be at least 2, got {width_px}")
        caption_height_px = int(caption_height_px)
        if caption_height_px != 0 and caption_height_px < 8:
            raise ValueError(f"caption_height_px must be 0 (no caption) or at least 8, got {caption_height_px}")
        self.caption_height_px = caption_height_px
        label_height_px = int(label_height_px)
        if label_height_px != 0 and label_height_px < 8:
            raise ValueError(f"label_height_px must be 0 (no labels) or at least 8, got {label_height_px}")
        self.label_height_px = label_height_px
        self._captions: dict[str, np.ndarray] = {}
        self._font = None
        window_lo_c, window_hi_c = map(float, window_c)
        display_lo_c, display_hi_c = map(float, display_range_c)
        if not (display_lo_c <= window_lo_c < window_hi_c <= display_hi_c) or display_lo_c == display_hi_c:
            raise ValueError(
                f"need display_range_c[0] <= window_c[0] < window_c[1] <= display_range_c[1], "
                f"got window_c={window_c}, display_range_c={display_range_c}"
            )

        self.n_particles = n_particles
        self.window_c = (window_lo_c, window_hi_c)
        self.display_range_c = (display_lo_c, display_hi_c)
        self.bounds_m = ((x_min_m, x_max_m), (y_min_m, y_max_m))
        self.width_px = width_px
        self.bed_height_px = max(1, int(round(width_px * (y_max_m - y_min_m) / (x_max_m - x_min_m))))
        self.pixel_width_m = (x_max_m - x_min_m) / width_px
        self.pixel_height_m = (y_max_m - y_min_m) / self.bed_height_px
        # Pixel-centre coordinates, reused by every beam outline.
        self._pixel_x_m = x_min_m + (np.arange(width_px) + 0.5) * self.pixel_width_m
        self._pixel_y_m = y_max_m - (np.arange(self.bed_height_px) + 0.5) * self.pixel_height_m
        self._beam_half_width_m = 0.5 * float(beam_outline_px) * 0.5 * (self.pixel_width_m + self.pixel_height_m)
        self._beam_default_radius_m = 3.0 * 0.5 * (self.pixel_width_m + self.pixel_height_m)

        index_map = self._rasterise(positions_m, radii_m)
        index_map.setflags(write=False)
        self.index_map = index_map

        self._build_lut()
        self._build_layout()

    # ------------------------------------------------------------------ geometry

    def _rasterise(self, positions_m: np.ndarray, radii_m: np.ndarray) -> np.ndarray:
        """Pixel -> particle index map, by a z-buffer over disc-shaped footprints.

        Vectorised over (particle, pixel-in-bounding-box) pairs, in chunks of
        particles so the scratch memory stays bounded. Each particle also
        claims its centre pixel, so particles smaller than a pixel still show
        up when the bed is drawn at low resolution.
        """
        height_px, width_px = self.bed_height_px, self.width_px
        (x_min_m, _), (_, y_max_m) = self.bounds_m
        n = positions_m.shape[0]
        x_m, y_m = positions_m[:, 0], positions_m[:, 1]
        z_m = positions_m[:, 2] if positions_m.shape[1] == 3 else np.zeros(n)

        # Centres in "pixel-centre" units: pixel (row, col) has its centre at (row, col).
        col_c = (x_m - x_min_m) / self.pixel_width_m - 0.5
        row_c = (y_max_m - y_m) / self.pixel_height_m - 0.5
        col_r = radii_m / self.pixel_width_m
        row_r = radii_m / self.pixel_height_m
        col0 = np.clip(np.ceil(col_c - col_r), 0, width_px).astype(np.int64)
        col1 = np.clip(np.floor(col_c + col_r) + 1, 0, width_px).astype(np.int64)
        row0 = np.clip(np.ceil(row_c - row_r), 0, height_px).astype(np.int64)
        row1 = np.clip(np.floor(row_c + row_r) + 1, 0, height_px).astype(np.int64)
        box_w = np.maximum(col1 - col0, 0)
        box_h = np.maximum(row1 - row0, 0)
        box_size = box_w * box_h

        best_height_m = np.full(height_px * width_px, -np.inf)
        best_index = np.full(height_px * width_px, -1, dtype=np.int64)

        def z_buffer_update(pix: np.ndarray, part: np.ndarray, surface_m: np.ndarray) -> None:
            # Within the batch: highest surface per pixel (ties: lowest particle
            # index, since lexsort is stable and candidates come in index order).
            order = np.lexsort((-surface_m, pix))
            pix_sorted = pix[order]
            first = np.ones(pix_sorted.size, dtype=bool)
            first[1:] = pix_sorted[1:] != pix_sorted[:-1]
            winner = order[first]
            pix_w, part_w, surf_w = pix[winner], part[winner], surface_m[winner]
            # Against earlier batches: strictly higher wins, so ties keep the earlier particle.
            better = surf_w > best_height_m[pix_w]
            best_height_m[pix_w[better]] = surf_w[better]
            best_index[pix_w[better]] = part_w[better]

        # Chunk boundaries so each chunk has at most _MAX_CANDIDATES_PER_CHUNK pairs
        # (a single huge particle still forms its own chunk).
        cumulative = np.cumsum(box_size)
        start = 0
        while start < n:
            base = cumulative[start - 1] if start > 0 else 0
            stop = int(np.searchsorted(cumulative, base + _MAX_CANDIDATES_PER_CHUNK, side="right"))
            stop = max(stop, start + 1)
            sizes = box_size[start:stop]
            total = int(sizes.sum())
            if total > 0:
                part = np.repeat(np.arange(start, stop), sizes)
                first_of_box = np.cumsum(sizes) - sizes
                local = np.arange(total) - np.repeat(first_of_box, sizes)
                w = box_w[part]
                col = col0[part] + local % w
                row = row0[part] + local // w
                dx_m = self._pixel_x_m[col] - x_m[part]
                dy_m = self._pixel_y_m[row] - y_m[part]
                clearance_m2 = radii_m[part] ** 2 - (dx_m * dx_m + dy_m * dy_m)
                inside = clearance_m2 >= 0.0
                part, row, col = part[inside], row[inside], col[inside]
                surface_m = z_m[part] + np.sqrt(clearance_m2[inside])
                z_buffer_update(row * width_px + col, part, surface_m)
            start = stop

        # Centre pixels, for sub-pixel particles; a particle whose disc misses its
        # own centre pixel's centre competes there with its lowest height (z).
        centre_col = np.floor(col_c + 0.5).astype(np.int64)
        centre_row = np.floor(row_c + 0.5).astype(np.int64)
        in_image = (centre_col >= 0) & (centre_col < width_px) & (centre_row >= 0) & (centre_row < height_px)
        part = np.flatnonzero(in_image)
        if part.size:
            row, col = centre_row[part], centre_col[part]
            dx_m = self._pixel_x_m[col] - x_m[part]
            dy_m = self._pixel_y_m[row] - y_m[part]
            clearance_m2 = np.maximum(radii_m[part] ** 2 - (dx_m * dx_m + dy_m * dy_m), 0.0)
            z_buffer_update(row * width_px + col, part, z_m[part] + np.sqrt(clearance_m2))

        return best_index.reshape(height_px, width_px)

    def pixel_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(row, col) of the bed pixel containing the point (x_m, y_m).

        Useful for overlays and tests; the result may lie outside the image
        when the point lies outside ``bounds_m``.
        """
        (x_min_m, _), (_, y_max_m) = self.bounds_m
        col = int(np.floor((x_m - x_min_m) / self.pixel_width_m))
        row = int(np.floor((y_max_m - y_m) / self.pixel_height_m))
        return row, col

    # ------------------------------------------------------------------ colours

    def _build_lut(self) -> None:
        """Build the temperature -> colour LUT over the display range.

        Each of the ``_DISPLAY_LUT_SIZE`` bins takes the colour of its centre
        temperature, so a window edge is placed to within half a bin (0.09 K
        for the default range).
        """
        import matplotlib  # lazy: only renderers need it, and only once

        cmap = matplotlib.colormaps[_WINDOW_CMAP_NAME]
        window_rgba = cmap(np.linspace(_WINDOW_CMAP_START, _WINDOW_CMAP_STOP, _WINDOW_LUT_SIZE))
        window_lut = np.round(window_rgba[:, :3] * 255.0).astype(np.uint8)
        window_lut.setflags(write=False)
        self.window_lut = window_lut

        display_lo_c, display_hi_c = self.display_range_c
        window_lo_c, window_hi_c = self.window_c
        self._lut_scale_per_c = _DISPLAY_LUT_SIZE / (display_hi_c - display_lo_c)
        bin_centre_c = display_lo_c + (np.arange(_DISPLAY_LUT_SIZE) + 0.5) / self._lut_scale_per_c

        lut = np.empty((_DISPLAY_LUT_SIZE, 3), dtype=np.float64)
        below = bin_centre_c < window_lo_c
        above = bin_centre_c > window_hi_c
        inside = ~below & ~above
        if below.any():
            f = (bin_centre_c[below] - display_lo_c) / max(window_lo_c - display_lo_c, 1e-12)
            lut[below] = _COOL_LOW_RGB + f[:, None] * (_COOL_HIGH_RGB - _COOL_LOW_RGB)
        if above.any():
            f = (bin_centre_c[above] - window_hi_c) / max(display_hi_c - window_hi_c, 1e-12)
            lut[above] = _HOT_LOW_RGB + f[:, None] * (_HOT_HIGH_RGB - _HOT_LOW_RGB)
        f = (bin_centre_c[inside] - window_lo_c) / (window_hi_c - window_lo_c)
        window_index = np.clip((f * _WINDOW_LUT_SIZE).astype(np.int64), 0, _WINDOW_LUT_SIZE - 1)
        lut[inside] = window_lut[window_index]
        self._lut = np.round(lut).astype(np.uint8)

    def temperature_to_rgb(self, temperature_c: np.ndarray) -> np.ndarray:
        """Colours (…, 3) uint8 of temperatures (…) in °C, as :meth:`render` draws them.

        Temperatures outside the display range get the end colours; NaN gets
        :data:`NAN_RGB`.
        """
        temperature_c = np.asarray(temperature_c, dtype=np.float64)
        nan = np.isnan(temperature_c)
        bins = (temperature_c - self.display_range_c[0]) * self._lut_scale_per_c
        if nan.any():
            bins = np.where(nan, 0.0, bins)
        bins = np.clip(bins, 0.0, _DISPLAY_LUT_SIZE - 1)
        rgb = self._lut[bins.astype(np.intp)]
        if nan.any():
            rgb[nan] = NAN_RGB
        return rgb

    # ------------------------------------------------------------------ layout

    def _build_layout(self) -> None:
        """Lay out the colour bar strip and fold the whole image into one gather.

        The image is ``palette[full_index]``: the palette's first N rows are the
        particle colours (rewritten every frame), followed by the background,
        the tick colour and one colour per colour-bar column (all fixed). So the
        static parts of the image cost nothing extra per frame.
        """
        n, width_px, bed_h = self.n_particles, self.width_px, self.bed_height_px
        strip_px = max(12, int(round(0.08 * bed_h)))
        gap_px = max(2, strip_px // 6)
        tick_px = max(4, strip_px // 3)
        bar_px = strip_px - gap_px - tick_px
        labels_px = self.label_height_px
        content_px = bed_h + strip_px + labels_px + self.caption_height_px
        self.height_px = content_px + content_px % 2
        self.image_width_px = width_px + width_px % 2
        self.image_shape = (self.height_px, self.image_width_px, 3)
        self.colorbar_rows = slice(bed_h + gap_px, bed_h + gap_px + bar_px)
        self.colorbar_tick_rows = slice(bed_h + gap_px + bar_px, bed_h + strip_px)
        self.colorbar_label_rows = slice(bed_h + strip_px, bed_h + strip_px + labels_px)
        self.caption_rows = slice(bed_h + strip_px + labels_px, bed_h + strip_px + labels_px + self.caption_height_px)

        background_slot = n
        tick_slot = n + 1
        bar_slot0 = n + 2
        shade_slot0 = bar_slot0 + width_px  # the labels' antialiasing, background to tick colour
        display_lo_c, display_hi_c = self.display_range_c
        column_c = display_lo_c + (np.arange(width_px) + 0.5) * (display_hi_c - display_lo_c) / width_px
        self._palette = np.empty((shade_slot0 + _LABEL_SHADES, 3), dtype=np.uint8)
        self._palette[background_slot] = BACKGROUND_RGB
        self._palette[tick_slot] = TICK_RGB
        self._palette[bar_slot0:shade_slot0] = self.temperature_to_rgb(column_c)
        weight = np.linspace(0.0, 1.0, _LABEL_SHADES)[:, None]
        self._palette[shade_slot0:] = np.round(np.asarray(BACKGROUND_RGB, dtype=np.float64) * (1.0 - weight)
                                               + np.asarray(TICK_RGB, dtype=np.float64) * weight)

        full_index = np.full((self.height_px, self.image_width_px), background_slot, dtype=np.intp)
        bed_index = full_index[:bed_h, :width_px]
        bed_index[self.index_map >= 0] = self.index_map[self.index_map >= 0]
        full_index[self.colorbar_rows, :width_px] = bar_slot0 + np.arange(width_px)
        # Ticks are centred on the window edges and ~0.4 % of the width wide
        # (2 px at 480 px), so they stay visible when the image is shown small.
        tick_width_px = max(1, int(round(width_px / 240)))
        tick_cols = []
        for edge_c in self.window_c:
            edge_col = (edge_c - display_lo_c) / (display_hi_c - display_lo_c) * width_px
            col0 = int(np.floor(edge_col - 0.5 * tick_width_px + 0.5))
            col0 = min(max(col0, 0), width_px - tick_width_px)
            cols = np.arange(col0, col0 + tick_width_px)
            tick_cols.append(tuple(int(c) for c in cols))
            full_index[self.colorbar_tick_rows, col0 : col0 + tick_width_px] = tick_slot
        self.colorbar_tick_cols = tuple(tick_cols)
        if labels_px:
            band = full_index[self.colorbar_label_rows, :width_px]
            for edge_c, cols in zip(self.window_c, tick_cols):
                self._place_label(band, f"{edge_c:g} °C", 0.5 * (cols[0] + cols[-1]), shade_slot0)
        self._full_index = full_index

    def _place_label(self, band: np.ndarray, text: str, centre_col: float, shade_slot0: int) -> None:
        """Set ``text``, centred on ``centre_col`` and kept inside the image, into the
        labels' band of the palette index, as shades of the tick colour."""
        alpha = self._rasterise_text(text, 0.7 * self.label_height_px)
        height_px, width_px = min(alpha.shape[0], band.shape[0]), min(alpha.shape[1], band.shape[1])
        left = int(round(centre_col - 0.5 * width_px))
        left = min(max(left, 0), band.shape[1] - width_px)
        top = (band.shape[0] - height_px) // 2
        shade = np.rint(alpha[:height_px, :width_px] * (_LABEL_SHADES - 1)).astype(np.intp)
        region = band[top:top + height_px, left:left + width_px]
        inked = shade > 0  # where the glyphs leave the background untouched, so do we
        region[inked] = shade_slot0 + shade[inked]

    # ------------------------------------------------------------------ frames

    def render(
        self,
        temperature_c: np.ndarray,
        beam_center_m: Sequence[float] | np.ndarray | None = None,
        beam_radius_m: float | None = None,
        caption: str | None = None,
    ) -> np.ndarray:
        """One frame: :attr:`image_shape` uint8, C-contiguous, a new array.

        Parameters
        ----------
        temperature_c:
            (N,) particle temperatures in °C. NaN is drawn as :data:`NAN_RGB`.
        beam_center_m:
            Beam centre (x, y[, z]) in metres, or None for no beam; z is ignored.
        beam_radius_m:
            Radius of the beam circle in metres; None draws a small 3 px marker
            circle, so a beam without a known radius is still located.
        caption:
            A line of text for the caption band, left-aligned (cut at the image's
            right edge); needs a renderer built with ``caption_height_px``.
        """
        temperature_c = np.asarray(temperature_c)
        if temperature_c.shape != (self.n_particles,):
            raise ValueError(f"temperature_c must have shape ({self.n_particles},), got {temperature_c.shape}")
        self._palette[: self.n_particles] = self.temperature_to_rgb(temperature_c)
        image = np.take(self._palette, self._full_index, axis=0)
        if beam_center_m is not None:
            radius_m = self._beam_default_radius_m if beam_radius_m is None else float(beam_radius_m)
            self._draw_circle(image, float(beam_center_m[0]), float(beam_center_m[1]), radius_m, BEAM_RGB)
        if caption:
            if not self.caption_height_px:
                raise ValueError("caption needs a renderer built with caption_height_px > 0")
            self._draw_caption(image, caption)
        return image

    def _draw_caption(self, image: np.ndarray, text: str) -> None:
        """Blend ``text`` in :data:`TICK_RGB` into the caption band, in place."""
        alpha = self._captions.get(text)
        if alpha is None:
            alpha = self._rasterise_text(text)
            if len(self._captions) >= _MAX_CACHED_CAPTIONS:
                self._captions.clear()
            self._captions[text] = alpha
        band = image[self.caption_rows]
        margin_px = max(2, self.caption_height_px // 4)
        height_px = min(alpha.shape[0], band.shape[0])
        width_px = min(alpha.shape[1], self.width_px - margin_px)
        if height_px <= 0 or width_px <= 0:
            return
        top_px = (band.shape[0] - height_px) // 2
        region = band[top_px:top_px + height_px, margin_px:margin_px + width_px]
        weight = alpha[:height_px, :width_px, None]
        region[...] = np.round(region * (1.0 - weight) + np.asarray(TICK_RGB, dtype=np.float64) * weight)

    def _rasterise_text(self, text: str, size_px: float | None = None) -> np.ndarray:
        """Coverage (0–1) of ``text`` set in matplotlib's own DejaVu Sans, ``(h, w)``, at
        ``size_px`` (by default about 60 % of the caption band's height)."""
        from matplotlib import font_manager, ft2font  # lazy, as in _build_lut

        if self._font is None:
            path = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans"))
            self._font = ft2font.FT2Font(path)
        font = self._font
        size_px = 0.6 * self.caption_height_px if size_px is None else size_px
        font.set_size(size_px, 72)  # at 72 dpi a point is a pixel
        font.set_text(text, 0.0)
        font.draw_glyphs_to_bitmap(antialiased=True)
        return np.asarray(font.get_image(), dtype=np.float64) / 255.0

    def _draw_circle(
        self, image: np.ndarray, x_m: float, y_m: float, radius_m: float, rgb: tuple[int, int, int]
    ) -> None:
        """Draw a circle outline on the bed part of ``image``, in place.

        Only the pixels of the circle's bounding box are looked at, and the
        outline never spills onto the colour bar.
        """
        if not (np.isfinite(x_m) and np.isfinite(y_m) and np.isfinite(radius_m)):
            return
        reach_m = abs(radius_m) + self._beam_half_width_m
        (x_min_m, _), (_, y_max_m) = self.bounds_m
        col0 = max(int(np.floor((x_m - reach_m - x_min_m) / self.pixel_width_m)), 0)
        col1 = min(int(np.ceil((x_m + reach_m - x_min_m) / self.pixel_width_m)) + 1, self.width_px)
        row0 = max(int(np.floor((y_max_m - y_m - reach_m) / self.pixel_height_m)), 0)
        row1 = min(int(np.ceil((y_max_m - y_m + reach_m) / self.pixel_height_m)) + 1, self.bed_height_px)
        if col0 >= col1 or row0 >= row1:
            return
        dx_m = self._pixel_x_m[col0:col1] - x_m
        dy_m = self._pixel_y_m[row0:row1] - y_m
        distance_m = np.sqrt(dy_m[:, None] ** 2 + dx_m[None, :] ** 2)
        on_outline = np.abs(distance_m - abs(radius_m)) <= self._beam_half_width_m
        image[row0:row1, col0:col1][on_outline] = rgb


def save_png(image: np.ndarray, path: str | Path) -> None:
    """Write an (H, W, 3) uint8 image to ``path`` as PNG, e.g. for the docs.

    matplotlib is imported here, not at module import, so envs that never save
    images do not pay for it.
    """
    import matplotlib.pyplot as plt  # imsave creates no figure, so no backend is needed

    plt.imsave(str(path), np.ascontiguousarray(image))
