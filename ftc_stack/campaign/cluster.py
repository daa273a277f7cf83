"""Campaigns beyond one machine: every scenario a task of a Dask distributed cluster.

`ftc campaign run FILE --dask local:N` starts a local cluster of N worker processes;
`--dask tcp://HOST:8786` uses a running one (`dask scheduler` on one machine, `dask worker
tcp://HOST:8786 --nthreads 1` on each of the others, every one with this project installed). A
task flies one whole scenario on a stack local to its worker (its own router, plant, FCC, detector
and ground station, in lockstep: the same numbers wherever it runs) and returns its result; the
client gathers them into the one report. The campaign file and the report folder must be at the
same path for every worker (a shared filesystem, or one machine).

Why Dask rather than Ray: pure Python and pip-installable here (no raylet or object-store
daemons, nothing to build), a local cluster of processes starts in seconds on two cores, and its
scheduler/worker commands are all a multi-host deployment needs; a scenario is a coarse task
(seconds to minutes), so Ray's low-latency task scheduling buys nothing.
"""

from __future__ import annotations

import dataclasses
import logging
import tempfile
import time
from pathlib import Path

from ftc_bus.errors import ConfigError
from ftc_stack.campaign import spec


def fly_scenario(campaign_path: str, index: int, out_dir: str, signing_key: str | None) -> dict:
    """On a worker: fly scenario `index` of the campaign on a local stack; its result (with the
    worker's address under "worker")."""
    from distributed import get_worker

    from ftc_stack.campaign.runner import Campaign
    campaign = spec.load(campaign_path)
    one = dataclasses.replace(campaign, scenarios=(campaign.scenarios[index],))
    with tempfile.TemporaryDirectory(prefix="ftc-worker-") as bus_dir:     # this worker's own router
        (result,) = Campaign(one, Path(out_dir), parallel=1, show_progress=False, signing_key=signing_key,
                             bus_dir=Path(bus_dir)).run()
    return {**result, "worker": get_worker().address}


def run(campaign: spec.Campaign, out_dir: Path, address: str, signing_key: str | None = None,
        echo=print) -> tuple[list[dict], int]:
    """Fly every scenario on the cluster at `address` ("local:N" starts one of N workers); the
    results in campaign order and how many workers flew them."""
    from distributed import as_completed
    logging.getLogger("distributed").setLevel(logging.WARNING)
    out_dir.mkdir(parents=True, exist_ok=True)
    client, cluster, address = _connect(address)
    try:
        workers = len(client.scheduler_info()["workers"])
        echo(f"ftc campaign: {len(campaign.scenarios)} scenarios on the Dask cluster at {address} "
             f"({workers} workers)")
        futures = {client.submit(fly_scenario, str(Path(campaign.path).resolve()), cs.index, str(out_dir.resolve()),
                                 signing_key, key=f"scenario-{cs.index}-{time.time_ns()}", pure=False): cs
                   for cs in campaign.scenarios}
        results = {}
        for future in as_completed(futures):
            cs = futures[future]
            results[cs.index] = future.result()
            echo(f"  {results[cs.index]['status']:<8} {cs.name} (worker {results[cs.index]['worker']})")
        return [results[cs.index] for cs in campaign.scenarios], workers
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def map_tasks(address: str, fn, items: list) -> list:
    """fn over the items as tasks of the Dask cluster at `address` ("local:N" starts one), results
    in item order: a study's flights spread like a campaign's scenarios (ftc_stack/tradeoff.py)."""
    logging.getLogger("distributed").setLevel(logging.WARNING)
    client, cluster, _address = _connect(address)
    try:
        return client.gather(client.map(fn, items, pure=False))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _connect(address: str):
    """A client of the scheduler at `address` ("local:N" first starts a local cluster of N workers),
    that local cluster (or None) and the scheduler's address. ConfigError when the address is
    malformed or the scheduler unreachable."""
    from distributed import Client, LocalCluster
    cluster = None
    try:
        if address.startswith("local:"):
            workers = int(address.split(":", 1)[1])
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            address = cluster.scheduler_address
        return Client(address), cluster, address
    except (OSError, TimeoutError, ValueError) as exc:
        if cluster is not None:
            cluster.close()
        raise ConfigError(f"the Dask cluster at {address}: {exc}") from exc
