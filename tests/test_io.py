"""Atomic writers, history CSV, summary JSON and VTK output."""
import json
import os
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from nldem.errors import ConfigError
from nldem.io.atomic import (
    atomic_open,
    atomic_path,
    atomic_savez,
    atomic_write_bytes,
    atomic_write_text,
    prepare_output_dir,
)
from nldem.io.history import HistoryWriter, format_row, parse_row, parse_value, read_history
from nldem.io.summary import read_summary, write_summary
from nldem.io.vtk import VtkSeries


class Boom(Exception):
    pass


def _only(tmp_path, *names):
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)


def test_atomic_text_bytes_savez(tmp_path):
    p = atomic_write_text(tmp_path / "a.txt", "héllo\n")
    assert p.read_text(encoding="utf-8") == "héllo\n"
    atomic_write_bytes(tmp_path / "b.bin", b"\x00\x01")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    atomic_savez(tmp_path / "c.pack", x=np.arange(3.0), r=np.ones(3))
    with np.load(tmp_path / "c.pack") as z:  # exact name, no .npz appended
        assert z["x"].tolist() == [0.0, 1.0, 2.0]
    _only(tmp_path, "a.txt", "b.bin", "c.pack")
    mode = (tmp_path / "a.txt").stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask  # normal permissions, not mkstemp's private 0600


def test_exception_mid_write_keeps_previous_file(tmp_path):
    p = tmp_path / "f.txt"
    atomic_write_text(p, "old contents\n")
    with pytest.raises(Boom):
        with atomic_open(p, "w") as f:
            f.write("new, partial")
            f.flush()
            raise Boom
    assert p.read_text() == "old contents\n"
    _only(tmp_path, "f.txt")  # temp file removed

    with pytest.raises(Boom):
        with atomic_open(tmp_path / "new.bin", "wb") as f:
            f.write(b"x")
            raise Boom
    _only(tmp_path, "f.txt")  # nothing created

    with pytest.raises(Boom):
        with atomic_path(p) as tmp:
            tmp.write_text("half")
            raise Boom
    assert p.read_text() == "old contents\n"
    _only(tmp_path, "f.txt")

    class Bad:
        def __array__(self, *a, **k):
            raise Boom

    atomic_savez(tmp_path / "z.npz", a=np.zeros(2))
    with pytest.raises(Boom):
        atomic_savez(tmp_path / "z.npz", a=np.ones(5), b=Bad())
    with np.load(tmp_path / "z.npz") as z:
        assert z["a"].tolist() == [0.0, 0.0]
    _only(tmp_path, "f.txt", "z.npz")

    with pytest.raises(ValueError):
        with atomic_open(p, "a"):
            pass


def test_a_failed_write_names_its_destination_and_leaves_no_temporary_file(tmp_path, monkeypatch):
    """An OSError from a writer (here ENOSPC from the write itself, and ENOENT from a removed
    folder) carries ``output_path``: the destination, not the temporary file."""
    import errno

    from nldem.io.atomic import describe_os_error, format_bytes, free_bytes, is_space_error

    p = tmp_path / "f.txt"
    atomic_write_text(p, "old\n")
    with pytest.raises(OSError) as exc:
        with atomic_open(p, "w") as f:
            f.write("new")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert exc.value.output_path == str(p) and is_space_error(exc.value)
    assert describe_os_error(exc.value, tmp_path) == ("no space left on device",
                                                      "free space on that file system")
    assert p.read_text() == "old\n"
    _only(tmp_path, "f.txt")
    gone = tmp_path / "gone"
    with pytest.raises(FileNotFoundError) as exc:
        atomic_savez(gone / "checkpoint.npz", a=np.zeros(2))
    assert exc.value.output_path == str(gone / "checkpoint.npz")
    assert describe_os_error(exc.value, gone)[0] == f"the output folder '{gone}' was removed"
    cause, todo = describe_os_error(PermissionError(errno.EACCES, "Permission denied"), tmp_path)
    assert "permission denied" in cause and "writable" in todo
    assert free_bytes(gone / "not" / "yet") > 0 and free_bytes(tmp_path) > 0  # nearest parent
    assert format_bytes(2_500_000) == "2.5 MB" and format_bytes(999) == "999 B"


def test_prepare_output_dir(tmp_path):
    d = prepare_output_dir(tmp_path / "out" / "run1")
    assert d.is_dir()
    assert prepare_output_dir(d) == d  # empty: fine
    (d / "x").write_text("1")
    with pytest.raises(ConfigError, match="exists.*--overwrite"):
        prepare_output_dir(d)
    assert prepare_output_dir(d, overwrite=True) == d
    assert (d / "x").exists()  # overwrite does not delete
    with pytest.raises(ConfigError, match="not a directory"):
        prepare_output_dir(d / "x")


