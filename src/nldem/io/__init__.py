"""Input/output: configuration (TOML <-> validated dict), atomic writers, history CSV,
summary JSON and VTK series. meshio is imported only when VTK files are written."""
from nldem.io.atomic import (
    atomic_open,
    atomic_path,
    atomic_savez,
    atomic_write_bytes,
    atomic_write_text,
    prepare_output_dir,
)
from nldem.io.config import Config, apply_overrides, dump_config, load_config, resolve_defaults
from nldem.io.history import HistoryWriter, read_history
from nldem.io.schema import SCHEMA, Field
from nldem.io.summary import read_summary, write_summary
from nldem.io.vtk import VtkSeries

__all__ = [
    "Config", "load_config", "apply_overrides", "dump_config", "resolve_defaults",
    "SCHEMA", "Field",
    "atomic_open", "atomic_path", "atomic_write_text", "atomic_write_bytes", "atomic_savez",
    "prepare_output_dir",
    "HistoryWriter", "read_history", "write_summary", "read_summary", "VtkSeries",
]
