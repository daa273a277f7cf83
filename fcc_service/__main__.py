"""python -m fcc_service: compile the laws' kernels (the discrete MRAC's mrac_kernel, the
continuous-time laws' law_kernels) into numba's on-disk cache (scripts/setup.sh runs it) and report
the time: a compile the first time, a load from the cache after. The laws are stepped once on a
small stable, minimum-phase plant of their own (numba compiles for the argument types, not sizes)."""

import json
import time
from types import SimpleNamespace

import numpy as np

t0 = time.perf_counter()
from fcc_service import ct_mrac, inverse_mrac, mrac, piecewise_mrac, sensor_mrac  # noqa: E402
import control  # noqa: E402

imported = time.perf_counter()
model = SimpleNamespace(A=np.array([[-0.5, 0.1, 0.3, 0.0], [0.0, -0.8, 0.2, 0.4], [0.1, 0.0, -1.0, 0.0],
                                    [0.0, 0.2, 0.1, -0.6]]),
                        B=np.array([[1.0, 0.0], [0.0, 1.0], [0.2, 0.0], [0.0, 0.3]]))
C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
signs = ct_mrac.check(model.A, model.B, C).minor_signs
sampled = control.c2d(control.ss(model.A, model.B, C, 0), 0.02)            # zero-order hold
for config in (mrac.MracConfig(), mrac.MracConfig(sigma0=1e-4, projection_radius=10.0)):
    law = mrac.DiscreteMRAC(sampled.A, sampled.B, C, signs, config, held_rows=(0,))
    law.step(np.zeros(model.A.shape[0]), np.zeros(C.shape[0]))
for feedback in ct_mrac.FEEDBACKS:
    continuous = ct_mrac.ContinuousMRAC(model.A, model.B, C, 0.02, signs,
                                        ct_mrac.ContinuousMracConfig(feedback=feedback))
    continuous.step(np.zeros(model.A.shape[0]), np.zeros(C.shape[0]))
names = tuple(f"x{i}" for i in range(model.A.shape[0]))
sensor_mrac.SensorCompensatingMRAC(model.A, model.B, C, 0.02, names).step(np.zeros(model.A.shape[0]),
                                                                         np.zeros(C.shape[0]))
inverse_mrac.InverseCompensatingMRAC(model.A, model.B, C, 0.02).step(np.zeros(model.A.shape[0]),
                                                                     np.full(C.shape[0], 0.01))
piecewise_mrac.PiecewiseMRAC([(model.A, model.B)], C, 0.02).step(np.zeros(model.A.shape[0]), np.zeros(C.shape[0]))
done = time.perf_counter()
print(json.dumps({"import_s": round(imported - t0, 3), "first_steps_s": round(done - imported, 3)}))
