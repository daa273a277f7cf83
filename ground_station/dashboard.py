"""The Rerun dashboard: the blueprint the ground station sends, the aircraft drawn in 3D, and the
viewer modes on one code path.

Modes (`ftc ground --viewer MODE`): `record` writes flight.rrd only; `spawn` also starts a native
viewer and streams to it; `connect` streams to a viewer already running (--connect URL); `web`
also serves the web viewer on localhost (gRPC server + HTTP). Every mode records the same stream
to flight.rrd, with the blueprint in it, so what was watched live can be opened again.

Entity paths per vehicle (vehicle/<vid>/...): outputs/, attitude/, truth/ (the simulator's, beside
the sensors'), surfaces/, tracking/, fcc/, detector/ (time series, recorder.py), alerts (text log), pose/ (the
aircraft's attitude: shape and body axes turned by Transform3D, at the origin) and path (the positions flown,
NED in ft). Timelines:
sim_time (the bus's sample time) and wall_time (when the ground station received it).
"""

from __future__ import annotations

from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

APPLICATION_ID = "ftc-stack"
# A simple outline of the GTM T2 (5.5 % scale transport, body axes x forward, y right, z down, ft):
# fuselage, wing, horizontal tail, fin.
AIRCRAFT_OUTLINE_FT = (
    [[4.2, 0.0, 0.0], [-4.0, 0.0, 0.0]],
    [[0.6, 0.0, 0.0], [-1.0, 3.4, 0.1], [-1.6, 3.4, 0.1], [-0.6, 0.0, 0.0], [-1.6, -3.4, 0.1], [-1.0, -3.4, 0.1],
     [0.6, 0.0, 0.0]],
    [[-3.0, 0.0, 0.0], [-3.8, 1.4, 0.0], [-4.1, 1.4, 0.0], [-4.0, 0.0, 0.0], [-4.1, -1.4, 0.0], [-3.8, -1.4, 0.0],
     [-3.0, 0.0, 0.0]],
    [[-3.0, 0.0, 0.0], [-4.0, 0.0, -1.5], [-4.3, 0.0, -1.5], [-4.0, 0.0, 0.0]],
)
BODY_AXIS_FT = 2.5
MODES = ("record", "spawn", "connect", "web")


def vehicle_view(vid: int) -> rrb.Container:
    """One vehicle's dashboard: attitude and path in 3D, alerts, and the time series."""
    v = f"/vehicle/{vid}"

    def series(name: str, *entities: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin=v, contents=[f"{v}/{e}" for e in entities])

    return rrb.Horizontal(
        rrb.Vertical(
            rrb.Spatial3DView(name=f"{vid}: attitude", origin=f"{v}/pose"),
            rrb.Spatial3DView(name=f"{vid}: path flown (NED, ft)", origin=f"{v}/path"),
            rrb.TextLogView(name=f"{vid}: alerts", origin=f"{v}/alerts"),
            row_shares=[2, 2, 1]),
        rrb.Grid(
            series(f"{vid}: θ measured, true and reference [deg]", "outputs/theta_deg", "truth/theta_deg",
                   "outputs/theta_ref_deg"),
            series(f"{vid}: ψ measured, true and reference [deg]", "outputs/psi_deg", "truth/psi_deg",
                   "outputs/psi_ref_deg"),
            series(f"{vid}: φ measured, true, reference; heading loop's share of it [deg]", "attitude/phi_deg",
                   "truth/phi_deg", "outputs/phi_ref_deg", "fcc/bank_from_heading_deg"),
            series(f"{vid}: airspeed [ft/s]", "airspeed_ftps"),
            series(f"{vid}: surfaces [deg] and throttle", "surfaces/**"),
            series(f"{vid}: tracking errors [deg]", "tracking/**"),
            series(f"{vid}: detector statistics and thresholds", "detector/**"),
            series(f"{vid}: adaptive parameter norms", "fcc/theta_norm", "fcc/psi_norm", "fcc/epsilon_over_m"),
            grid_columns=2),
        column_shares=[2, 3], name=f"vehicle {vid}")


def blueprint(vehicle_ids) -> rrb.Blueprint:
    views = [vehicle_view(v) for v in vehicle_ids]
    return rrb.Blueprint(rrb.Tabs(*views) if len(views) > 1 else views[0],
                         rrb.TimePanel(expanded=True, timeline="sim_time", play_state="following"),
                         collapse_panels=False)


def log_static_scene(stream: rr.RecordingStream, vid: int) -> None:
    """The aircraft shape and body axes (turned by the per-sample pose), and the frames' axes."""
    v = f"vehicle/{vid}"
    for root in (f"{v}/pose", f"{v}/path"):
        stream.log(root, rr.ViewCoordinates.FRD, static=True)       # x north/forward, y east/right, z down
    stream.log(f"{v}/pose/aircraft/outline", rr.LineStrips3D(AIRCRAFT_OUTLINE_FT, colors=[[230, 230, 230]]),
               static=True)
    stream.log(f"{v}/pose/aircraft/body_axes", rr.Arrows3D(
        vectors=[[BODY_AXIS_FT, 0, 0], [0, BODY_AXIS_FT, 0], [0, 0, BODY_AXIS_FT]],
        colors=[[230, 60, 60], [60, 200, 60], [70, 110, 240]], labels=["x_b", "y_b", "z_b"]), static=True)


def open_stream(mode: str, rrd_path: str | Path, vehicle_ids, connect_url: str | None = None,
                web_port: int = 9090, grpc_port: int = 9876) -> tuple[rr.RecordingStream, str | None]:
    """The recording stream for `mode` (always also recording to rrd_path, blueprint included), and
    the URL to open for the web mode (None otherwise). ValueError for an unknown mode."""
    if mode not in MODES:
        raise ValueError(f"viewer mode must be one of {MODES}, got {mode!r}")
    if mode == "connect" and not connect_url:
        raise ValueError("viewer mode 'connect' needs --connect URL (e.g. rerun+http://127.0.0.1:9876/proxy)")
    stream = rr.RecordingStream(APPLICATION_ID)
    bp = blueprint(vehicle_ids)
    sinks = [rr.FileSink(str(rrd_path))]
    url = None
    if mode == "spawn":
        rr.spawn(port=grpc_port, connect=False)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{grpc_port}/proxy"))
    elif mode == "connect":
        sinks.append(rr.GrpcSink(connect_url))
    elif mode == "web":
        sinks.append(rr.GrpcServerSink(bind_ip="127.0.0.1", port=grpc_port))
    stream.set_sinks(*sinks, default_blueprint=bp)
    if mode == "web":
        grpc_url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=grpc_url)
        url = f"http://127.0.0.1:{web_port}/?url={grpc_url}"
    for vid in vehicle_ids:
        log_static_scene(stream, vid)
    return stream, url
