"""Particle time series for ParaView: one VTK XML unstructured-grid file (``.vtu``) per
frame, written by meshio, and a ``.pvd`` collection that lists every frame with its time.

Each frame holds one point per particle (a 2D bed is padded with z = 0), as a "vertex"
cell so that filters which need cells see one, and these point arrays:

- ``radius_m``: the particle's radius, m;
- ``temperature_c``: its temperature at the frame's time, °C;
- ``peak_temperature_c``: the highest temperature it has had so far, °C, over every
  temperature the writer was shown (:meth:`ParticleSeriesWriter.observe`), not only over
  the frames, so that heat overshooting between two frames still counts;
- ``consolidated``: 1 once that peak has reached the sintering temperature (180 °C for
  PA12), else 0;
- ``degraded``: 1 once that peak has exceeded the degradation temperature (300 °C for
  PA12), else 0.

These are the rules the envs use for sintered targets and degraded particles
(:mod:`sls_env.envs.tracking`): reached ≥ the lower edge, exceeded > the upper.

The ``.pvd`` file is ParaView's collection format, an XML index of ``DataSet`` entries
(``timestep`` in s, ``file`` relative to the index); meshio writes no such index, and it
carries no data, so it is written here with :mod:`xml.etree.ElementTree`.

To look at a series in ParaView: File → Open the ``.pvd`` (not the ``.vtu`` files), Apply;
set the representation to *Point Gaussian* with Shader Preset *Sphere*; in its advanced
properties tick *Scale By Array*, pick ``radius_m`` as the Scale Array, untick *Use Scale
Function* and set Gaussian Radius to 1, so that each sphere is drawn at its own radius;
colour by ``temperature_c`` (or ``degraded``, ``consolidated``) and play the time steps.
In pvpython the same is ``SetRepresentationType("Point Gaussian")``, ``ShaderPreset =
"Sphere"``, ``ScaleByArray = 1``, ``SetScaleArray = ["POINTS", "radius_m"]``,
``UseScaleFunction = 0``, ``GaussianRadius = 1``.
"""

import math
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import meshio
import numpy as np

from .files import write_whole
from .material import PA12
from .units import kelvin_to_celsius
from .validation import require_positive, require_positive_array

POINT_ARRAYS = ("radius_m", "temperature_c", "peak_temperature_c", "consolidated", "degraded")
"""Names of the point arrays of every frame, in the order they are written."""


