"""`ftc campaign run FILE` and `ftc campaign check FILE`. Exit codes: 0 every expectation met,
1 an expectation failed or a scenario could not be flown, 2 a bad campaign file or argument (a
ConfigError, printed by ftc_stack.cli), 130 interrupted."""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path

from ftc_stack import provenance
from ftc_stack.campaign import report, spec


def main(args) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s campaign %(levelname)-7s %(message)s")
    if args.campaign_command == "run-all":
        from ftc_stack.campaign import publish
        if args.parallel is not None and args.parallel < 1:
            print(f"ftc campaign: --parallel must be >= 1, got {args.parallel}", file=sys.stderr)
            return 2
        names = [n.strip() for n in args.only.split(",") if n.strip()] if args.only else None
        return publish.run_all(names, args.parallel, args.publish, echo=lambda line: print(line, flush=True))
    try:
        campaign = spec.load(args.file)
    except spec.CampaignError as exc:
        print(f"ftc campaign: {exc}", file=sys.stderr)
        return 2
    if getattr(args, "parallel", None) is not None and args.parallel < 1:
        print(f"ftc campaign: --parallel must be >= 1, got {args.parallel}", file=sys.stderr)
        return 2
    if args.campaign_command == "check":
        print(f"{campaign.path}: campaign {campaign.name!r}, {len(campaign.scenarios)} scenarios, "
              f"{campaign.parallel} at a time")
        for cs in campaign.scenarios:
            sc = cs.scenario
            print(f"  {cs.index:3d} {cs.name:<48} {sc.model:<6} T={sc.period_s:g} s  {sc.duration_s:g} s  "
                  f"{len(sc.damage) + len(sc.faults)} faults  {len(cs.expectations)} expectations")
        return 0
    from ftc_stack.campaign.report import slug
    from ftc_stack.campaign.runner import Campaign

    out = (Path(args.out) if args.out
           else Path("runs") / f"campaign-{slug(campaign.name)}-{time.strftime('%Y%m%d-%H%M%S')}")
    if args.signing_key:
        from ftc_bus import signing
        try:
            signing.load_key(args.signing_key)
        except signing.SigningKeyError as exc:
            print(f"ftc campaign: {exc}", file=sys.stderr)
            return 2
    start = time.monotonic()
    if args.dask:
        from ftc_stack.campaign import cluster
        if args.dask.startswith("local:") and not args.dask[6:].isdigit() or args.dask == "local:0":
            print(f"ftc campaign: --dask: expected local:N (N >= 1) or a scheduler address, got {args.dask!r}",
                  file=sys.stderr)
            return 2
        results, parallel = cluster.run(campaign, out, args.dask, args.signing_key,   # ConfigError: unreachable
                                        echo=lambda line: print(line, flush=True))
        interrupted = False
    else:
        runner = Campaign(campaign, out, args.parallel, args.bus_config, show_progress=not args.no_progress,
                          signing_key=args.signing_key)
        print(f"ftc campaign: {len(campaign.scenarios)} scenarios from {campaign.path}, {runner.parallel} at a "
              f"time; report in {out}/", flush=True)
        results = runner.run()
        parallel, interrupted = runner.parallel, runner.interrupted
    made = provenance.made_by(" ".join(["ftc", *sys.argv[1:]]))
    rep = report.write(out, campaign, results, time.monotonic() - start, parallel, interrupted, made)
    print("\n" + "\n".join(report.summary_rows(results)))
    failed = [(r["name"], e["name"], e["expected"], e["actual"]) for r in results
              for e in r.get("expectations", []) if not e["passed"]]
    for name, exp, want, got in failed:
        print(f"FAILED  {name}: {exp} (expected {want!r}, measured {got!r})")
    for r in results:
        if r.get("error"):
            print(f"ERROR   {r['name']}: {r['error']}")
    c = rep["counts"]
    print(f"\n{c['passed']}/{len(results)} scenarios passed in {rep['timing']['wall_s']:.1f} s; "
          f"report: {out / 'report.md'}")
    if interrupted:
        return 130
    return 0 if rep["passed"] else 1
