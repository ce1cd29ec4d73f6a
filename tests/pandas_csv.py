"""The project CSV writer as it was before issue 18 (pandas' ``to_csv``): the tests' oracle for byte identity
and the benchmark's named peer (benchmarks/bench_io.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from imuvib.conventions import COLUMNS, UNITS
from imuvib.formats.project_csv import MAGIC
from imuvib.schema import jsonable

__all__ = ["write_pandas_csv"]


def write_pandas_csv(df: pd.DataFrame, path) -> Path:
    """Write ``df`` as the project CSV with pandas' ``to_csv`` and return ``path``."""
    cols = [c for c in COLUMNS if c in df.columns]
    attrs = {k: v for k, v in df.attrs.items() if k != "gaps"}
    header = f"{MAGIC}\n# attrs: {json.dumps(jsonable(attrs), sort_keys=True)}\n"
    names = ["t [s]"] + [f"{c} [{UNITS[c]}]" for c in cols]
    body = pd.DataFrame(df[cols].to_numpy(float), columns=names[1:])
    body.insert(0, names[0], np.asarray(df.index, float))
    with open(path, "w", newline="") as fh:
        fh.write(header)
        body.to_csv(fh, index=False, lineterminator="\n")
    return Path(path)
