"""The dataset contract: the interface between every stage (see README, "Dataset contract"); its column names
are :mod:`pine.schema`'s."""

from pine.data.dataset import (
    DatasetError,
    check_time_axis,
    chronological_split,
    forces_of,
    has_forces,
    numeric_column,
    read_dataset,
    sample_interval,
    validate_dataset,
    write_dataset,
)

__all__ = [
    "DatasetError",
    "forces_of",
    "has_forces",
    "read_dataset",
    "write_dataset",
    "validate_dataset",
    "chronological_split",
    "numeric_column",
    "check_time_axis",
    "sample_interval",
]
