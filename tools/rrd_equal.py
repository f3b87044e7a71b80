"""Are two .rrd recordings the same data? `python tools/rrd_equal.py A.rrd B.rrd` (exit 0 when they are).

`rerun rrd compare` (rerun-sdk 0.41) reports "Significant f64 difference: NaN vs NaN" for any column holding a
NaN, even when a file is compared with itself, so it cannot vouch for a recording of a diverged run (a diverged
run is NaN from its divergence on, by the project's convention). This compares the files chunk by chunk, in file
order: the entity paths, the component columns and their values bit for bit (NaN payloads included, nested lists
flattened); row ids, which rerun draws from the clock, are left out.
"""

from __future__ import annotations

import sys

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from rerun.chunk import RrdReader


def _columns(path: str) -> list[tuple[str, dict[str, pa.Array]]]:
    out = []
    for chunk in RrdReader(path).stream():
        rb = chunk.to_record_batch()
        out.append((chunk.entity_path, {f.name: rb.column(i) for i, f in enumerate(rb.schema) if "RowId" not in f.name}))
    return out


def _same(x: pa.Array, y: pa.Array) -> bool:
    if x.equals(y):
        return True
    if x.type != y.type or len(x) != len(y):
        return False
    while pa.types.is_list(x.type) or pa.types.is_large_list(x.type) or pa.types.is_fixed_size_list(x.type):
        if not pa.types.is_fixed_size_list(x.type) and not x.offsets.equals(y.offsets):
            return False
        x, y = pc.list_flatten(x), pc.list_flatten(y)
    if x.null_count != y.null_count or not pa.types.is_floating(x.type):
        return False
    a, b = x.to_numpy(zero_copy_only=False), y.to_numpy(zero_copy_only=False)
    return a.dtype == b.dtype and np.array_equal(a.view(f"u{a.itemsize}"), b.view(f"u{b.itemsize}"))


def differences(a: str, b: str) -> list[str]:
    """What differs between recordings ``a`` and ``b`` (empty: the same data)."""
    ca, cb = _columns(a), _columns(b)
    if len(ca) != len(cb):
        return [f"{len(ca)} chunks vs {len(cb)}"]
    out = []
    for k, ((ea, xa), (eb, xb)) in enumerate(zip(ca, cb)):
        if ea != eb or set(xa) != set(xb):
            out.append(f"chunk {k}: {ea} {sorted(xa)} vs {eb} {sorted(xb)}")
            continue
        out += [f"chunk {k}: {ea} {name}" for name in xa if not _same(xa[name], xb[name])]
    return out


if __name__ == "__main__":
    found = differences(sys.argv[1], sys.argv[2])
    print("\n".join(found) if found else "same data")
    sys.exit(1 if found else 0)
