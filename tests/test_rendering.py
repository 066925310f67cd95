"""Tests of the top-down bed renderer (sls_env.envs.rendering)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from sls_env.envs.rendering import (
    BACKGROUND_RGB,
    BEAM_RGB,
    NAN_RGB,
    TICK_RGB,
    BedRenderer,
    save_png,
)

RADIUS_M = 25e-6
BOUNDS_M = ((0.0, 3e-3), (0.0, 1e-3))


def grid_positions_m(n_x: int = 60, n_y: int = 20) -> np.ndarray:
    """Centres of a square grid of touching circles of radius 25 µm, (n_x*n_y, 2)."""
    i, j = np.meshgrid(np.arange(n_x), np.arange(n_y), indexing="ij")
    return np.stack([RADIUS_M + 2 * RADIUS_M * i.ravel(), RADIUS_M + 2 * RADIUS_M * j.ravel()], axis=1)


@pytest.fixture(scope="module")
def grid_renderer() -> BedRenderer:
    positions_m = grid_positions_m()
    return BedRenderer(positions_m, np.full(len(positions_m), RADIUS_M), BOUNDS_M)


def luma(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luma of uint8 colours, as a brightness proxy."""
    rgb = np.asarray(rgb, dtype=np.float64)
    return rgb[..., 0] * 0.2126 + rgb[..., 1] * 0.7152 + rgb[..., 2] * 0.0722


def particle_pixel(renderer: BedRenderer, positions_m: np.ndarray, k: int) -> tuple[int, int]:
    return renderer.pixel_of(positions_m[k, 0], positions_m[k, 1])


def test_shape_dtype_contiguity(grid_renderer: BedRenderer) -> None:
    image = grid_renderer.render(np.full(1200, 170.0))
    assert grid_renderer.bed_height_px == 160
    assert image.shape == grid_renderer.image_shape
    assert image.shape[1] == 480 and image.shape[2] == 3
    assert image.shape[0] > 160  # colour bar strip below the bed
    assert image.shape[0] <= 160 * 1.15  # ... of a few % of the image
    assert image.dtype == np.uint8
    assert image.flags.c_contiguous
    # Each call returns a fresh array: callers (e.g. video recorders) may keep frames.
    again = grid_renderer.render(np.full(1200, 250.0))
    assert not np.shares_memory(image, again)
    assert not np.array_equal(image, again)


def test_index_map_hits_particle_centres(grid_renderer: BedRenderer) -> None:
    positions_m = grid_positions_m()
    for k in (0, 37, 599, 1199):
        row, col = particle_pixel(grid_renderer, positions_m, k)
        assert grid_renderer.index_map[row, col] == k
    # 4 px radius discs: the footprint is about pi * 4**2 pixels.
    counts = np.bincount(grid_renderer.index_map[grid_renderer.index_map >= 0], minlength=1200)
    assert counts.min() > 30 and counts.max() < 70


def test_three_bands_give_distinct_colours(grid_renderer: BedRenderer) -> None:
    positions_m = grid_positions_m()
    cool, inside, hot = 10, 600, 1100
    temperature_c = np.full(1200, 175.0)
    temperature_c[[cool, inside, hot]] = [170.0, 250.0, 320.0]
    image = grid_renderer.render(temperature_c)
    colours = [image[particle_pixel(grid_renderer, positions_m, k)] for k in (cool, inside, hot)]
    for a in range(3):
        for b in range(a + 1, 3):
            assert np.abs(colours[a].astype(int) - colours[b].astype(int)).sum() > 60
    # Below the window: blue-grey (blue is the largest channel, low saturation).
    r, g, b = colours[0].astype(int)
    assert b >= g >= r and b - r < 100
    # Above the window: saturated magenta (red and blue high, green low).
    r, g, b = colours[2].astype(int)
    assert r > 200 and b > 200 and g < 100


def test_window_uses_window_lut_and_brightens_monotonically(grid_renderer: BedRenderer) -> None:
    window_lut = grid_renderer.window_lut
    assert window_lut.shape == (256, 3) and window_lut.dtype == np.uint8
    temperatures_c = np.linspace(180.5, 299.5, 41)
    rgb = grid_renderer.temperature_to_rgb(temperatures_c)
    # Every in-window colour is an entry of the window segment of the LUT ...
    is_lut_entry = (rgb[:, None, :] == window_lut[None, :, :]).all(axis=2).any(axis=1)
    assert is_lut_entry.all()
    # ... and 'inferno' is perceptually sequential, so brightness rises with T.
    assert np.all(np.diff(luma(rgb)) > 0)
    # Outside the window no colour comes from the window segment.
    outside_c = np.concatenate([np.linspace(160.0, 179.5, 20), np.linspace(300.5, 340.0, 20)])
    outside_rgb = grid_renderer.temperature_to_rgb(outside_c)
    assert not (outside_rgb[:, None, :] == window_lut[None, :, :]).all(axis=2).any()
    # The rendered image agrees with temperature_to_rgb.
    positions_m = grid_positions_m()
    temperature_c = np.full(1200, 250.0)
    image = grid_renderer.render(temperature_c)
    assert np.array_equal(image[particle_pixel(grid_renderer, positions_m, 5)], grid_renderer.temperature_to_rgb(250.0))


