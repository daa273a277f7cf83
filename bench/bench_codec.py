"""Cost of the state bundle through the codec: encode_state and decode_state_payload (the plant's
and every consumer's share of a sample), beside the decode through message objects (codec.decode +
decode_state, the path of a payload off the fast path) and pymavlink's own pack and decode of the
same frames in the same run.

    .venv/bin/python bench/bench_codec.py [--quick]

The bundle is ODOMETRY + HIL_STATE_QUATERNION + ACTUATOR_OUTPUT_STATUS (8 servos) + SIM_STATE.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ftc_bus import messages  # noqa: E402
from ftc_bus.codec import Codec  # noqa: E402
from ftc_bus.messages import PlantState  # noqa: E402

from timing import summary_us, report  # noqa: E402  (bench/timing.py)

STATE = PlantState(time_usec=1_240_000, u_b_ftps=151.2, v_b_ftps=-0.8, w_b_ftps=7.7, p_radps=0.01,
                   q_radps=-0.02, r_radps=0.003, phi_rad=-0.05, theta_rad=0.081, psi_rad=-0.12,
                   north_ft=1234.5, east_ft=-22.0, down_ft=-3.0, airspeed_ftps=151.4, altitude_ft=803.0,
                   elevator_deg=-3.25, aileron_deg=1.5, rudder_deg=7.0, throttle_frac=0.55,
                   servo_deg=tuple(float(k) for k in range(len(messages.MONITORED_SERVOS))),
                   truth=(-0.05, 0.081, -0.12, 0.01, -0.02, 0.003))


def timed(call, samples: int) -> dict:
    times = []
    for _ in range(samples):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return summary_us(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks that the benchmark runs")
    parser.add_argument("--out", type=Path, help="also write the result here, with the command and commit that made it")
    args = parser.parse_args()
    samples = 200 if args.quick else 20000
    plant, consumer = Codec(1, messages.COMP_PLANT), Codec(2, messages.COMP_FCC)
    payload = messages.encode_state(plant, STATE)
    mav = plant.mav_module.MAVLink(None, srcSystem=1, srcComponent=messages.COMP_PLANT)
    frames, pos = [], 0
    while pos < len(payload):
        frames.append(bytearray(payload[pos:pos + 12 + payload[pos + 1]]))
        pos += 12 + payload[pos + 1]
    decoded = [mav.decode(bytearray(f)) for f in frames]
    result = {
        "encode_state": timed(lambda: messages.encode_state(plant, STATE), samples),
        "decode_state_payload": timed(lambda: messages.decode_state_payload(consumer, payload), samples),
        "decode + decode_state (message objects)": timed(lambda: messages.decode_state(consumer.decode(payload)),
                                                          samples),
        "pymavlink pack of the same messages": timed(lambda: [m.pack(mav) for m in decoded], samples),
        "pymavlink decode of the same frames": timed(lambda: [mav.decode(bytearray(f)) for f in frames], samples),
        "bundle_bytes": len(payload)}
    result["encode + decode median_us"] = (result["encode_state"]["median_us"]
                                           + result["decode_state_payload"]["median_us"])
    report(result, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
