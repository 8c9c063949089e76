"""fdmm.vtk_xml writes what the VTK library's own writers wrote (read back by VTK, compared bit for bit).

The reference is the pyvista/VTK writer that fdmm.output used before (:func:`_old_vti`,
:func:`_old_vtp`, its code kept here): both files are read with VTK's readers and every
array, its dtype, the origin, spacing, dimensions, points and vertex cells must be equal.
"""

from __future__ import annotations

import numpy as np
import pytest

pv = pytest.importorskip("pyvista")
vtk = pytest.importorskip("vtk")

from fdmm.grid import Grid  # noqa: E402
from fdmm.output import write_grid_vti, write_markers_vtp  # noqa: E402
from fdmm.vtk_xml import write_image_data, write_point_cloud  # noqa: E402


def _old_vti(path, grid, node_fields, cell_fields, length_scale):
    """fdmm.output.write_grid_vti as it was (pyvista), for the comparison."""
    img = pv.ImageData(dimensions=(grid.nx, grid.ny, 1), spacing=(grid.dx / length_scale, grid.dy / length_scale, 1.0),
                       origin=(grid.x0 / length_scale, grid.y0 / length_scale, 0.0))
    for data, fields, shape in ((img.point_data, node_fields, grid.shape("nodes")),
                                (img.cell_data, cell_fields, grid.shape("centres"))):
        for name, a in fields.items():
            if a.shape == shape:
                data[name] = np.ascontiguousarray(a, dtype=np.float64).ravel()
            else:
                vec = np.zeros((a.shape[0] * a.shape[1], 3))
                vec[:, :2] = a.reshape(-1, 2)
                data[name] = vec
    img.save(str(path))


def _old_vtp(path, x, y, fields, length_scale):
    """fdmm.output.write_markers_vtp as it was (pyvista)."""
    pts = np.zeros((x.size, 3))
    pts[:, 0] = x / length_scale
    pts[:, 1] = y / length_scale
    cloud = pv.PolyData(pts)
    for name, arr in fields.items():
        cloud.point_data[name] = np.asarray(arr)
    cloud.save(str(path))


def _read(path):
    """Read with VTK's XML reader; any VTK error or warning fails the test."""
    reader = {".vti": vtk.vtkXMLImageDataReader, ".vtp": vtk.vtkXMLPolyDataReader}[path.suffix]()
    seen = []
    reader.AddObserver("ErrorEvent", lambda obj, ev: seen.append(ev))
    reader.AddObserver("WarningEvent", lambda obj, ev: seen.append(ev))
    out = vtk.vtkOutputWindow()
    out.SetGlobalWarningDisplay(1)
    reader.SetFileName(str(path))
    reader.Update()
    assert not seen and reader.GetErrorCode() == 0, f"VTK reported {seen} reading {path}"
    return pv.wrap(reader.GetOutput())


def _same_arrays(a, b):
    assert list(a.keys()) == list(b.keys())
    for name in a.keys():
        x, y = np.asarray(a[name]), np.asarray(b[name])
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name  # bit for bit (NaN and -0.0 included)


def _fields(rng, shape):
    f = rng.normal(size=shape) * 1e21
    f.flat[:3] = [np.nan, -0.0, np.inf]  # values a comparison by == would let through
    return f


def test_grid_file_matches_the_vtk_writer(tmp_path):
    rng = np.random.default_rng(1)
    g = Grid(23, 17, -40e3, 660e3, 5e3, 505e3)  # not square, origin not at zero
    nodes = {"phase": rng.integers(0, 3, g.shape("nodes")).astype(float), "rho": _fields(rng, g.shape("nodes")),
             "velocity": rng.normal(size=g.shape("nodes") + (2,))}
    centres = {"p": _fields(rng, g.shape("centres")), "T": rng.random(g.shape("centres"))}
    _old_vti(tmp_path / "old.vti", g, nodes, centres, 1e3)
    write_grid_vti(tmp_path / "new.vti", g, nodes, centres, 1e3)
    old, new = _read(tmp_path / "old.vti"), _read(tmp_path / "new.vti")
    assert new.dimensions == old.dimensions == (23, 17, 1)
    assert new.origin == old.origin and new.spacing == old.spacing
    assert new.origin == pytest.approx((-40.0, 5.0, 0.0)) and new.spacing == pytest.approx((700 / 22, 500 / 16, 1))
    _same_arrays(old.point_data, new.point_data)
    _same_arrays(old.cell_data, new.cell_data)
    assert new.point_data.active_scalars_name == old.point_data.active_scalars_name == "phase"
    assert np.asarray(new.point_data["velocity"]).shape == (23 * 17, 3)


def test_marker_file_matches_the_vtk_writer(tmp_path):
    rng = np.random.default_rng(2)
    n = 1000
    x, y = rng.random(n) * 700e3, rng.random(n) * 500e3
    fields = {"id": rng.permutation(n).astype(np.int64), "phase": rng.integers(0, 3, n).astype(np.int32),
              "T": _fields(rng, n), "flag": rng.random(n) < 0.5, "small": rng.random(n).astype(np.float32)}
    _old_vtp(tmp_path / "old.vtp", x, y, fields, 1e3)
    write_markers_vtp(tmp_path / "new.vtp", x, y, fields, 1e3)
    old, new = _read(tmp_path / "old.vtp"), _read(tmp_path / "new.vtp")
    assert new.n_points == old.n_points == n
    assert np.asarray(new.points).tobytes() == np.asarray(old.points).tobytes()
    assert new.n_verts == old.n_verts == n
    assert np.array_equal(np.asarray(new.verts), np.asarray(old.verts))  # one vertex cell per marker, in order
    _same_arrays(old.point_data, new.point_data)


def test_no_markers_and_no_arrays(tmp_path):
    write_point_cloud(tmp_path / "empty.vtp", np.zeros((0, 3)), {"id": np.zeros(0, dtype=np.int64)})
    cloud = _read(tmp_path / "empty.vtp")
    assert cloud.n_points == 0 and list(cloud.point_data.keys()) == ["id"]
    write_image_data(tmp_path / "bare.vti", (3, 2, 1), (0, 0, 0), (1, 1, 1), {}, {})
    assert _read(tmp_path / "bare.vti").dimensions == (3, 2, 1)


def test_names_are_quoted_and_big_endian_input_is_written_little_endian(tmp_path):
    name = 'a "quoted" <name> & more'
    values = np.arange(6, dtype=">f8")
    write_image_data(tmp_path / "q.vti", (3, 2, 1), (0, 0, 0), (1, 1, 1), {name: values}, {})
    got = _read(tmp_path / "q.vti").point_data[name]
    assert np.asarray(got).dtype == np.float64 and np.array_equal(got, np.arange(6.0))


@pytest.mark.parametrize("bad,words", [
    (np.array(["a", "b", "c", "d", "e", "f"]), "dtype <U1"),
    (np.arange(6, dtype=complex), "dtype complex128"),
    (np.arange(5.0), "expected (6, ...)"),
])
def test_arrays_vtk_cannot_take_are_refused_before_writing(tmp_path, bad, words):
    with pytest.raises(ValueError, match="array 'f'") as err:
        write_image_data(tmp_path / "x.vti", (3, 2, 1), (0, 0, 0), (1, 1, 1), {"f": bad}, {})
    assert words in str(err.value)
    assert list(tmp_path.iterdir()) == []
