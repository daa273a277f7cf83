"""python -m detector_service: compile the estimators' kernel (estimator_kernel) into numba's
on-disk cache (scripts/setup.sh runs it) and report the time: a compile the first time, a load from
the cache after. (The actuator monitor's servo models are the plant's kernel: python -m
plant_service.gtm.)"""

import json
import time

import numpy as np

t0 = time.perf_counter()
from detector_service.estimators import NormalizedGradientPredictor  # noqa: E402

imported = time.perf_counter()
predictor = NormalizedGradientPredictor(np.zeros((3, 2)), np.eye(3), 0.5, n_directions=1)
for _ in range(2):                          # the first sample starts the predictor, the second adapts
    predictor.step(np.zeros(2), np.ones(3), np.ones((2, 1)))
done = time.perf_counter()
print(json.dumps({"import_s": round(imported - t0, 3), "first_steps_s": round(done - imported, 3)}))