class ParticleSeriesWriter:
    """Writes ``<stem>_<frame>.vtu`` files into ``directory`` (created if missing) and, on
    :meth:`close`, ``<stem>.pvd``. Files of the same names already there are overwritten,
    and on :meth:`close` the frames of an older, longer series of the same stem are
    removed, so that the folder holds this series alone. Each file is written under a
    temporary name and renamed into place, so that a failed write (a full disk) leaves
    no truncated frame or index.

    ``positions_m`` is ``(N, 2)`` or ``(N, 3)``, ``radii_m`` ``(N,)`` or a scalar. The
    thresholds are in K and default to PA12's (:data:`~sls_env.dem.material.PA12`: 180 °C
    sintering, paper Table 1; 300 °C liquidus, paper section 4). Use it as a context
    manager, or call :meth:`close`, for the index to be written.
    """

    def __init__(self, directory, positions_m, radii_m, sintering_temperature_k=PA12.sintering_temperature_k,
                 degradation_temperature_k=PA12.degradation_temperature_k, stem="particles"):
        self.directory = Path(directory)
        self.stem = str(stem)
        self.points_m = self._points(positions_m)
        self.count = self.points_m.shape[0]
        self.radii_m = require_positive_array(
            "radii_m", np.broadcast_to(np.asarray(radii_m, dtype=float), (self.count,)), "m"
        ).copy()
        self.sintering_temperature_k = require_positive("sintering_temperature_k", sintering_temperature_k, "K")
        self.degradation_temperature_k = require_positive("degradation_temperature_k", degradation_temperature_k, "K")
        self.peak_k = np.full(self.count, -np.inf)
        self.frames = []  # (time_s, file name) of every frame written
        self.closed = False
        self.directory.mkdir(parents=True, exist_ok=True)
        # one vertex cell per point: ParaView extracts what it draws from cells, so a
        # grid of bare points would show nothing in most representations
        self._cells = [("vertex", np.arange(self.count, dtype=np.int64).reshape(-1, 1))]

    @classmethod
    def for_scene(cls, directory, scene, **keywords):
        """A writer for a scene's particles, with its material's thresholds."""
        return cls(
            directory, scene.particles.positions_m, scene.particles.radii_m,
            sintering_temperature_k=scene.material.sintering_temperature_k,
            degradation_temperature_k=scene.material.degradation_temperature_k,
            **keywords,
        )

    @property
    def pvd_path(self):
        return self.directory / f"{self.stem}.pvd"

    def observe(self, temperature_k):
        """Fold temperatures (K, ``(N,)``) into the peaks without writing a frame: call it
        after every integration step for the peaks to be those of the whole run."""
        temperature_k = np.asarray(temperature_k, dtype=float)
        if temperature_k.shape != (self.count,):
            raise ValueError(f"temperature_k must have shape ({self.count},), got {temperature_k.shape}")
        np.maximum(self.peak_k, temperature_k, out=self.peak_k)

    def write(self, time_s, temperature_k, positions_m=None):
        """Write one frame at ``time_s`` (s, later than the previous frame's) of the
        temperatures ``temperature_k`` (K, ``(N,)``); ``positions_m`` replaces the points
        for a bed that moves. Returns the frame's path."""
        if self.closed:
            raise ValueError("this writer is closed; open a new one for another series")
        time_s = float(time_s)
        if not math.isfinite(time_s) or (self.frames and not time_s > self.frames[-1][0]):
            previous = self.frames[-1][0] if self.frames else None
            raise ValueError(f"time_s must be finite and later than the previous frame's {previous!r} s, "
                             f"got {time_s!r}")
        self.observe(temperature_k)
        if positions_m is not None:
            points = self._points(positions_m)
            if points.shape[0] != self.count:
                raise ValueError(f"positions_m must have {self.count} rows, got {points.shape[0]}")
            self.points_m = points
        temperature_k = np.asarray(temperature_k, dtype=float)
        point_data = {
            "radius_m": self.radii_m,
            "temperature_c": kelvin_to_celsius(temperature_k),
            "peak_temperature_c": kelvin_to_celsius(self.peak_k),
            "consolidated": (self.peak_k >= self.sintering_temperature_k).astype(np.uint8),
            "degraded": (self.peak_k > self.degradation_temperature_k).astype(np.uint8),
        }
        name = f"{self.stem}_{len(self.frames):06d}.vtu"
        path = self.directory / name
        mesh = meshio.Mesh(self.points_m, self._cells, point_data=point_data)
        write_whole(path, lambda partial: meshio.write(partial, mesh, file_format="vtu"))
        self.frames.append((time_s, name))
        return path

    def close(self):
        """Write the ``.pvd`` index of the frames so far and return its path."""
        root = ElementTree.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
        collection = ElementTree.SubElement(root, "Collection")
        for time_s, name in self.frames:
            # repr keeps every digit: the index's times are the simulator's clock
            ElementTree.SubElement(collection, "DataSet", timestep=repr(time_s), group="", part="0", file=name)
        ElementTree.indent(root)
        self.closed = True
        tree = ElementTree.ElementTree(root)
        write_whole(self.pvd_path, lambda partial: tree.write(partial, encoding="utf-8", xml_declaration=True))
        self._remove_stale_frames()
        return self.pvd_path

    def _remove_stale_frames(self):
        """Delete ``<stem>_<frame>.vtu`` files that an earlier series left beyond this one's."""
        ours = {name for _, name in self.frames}
        pattern = re.compile(re.escape(self.stem) + r"_\d{6}\.vtu")
        for path in self.directory.glob(f"{self.stem}_*.vtu"):
            if pattern.fullmatch(path.name) and path.name not in ours:
                path.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, *exception):
        # the index is written even when the run failed, so the frames so far can be opened
        self.close()
        return False

    @staticmethod
    def _points(positions_m):
        positions = np.asarray(positions_m, dtype=float)
        if positions.ndim != 2 or positions.shape[1] not in (2, 3):
            raise ValueError(f"positions_m must have shape (N, 2) or (N, 3), got {positions.shape}")
        if not np.all(np.isfinite(positions)):
            raise ValueError("positions_m must be finite everywhere")
        if positions.shape[1] == 2:
            # a 2D bed is the paper's top view: its plane is z = 0
            positions = np.column_stack([positions, np.zeros(positions.shape[0])])
        return np.ascontiguousarray(positions)


def read_pvd(path):
    """The ``(time_s, path)`` entries of a ``.pvd`` index, in file order, each path
    resolved against the index's folder."""
    path = Path(path)
    root = ElementTree.parse(path).getroot()
    return [
        (float(entry.get("timestep")), path.parent / entry.get("file"))
        for entry in root.iter("DataSet")
    ]
