"""
Reading a result file in pandas
===============================

Every run can be saved with :meth:`semiactive.SimulationResult.save` (atomically) as
``.h5``, ``.parquet`` or ``.csv`` (the csv with a ``.meta.json`` sidecar). Each file holds
the columns, their SI units and the run's metadata: the resolved configuration, the
metrics and the versions of the packages that made it. :func:`semiactive.io.read_table`
reads any of them back; parquet files are also plain pandas/pyarrow tables.
"""

# %%
import json
import tempfile
from pathlib import Path

import pandas as pd

from semiactive import simulate
from semiactive.io import read_table

r = simulate(
    vehicle="paper-sim",
    damper="paper",
    controller="skyhook",
    road="bump:height=0.05,length=2,speed=5",
    duration=4.0,
    seed=0,
)
folder = Path(tempfile.mkdtemp(prefix="semiactive-"))
for suffix in (".h5", ".parquet", ".csv"):
    r.save(folder / f"bump{suffix}")
print(sorted(p.name for p in folder.iterdir()))

# %%
# Read the HDF5 file: columns, units, metadata; then a DataFrame.
table = read_table(folder / "bump.h5")
print(table.units)
meta = table.metadata
print("kind:", meta["kind"], "| controller:", meta["config"]["controller"])
print("road:", json.dumps(meta["config"]["road"]))
print("versions:", meta["versions"])
df = table.to_pandas()
print(df.head())

# %%
# The parquet file is an ordinary table for pandas; units and metadata sit in its schema
# metadata under ``semiactive.*`` keys.
df_pq = pd.read_parquet(folder / "bump.parquet")
assert df_pq.equals(df)  # same columns, same values, bit for bit
import pyarrow.parquet as pq

schema_meta = pq.read_schema(folder / "bump.parquet").metadata
print(
    {
        k.decode(): v.decode()[:60] + "..."
        for k, v in schema_meta.items()
        if k.startswith(b"semiactive")
    }
)

# %%
# Plot straight from the DataFrame: the bump crossing.
import matplotlib.pyplot as plt

fig, ax = plt.subplots(2, 1, figsize=(7.5, 5), sharex=True, layout="constrained")
df.plot(x="t", y=["road", "body_disp", "wheel_disp"], ax=ax[0])
df.plot(x="t", y="body_acc", ax=ax[1], legend=False)
ax[0].set_ylabel("[m]")
ax[1].set(ylabel="body acc. [m/s²]", xlabel="time [s]")
plt.show()
print("peak body acceleration [m/s²]:", df.body_acc.abs().max())
