"""python -m ftc_bus: compile the state bundle's kernels (state_bundle) into numba's on-disk cache
(scripts/setup.sh runs it) and report the time: a compile the first time, a load from the cache
after."""

import json
import time

t0 = time.perf_counter()
from ftc_bus import state_bundle  # noqa: E402

imported = time.perf_counter()
state_bundle.warm_up()
done = time.perf_counter()
print(json.dumps({"import_s": round(imported - t0, 3), "first_steps_s": round(done - imported, 3)}))