def test_out_of_display_range_clips_to_end_colours(grid_renderer: BedRenderer) -> None:
    rgb = grid_renderer.temperature_to_rgb(np.array([20.0, 160.0, 340.0, 2000.0, -np.inf, np.inf]))
    assert np.array_equal(rgb[0], rgb[1]) and np.array_equal(rgb[0], rgb[4])
    assert np.array_equal(rgb[2], rgb[3]) and np.array_equal(rgb[2], rgb[5])


def test_background_keeps_background_colour(grid_renderer: BedRenderer) -> None:
    image = grid_renderer.render(np.full(1200, 250.0))
    # The gap between four touching circles: 35 µm from every centre.
    row, col = grid_renderer.pixel_of(50e-6 * 10, 50e-6 * 6)
    assert grid_renderer.index_map[row, col] == -1
    assert tuple(image[row, col]) == BACKGROUND_RGB
    # All background pixels of the bed, whatever the temperatures.
    bed = image[: grid_renderer.bed_height_px]
    assert (bed[grid_renderer.index_map < 0] == BACKGROUND_RGB).all()

    # A sparse bed: almost everything is background.
    positions_m = np.array([[0.5e-3, 0.5e-3], [2.5e-3, 0.5e-3]])
    sparse = BedRenderer(positions_m, np.full(2, 50e-6), BOUNDS_M)
    image = sparse.render(np.array([250.0, 320.0]))
    assert tuple(image[sparse.pixel_of(1.5e-3, 0.5e-3)]) == BACKGROUND_RGB
    assert tuple(image[0, 0]) == BACKGROUND_RGB
    assert tuple(image[sparse.pixel_of(0.5e-3, 0.5e-3)]) != BACKGROUND_RGB


def test_beam_outline_at_expected_radius(grid_renderer: BedRenderer) -> None:
    centre_m = np.array([1.5e-3, 0.5e-3])
    radius_m = 2e-4
    image = grid_renderer.render(np.full(1200, 250.0), beam_center_m=centre_m, beam_radius_m=radius_m)
    beam = (image == BEAM_RGB).all(axis=2)
    for angle in np.linspace(0.0, 2 * np.pi, 16, endpoint=False):
        x_m, y_m = centre_m + radius_m * np.array([np.cos(angle), np.sin(angle)])
        # Within a pixel of the exact circle there is an outline pixel.
        row, col = grid_renderer.pixel_of(x_m, y_m)
        assert beam[row - 1 : row + 2, col - 1 : col + 2].any()
    # Nothing well inside or well outside the circle is painted.
    assert not beam[grid_renderer.pixel_of(*centre_m)]
    assert not beam[grid_renderer.pixel_of(*(centre_m + [radius_m / 2, 0]))]
    assert not beam[grid_renderer.pixel_of(*(centre_m + [1.5 * radius_m, 0]))]
    # All painted pixels lie within 1.5 px of the circle (outline is 1–2 px thick).
    rows, cols = np.nonzero(beam)
    pixel_m = grid_renderer.pixel_width_m
    x_m = (cols + 0.5) * pixel_m
    y_m = BOUNDS_M[1][1] - (rows + 0.5) * grid_renderer.pixel_height_m
    distance_px = np.abs(np.hypot(x_m - centre_m[0], y_m - centre_m[1]) - radius_m) / pixel_m
    assert distance_px.max() <= 1.5
    # The outline is closed and thin: roughly 2 px times the circumference.
    circumference_px = 2 * np.pi * radius_m / pixel_m
    assert circumference_px < beam.sum() < 3 * circumference_px
    # 3D beam positions are accepted (z ignored), and no beam means no beam colour.
    image3d = grid_renderer.render(np.full(1200, 250.0), np.array([1.5e-3, 0.5e-3, 1e-4]), radius_m)
    assert np.array_equal(image3d, image)
    assert not (grid_renderer.render(np.full(1200, 250.0)) == BEAM_RGB).all(axis=2).any()


