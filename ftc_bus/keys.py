"""Key expressions: ftc/<vehicle_id>/<producer>/<stream>; commands on ftc/<vehicle_id>/cmd/<target>.

The vehicle id is also the MAVLink system id of every message about that vehicle (1..254).
"""

ROOT = "ftc"
ALL = f"{ROOT}/**"


def _vid(vehicle_id: int) -> int:
    if not 1 <= int(vehicle_id) <= 254:
        raise ValueError(f"vehicle id must be 1..254 (it is the MAVLink system id), got {vehicle_id}")
    return int(vehicle_id)


def vehicle(vehicle_id: int) -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/**"


def state(vehicle_id: int) -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/plant/state"


def state_repeat(vehicle_id: int) -> str:
    """The state the plant waits on, repeated while the FCC does not answer (for a restarted FCC;
    nobody else listens, so the sample is not seen twice)."""
    return f"{ROOT}/{_vid(vehicle_id)}/plant/state_repeat"


def fcc_params(vehicle_id: int) -> str:
    """PARAM_VALUE answers of the FCC's parameter protocol (requests go to command(vid, "fcc"))."""
    return f"{ROOT}/{_vid(vehicle_id)}/fcc/params"


def run_status(vehicle_id: int) -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/plant/run"


def actuators(vehicle_id: int) -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/fcc/actuators"


def fcc_status(vehicle_id: int) -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/fcc/status"


def residuals(vehicle_id: int) -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/detector/residuals"


def identified_model(vehicle_id: int) -> str:
    """The damaged detector's identified model (Â, B̂, f̂0), once a second and on every decision."""
    return f"{ROOT}/{_vid(vehicle_id)}/detector/model"


def alerts(vehicle_id: int, producer: str = "detector") -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/{producer}/alerts"


def progress(vehicle_id: int, service: str) -> str:
    """Lockstep credit (FTC_SAMPLE_ACK) of a participant that must see every sample."""
    return f"{ROOT}/{_vid(vehicle_id)}/{service}/progress"


def heartbeat(vehicle_id: int, service: str) -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/{service}/heartbeat"


def command(vehicle_id: int, target: str) -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/cmd/{target}"


def command_ack(vehicle_id: int, target: str) -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/cmd/{target}/ack"


def liveliness(vehicle_id: int, service: str) -> str:
    return f"{ROOT}/{_vid(vehicle_id)}/alive/{service}"


def vehicle_of(key: str) -> int | None:
    """The vehicle id in a key expression under ftc/, or None if it has none."""
    parts = str(key).split("/")
    if len(parts) >= 2 and parts[0] == ROOT and parts[1].isdigit():
        return int(parts[1])
    return None
