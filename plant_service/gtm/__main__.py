"""python -m plant_service.gtm: compile the GTM kernel into numba's on-disk cache (scripts/setup.sh
runs it) and report what a process pays for it: the first call (compile, or load from the cache)
and the import. Run it twice to see the cached load."""

import json
import time


t0 = time.perf_counter()
from plant_service.faults import NO_FAULTS, ActiveFaults, Wind  # noqa: E402
from plant_service.gtm_plant import NonlinearGTM  # noqa: E402

imported = time.perf_counter()
for ideal in (True, False):          # every signature a flight uses: with and without wind, linearized
    plant = NonlinearGTM(0.02, ideal_actuators=ideal, dead_zone_deg=None if ideal else {"ELLOB": 0.1})
    x = plant.initial_state()
    for faults in (NO_FAULTS, ActiveFaults(damage_case=4, wind=Wind(sigma_u_ftps=1.0))):
        x = plant.step(x, plant.u_trim, faults)
    plant.operating_point()
done = time.perf_counter()
print(json.dumps({"import_s": round(imported - t0, 3), "trim_and_first_steps_s": round(done - imported, 3)}))
