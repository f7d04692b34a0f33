"""Sweeps over parameters and seeds: the grid, the row of one run, the Parquet store, the
Dask engine and the maps (basin fractions per label, per parameter point)."""
from .grid import SweepSpec, griddable_fields, parse_axis, parse_grid_option, parse_seeds
from .rows import SCHEMA, run_key, run_one
from .store import SweepStore, read_sweep

__all__ = ["SweepSpec", "griddable_fields", "parse_axis", "parse_grid_option", "parse_seeds",
           "SCHEMA", "run_key", "run_one", "SweepStore", "read_sweep"]
