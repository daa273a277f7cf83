"""python -m ftc_bus: compile the state bundle's kernels (state_bundle) into numba's on-disk cache
(scripts/setup.sh runs it) and report the time: a compile the first time, a load from the cache
after."""

import json
import time

t0 = time.perf_counter()
from ftc_bus import messages  # noqa: E402
from ftc_bus.codec import Codec  # noqa: E402

imported = time.perf_counter()
codec = Codec(1, messages.COMP_PLANT)
for servos, truth in (((), ()), ((0.0,) * len(messages.MONITORED_SERVOS), (0.0,) * len(messages.TRUTH_FIELDS))):
    state = messages.PlantState(0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, servo_deg=servos, truth=truth)
    messages.decode_state_payload(codec, messages.encode_state(codec, state))
messages.body_to_ned(0.0, 0.0, 0.0, (1.0, 0.0, 0.0))
messages.lat_lon_deg(0.0, 0.0)
done = time.perf_counter()
print(json.dumps({"import_s": round(imported - t0, 3), "first_steps_s": round(done - imported, 3)}))