def test_beam_partly_outside_bed_is_clipped(grid_renderer: BedRenderer) -> None:
    image = grid_renderer.render(np.full(1200, 250.0), beam_center_m=(0.0, 0.0), beam_radius_m=2e-4)
    bed_h = grid_renderer.bed_height_px
    assert (image[:bed_h] == BEAM_RGB).all(axis=2).any()
    assert not (image[bed_h:] == BEAM_RGB).all(axis=2).any()  # never over the colour bar
    # Entirely outside: nothing drawn, no error.
    far = grid_renderer.render(np.full(1200, 250.0), beam_center_m=(1.0, 1.0), beam_radius_m=2e-4)
    assert not (far == BEAM_RGB).all(axis=2).any()
    # No radius given: a small marker is still drawn at the centre.
    marker = grid_renderer.render(np.full(1200, 250.0), beam_center_m=(1.5e-3, 0.5e-3))
    assert 0 < (marker == BEAM_RGB).all(axis=2).sum() < 100


def test_colour_bar_spans_display_range_with_window_ticks(grid_renderer: BedRenderer) -> None:
    image = grid_renderer.render(np.full(1200, 170.0))
    bar_row = image[grid_renderer.colorbar_rows.start]
    lo_c, hi_c = grid_renderer.display_range_c
    column_c = lo_c + (np.arange(480) + 0.5) * (hi_c - lo_c) / 480
    assert np.array_equal(bar_row, grid_renderer.temperature_to_rgb(column_c))
    tick_row = image[grid_renderer.colorbar_tick_rows.start]
    tick_cols = np.flatnonzero((tick_row == TICK_RGB).all(axis=1))
    expected = [c for cols in grid_renderer.colorbar_tick_cols for c in cols]
    assert list(tick_cols) == expected
    # Ticks sit at 180 °C and 300 °C: (180-160)/180*480 = 53.3, (300-160)/180*480 = 373.3.
    low_cols, high_cols = grid_renderer.colorbar_tick_cols
    assert min(abs(c - 53.3) for c in low_cols) < 1.0
    assert min(abs(c - 373.3) for c in high_cols) < 1.0


def test_z_buffer_shows_higher_particle() -> None:
    low = [1.0e-3, 0.5e-3, 0.0]
    high = [1.03e-3, 0.5e-3, 60e-6]
    radii_m = np.array([50e-6, 50e-6])
    for order in ((0, 1), (1, 0)):  # independent of the particles' order
        positions_m = np.array([low, high])[list(order)]
        temperature_c = np.array([170.0, 320.0])[list(order)]  # low one cool, high one hot
        renderer = BedRenderer(positions_m, radii_m, BOUNDS_M)
        image = renderer.render(temperature_c)
        hot_rgb = renderer.temperature_to_rgb(320.0)
        cool_rgb = renderer.temperature_to_rgb(170.0)
        high_index = order.index(1)
        # The low particle's centre lies under the high one's disc: the high one shows.
        row, col = renderer.pixel_of(low[0], low[1])
        assert renderer.index_map[row, col] == high_index
        assert np.array_equal(image[row, col], hot_rgb)
        # Where only the low particle is, it still shows.
        row, col = renderer.pixel_of(low[0] - 40e-6, low[1])
        assert np.array_equal(image[row, col], cool_rgb)


def test_z_buffer_uses_sphere_surface_height() -> None:
    # A large sphere whose top is highest, but whose edge lies below the apex
    # of a small neighbour: seen from above, the small one's apex is visible.
    big = [1.0e-3, 0.5e-3, 0.0]  # r = 100 µm, top at 100 µm
    small = [1.09e-3, 0.5e-3, 50e-6]  # r = 30 µm, top at 80 µm; big's surface there: 43.6 µm
    renderer = BedRenderer(np.array([big, small]), np.array([100e-6, 30e-6]), BOUNDS_M)
    assert renderer.index_map[renderer.pixel_of(small[0], small[1])] == 1
    assert renderer.index_map[renderer.pixel_of(big[0], big[1])] == 0


def test_2d_and_flat_3d_beds_agree(grid_renderer: BedRenderer) -> None:
    positions_m = grid_positions_m()
    flat = BedRenderer(np.c_[positions_m, np.zeros(len(positions_m))], np.full(len(positions_m), RADIUS_M), BOUNDS_M)
    assert np.array_equal(flat.index_map, grid_renderer.index_map)


def test_sub_pixel_particles_still_show() -> None:
    positions_m = grid_positions_m()
    coarse = BedRenderer(positions_m, np.full(len(positions_m), RADIUS_M), BOUNDS_M, width_px=60)
    # 20 px per mm: radius 0.5 px. Every particle claims at least its centre pixel.
    assert len(np.unique(coarse.index_map[coarse.index_map >= 0])) == len(positions_m)