def test_history_writer(tmp_path):
    p = tmp_path / "history.csv"
    w = HistoryWriter(p, ["step", "time", "stress"])
    for i in range(100):
        w.append({"step": i, "time": np.float64(i * 1e-7), "stress": -1.5e6 * i})
        if i == 49:
            w.flush()
            assert len(read_history(p)["step"]) == 50
    w.append({"step": 100})  # missing columns -> nan
    with pytest.raises(KeyError):
        w.append({"stres": 1.0})
    assert len(w) == 101
    w.close()
    lines = p.read_text().splitlines()
    assert lines[0] == "step,time,stress" and lines[2] == "1,1e-07,-1500000.0"
    assert lines[-1] == "100,nan,nan"
    a = w.as_arrays()
    b = read_history(p)
    assert set(a) == set(b) == {"step", "time", "stress"}
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])  # full precision round trip
    assert a["time"][33] == 33 * 1e-7
    with pytest.raises(ValueError):
        w.append({"step": 1})
    _only(tmp_path, "history.csv")
    with HistoryWriter(tmp_path / "h2.csv", ["a"]) as w2:
        pass
    assert (tmp_path / "h2.csv").read_text() == "a\n"
    assert read_history(tmp_path / "h2.csv")["a"].size == 0


def test_history_cells_parse_back_to_the_same_text():
    vals = [10, np.int64(-3), True, 0.1, np.float64(1e-07), -1500000.0, 2.0, float("nan"),
            float("inf"), -float("inf"), 5e-324, 1.7976931348623157e308]
    line = format_row(vals)
    assert line == "10,-3,1,0.1,1e-07,-1500000.0,2.0,nan,inf,-inf,5e-324,1.7976931348623157e+308"
    back = parse_row(line, len(vals))
    assert [type(v) for v in back[:3]] == [int, int, int] and back[0] == 10
    assert all(type(v) is float for v in back[3:])
    assert back[4] == 1e-07 and back[10] == 5e-324
    assert format_row(back) == line  # read back and written again: the same bytes
    assert parse_value("2.0") == 2.0 and type(parse_value("2.0")) is float
    with pytest.raises(ValueError):
        parse_row("1,2", 3)


def test_summary(tmp_path):
    p = write_summary(tmp_path / "summary.json", {
        "scenario": "ucs", "particles": np.int64(3000), "young_modulus": np.float64(3.9e10),
        "curve": np.arange(3.0), "flag": np.bool_(True), "peak": float("nan"),
        "nested": {"t": (1, 2), "p": tmp_path},
    })
    text = p.read_text()
    d = json.loads(text)
    assert "NaN" not in text
    assert d["particles"] == 3000 and d["young_modulus"] == 3.9e10 and d["curve"] == [0.0, 1.0, 2.0]
    assert d["flag"] is True and d["peak"] is None and d["nested"]["t"] == [1, 2]
    assert read_summary(p) == d
    with pytest.raises(TypeError):
        write_summary(p, {"x": object()})
    assert read_summary(p) == d  # failed write left it intact


def test_vtk_series(tmp_path):
    rng = np.random.default_rng(0)
    n, m = 7, 5
    x, r = rng.random((n, 3)), rng.random(n) * 0.1
    vel, sig = rng.random((n, 3)), rng.random((n, 3, 3))
    bi, bj = np.arange(m), np.arange(m) + 1
    s = VtkSeries(tmp_path, "ucs")
    for k in range(3):
        p = s.write_particles(k * 0.5, x, r, {"velocity": vel, "stress": sig, "id": np.arange(n),
                                               "fixed": np.zeros(n, bool)})
        q = s.write_bonds(k * 0.5, x, bi, bj, {"force": np.arange(m, dtype=float), "broken": np.ones(m, bool),
                                               "sigma": rng.random((m, 3, 3))})
    assert p.name == "ucs_particles_0002.vtu" and q.name == "ucs_bonds_0002.vtu"

    mp = meshio.read(p)
    np.testing.assert_allclose(mp.points, x)
    assert mp.cells[0].type == "vertex" and len(mp.cells[0].data) == n
    np.testing.assert_allclose(mp.point_data["radius"], r)
    np.testing.assert_allclose(mp.point_data["velocity"], vel)
    np.testing.assert_allclose(mp.point_data["stress"], sig.reshape(n, 9))
    assert set(mp.point_data) == {"radius", "velocity", "stress", "id", "fixed"}

    mb = meshio.read(q)
    assert mb.cells[0].type == "line"
    np.testing.assert_array_equal(mb.cells[0].data, np.stack([bi, bj], 1))
    np.testing.assert_allclose(mb.cell_data["force"][0], np.arange(m))
    assert mb.cell_data["sigma"][0].shape == (m, 9)

    for kind in ("particles", "bonds"):
        root = ET.parse(tmp_path / f"ucs_{kind}.pvd").getroot()
        ds = root.find("Collection").findall("DataSet")
        assert [float(d.get("timestep")) for d in ds] == [0.0, 0.5, 1.0]
        assert [d.get("file") for d in ds] == [f"ucs_{kind}_{k:04d}.vtu" for k in range(3)]
        assert all((tmp_path / d.get("file")).exists() for d in ds)
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".")]  # no temp files

    # an empty bond set still writes a valid frame
    e = s.write_bonds(2.0, x, [], [], {"force": np.zeros(0)})
    assert "NumberOfCells=\"0\"" in e.read_text()

    with pytest.raises(ValueError, match="first dimension"):
        s.write_particles(0.0, x, r, {"bad": np.zeros(n + 1)})
    with pytest.raises(ValueError, match="out of range"):
        s.write_bonds(0.0, x, [0], [n])