def test_nan_temperature_does_not_raise(grid_renderer: BedRenderer) -> None:
    positions_m = grid_positions_m()
    temperature_c = np.full(1200, 250.0)
    temperature_c[7] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        image = grid_renderer.render(temperature_c, (1.5e-3, 0.5e-3), 2e-4)
        all_nan = grid_renderer.render(np.full(1200, np.nan))
    assert tuple(image[particle_pixel(grid_renderer, positions_m, 7)]) == NAN_RGB
    assert tuple(image[particle_pixel(grid_renderer, positions_m, 8)]) != NAN_RGB
    assert (all_nan[: grid_renderer.bed_height_px][grid_renderer.index_map >= 0] == NAN_RGB).all()


def test_invalid_inputs_raise(grid_renderer: BedRenderer) -> None:
    with pytest.raises(ValueError):
        grid_renderer.render(np.full(1199, 250.0))
    with pytest.raises(ValueError):
        BedRenderer(np.zeros((3, 4)), np.full(3, RADIUS_M), BOUNDS_M)
    with pytest.raises(ValueError):
        BedRenderer(np.zeros((3, 2)), np.full(2, RADIUS_M), BOUNDS_M)
    with pytest.raises(ValueError):
        BedRenderer(np.zeros((3, 2)), np.full(3, RADIUS_M), ((1.0, 0.0), (0.0, 1.0)))
    with pytest.raises(ValueError):
        BedRenderer(np.zeros((3, 2)), np.full(3, RADIUS_M), BOUNDS_M, window_c=(150.0, 300.0))


def test_save_png_round_trips(tmp_path, grid_renderer: BedRenderer) -> None:
    import matplotlib.pyplot as plt

    image = grid_renderer.render(np.full(1200, 250.0), (1.5e-3, 0.5e-3), 2e-4)
    path = tmp_path / "bed.png"
    save_png(image, path)
    loaded = plt.imread(path)
    assert loaded.shape[:2] == image.shape[:2]
    assert np.array_equal(np.round(loaded[..., :3] * 255).astype(np.uint8), image)


@pytest.mark.parametrize("width_px, bounds_m", [(480, BOUNDS_M), (479, BOUNDS_M), (301, ((0.0, 3e-3), (0.0, 1.7e-3))),
                                                (60, BOUNDS_M)])
@pytest.mark.parametrize("caption_height_px", [0, 17, 18])
def test_images_have_even_dimensions(width_px, bounds_m, caption_height_px) -> None:
    positions_m = grid_positions_m()
    renderer = BedRenderer(positions_m, np.full(len(positions_m), RADIUS_M), bounds_m, width_px=width_px,
                           caption_height_px=caption_height_px)
    image = renderer.render(np.full(1200, 250.0), (1.5e-3, 0.5e-3), 2e-4,
                            caption="t = 3 ms" if caption_height_px else None)
    assert image.shape == renderer.image_shape
    assert image.shape[0] % 2 == 0 and image.shape[1] % 2 == 0
    assert image.shape[1] - renderer.width_px in (0, 1)
    # the padding is background, and the colour bar keeps its width
    assert (image[:, renderer.width_px:] == BACKGROUND_RGB).all()
    assert not (image[renderer.colorbar_rows.start, : renderer.width_px] == BACKGROUND_RGB).all(axis=-1).any()


def test_a_caption_is_drawn_in_its_band_only(grid_renderer: BedRenderer) -> None:
    positions_m = grid_positions_m()
    renderer = BedRenderer(positions_m, np.full(len(positions_m), RADIUS_M), BOUNDS_M, caption_height_px=18)
    temperature_c = np.full(1200, 250.0)
    plain = renderer.render(temperature_c)
    captioned = renderer.render(temperature_c, caption="t = 12 ms    playback ×0.02")
    other = renderer.render(temperature_c, caption="t = 13 ms    playback ×0.02")
    band = renderer.caption_rows
    assert band.stop - band.start == 18 and band.start == renderer.colorbar_tick_rows.stop
    changed = np.flatnonzero((plain != captioned).any(axis=(1, 2)))
    assert changed.size and changed.min() >= band.start and changed.max() < band.stop
    assert not np.array_equal(captioned, other)
    assert (captioned[band] >= np.array(TICK_RGB) - 40).all(axis=-1).any()  # light text on the dark band
    # the bed, the colour bar and the ticks are those of a renderer without a caption
    assert np.array_equal(plain[: band.start], grid_renderer.render(temperature_c)[: band.start])
    with pytest.raises(ValueError, match="caption_height_px"):
        grid_renderer.render(temperature_c, caption="t = 0 ms")
    with pytest.raises(ValueError, match="caption_height_px"):
        BedRenderer(positions_m, np.full(len(positions_m), RADIUS_M), BOUNDS_M, caption_height_px=3)


def inked_runs(band: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) columns of each run of columns where the band is not background."""
    inked = np.flatnonzero((band != np.array(BACKGROUND_RGB)).any(axis=(0, 2)))
    if not inked.size:
        return []
    breaks = np.flatnonzero(np.diff(inked) > 8)  # a glyph gap is narrower than 8 px
    starts = np.concatenate([[inked[0]], inked[breaks + 1]])
    ends = np.concatenate([inked[breaks], [inked[-1]]])
    return list(zip(starts.tolist(), ends.tolist()))


def test_the_ticks_are_labelled_with_the_window_s_temperatures(grid_renderer: BedRenderer) -> None:
    positions_m = grid_positions_m()
    radii_m = np.full(len(positions_m), RADIUS_M)
    renderer = BedRenderer(positions_m, radii_m, BOUNDS_M, label_height_px=14, caption_height_px=18)
    temperature_c = np.full(1200, 250.0)
    image = renderer.render(temperature_c, caption="t = 1 ms")
    band = renderer.colorbar_label_rows
    assert band.start == renderer.colorbar_tick_rows.stop and band.stop - band.start == 14
    assert renderer.caption_rows.start == band.stop
    # one label under each tick, centred on it, in the tick colour's shades
    runs = inked_runs(image[band, : renderer.width_px])
    assert len(runs) == 2
    for (first, last), cols in zip(runs, renderer.colorbar_tick_cols):
        assert abs(0.5 * (first + last) - 0.5 * (cols[0] + cols[-1])) <= 2.0
        assert 15 <= last - first <= 60  # "180 °C" at 10 px is some 35 px wide
    assert (image[band] >= np.array(TICK_RGB) - 40).all(axis=-1).any()
    # the labels are fixed: every frame has them, whatever the temperatures
    assert np.array_equal(renderer.render(np.full(1200, 20.0))[band], image[band])
    # above them, the image is the unlabelled renderer's
    assert np.array_equal(image[: band.start], grid_renderer.render(temperature_c)[: band.start])
    # other edges, other text
    other = BedRenderer(positions_m, radii_m, BOUNDS_M, window_c=(198.0, 300.0), label_height_px=14)
    assert not np.array_equal(other.render(temperature_c)[band], renderer.render(temperature_c)[band])
    # without labels the band is empty
    assert grid_renderer.colorbar_label_rows.stop == grid_renderer.colorbar_label_rows.start
    with pytest.raises(ValueError, match="label_height_px"):
        BedRenderer(positions_m, radii_m, BOUNDS_M, label_height_px=5)


def test_an_env_s_frames_label_its_task_s_window() -> None:
    import gymnasium as gym

    import sls_env  # noqa: F401

    env = gym.make("sls_env/StaticSpot-v1", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    renderer = env.unwrapped._renderer
    assert renderer.window_c == env.unwrapped.task.sintering_window_c
    assert len(inked_runs(frame[renderer.colorbar_label_rows, : renderer.width_px])) == 2


def test_record_video_writes_a_playable_yuv420p_mp4(tmp_path) -> None:
    """What browsers and QuickTime play: H.264 in 4:2:0 chroma, which the encoder picks
    only for even frame sizes, at the env's slow-motion frame rate."""
    pytest.importorskip("moviepy")
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    import gymnasium as gym
    from gymnasium.wrappers import RecordVideo

    import sls_env  # noqa: F401
    from sls_env.envs.base import RENDER_FPS

    env = RecordVideo(gym.make("sls_env/ScanTrack-v1", render_mode="rgb_array", max_episode_steps=12),
                      video_folder=str(tmp_path), episode_trigger=lambda episode: True)
    env.reset(seed=0)
    while True:
        *_, terminated, truncated, _ = env.step(np.array([0.3], np.float32))
        if terminated or truncated:
            break
    env.close()
    (video,) = tmp_path.glob("*.mp4")
    frames = imageio_ffmpeg.read_frames(str(video))
    metadata = next(frames)
    frames.close()
    assert metadata["codec"] == "h264"
    assert metadata["pix_fmt"].split("(")[0] == "yuv420p"
    assert metadata["fps"] == RENDER_FPS
    assert metadata["duration"] >= 12 / RENDER_FPS - 0.1  # 13 frames at 20 fps, not 13 ms
