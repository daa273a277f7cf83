"""The campaign report: report.json (every metric and expectation), report.md (summary table,
controller comparison, per-scenario plots) and one PNG per scenario (and per compared pair).

report.json separates what a run measured (`metrics`, `expectations`: deterministic, equal for the
same file and seed) from how the run went on this machine (`run`: vehicle id, wall time).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from ftc_stack.campaign import spec

STATUS_ORDER = ("passed", "failed", "error", "interrupted", "not run")


def _clean(value):
    """JSON without NaN/inf (strict readers reject them): non-finite numbers as strings."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else str(float(value))
    if isinstance(value, np.integer):
        return int(value)
    return value


def _fmt(value, digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return f"{value:.{digits}g}" if isinstance(value, float) else str(value)
    return str(value)


def _worst(d):
    values = [v for v in (d or {}).values() if isinstance(v, (int, float))]
    return max(values) if values else None


def write(out_dir: Path, campaign: spec.Campaign, results: list[dict], wall_s: float, parallel: int,
          interrupted: bool, made: dict | None = None) -> dict:
    """made: the command, commit and date that made the report (ftc_stack.provenance.made_by)."""
    out_dir = Path(out_dir)
    counts = {s: sum(r["status"] == s for r in results) for s in STATUS_ORDER}
    report = {"campaign": campaign.name, "description": campaign.description, "file": campaign.path,
              "made": made or {},
              "counts": counts, "passed": counts["passed"] == len(results), "interrupted": interrupted,
              "timing": {"wall_s": wall_s, "parallel": parallel,
                         "scenario_wall_s_sum": sum(r.get("run", {}).get("wall_s", 0.0) for r in results)},
              "scenarios": results}
    pairs = _pairs(results)
    report["comparison"] = {
        entry: {"rms_after_fault_ratio_adaptive_over_fixed": ratio_after_fault(a["metrics"], f["metrics"]),
                "rms_after_fault_ratio_error_vector": vector_ratio_after_fault(a["metrics"], f["metrics"])}
        for entry, (a, f) in pairs.items()}
    report["controllers"] = controller_table(results)
    (out_dir / "report.json").write_text(json.dumps(_clean(report), indent=1, allow_nan=False))
    for r in results:
        if "metrics" in r:
            plot_scenario(out_dir / r["dir"], r)
    for entry, (a, f) in pairs.items():
        plot_comparison(out_dir, entry, a, f)
    (out_dir / "report.md").write_text(_markdown(report, pairs))
    return report


def _pairs(results: list[dict]) -> dict[str, tuple[dict, dict]]:
    """Scenarios flown by both controllers, by entry name."""
    by_entry: dict[str, dict[str, dict]] = {}
    for r in results:
        by_entry.setdefault(r["entry"], {})[r["controller"]] = r
    return {e: (c["adaptive"], c["fixed"]) for e, c in by_entry.items()
            if {"adaptive", "fixed"} <= set(c) and all("metrics" in r for r in c.values())}


def controller_table(results: list[dict]) -> dict[str, dict[str, dict]]:
    """For entries flown by more than the adaptive/fixed pair (FCC variants): per controller, the
    post-fault and last-60-s RMS per output (the FCC's own error, and the true outputs' when the
    flight has the simulator's truth), the peak bank and surface, and the post-fault ratios to the
    fixed-gain baseline (worst output)."""
    by_entry: dict[str, dict[str, dict]] = {}
    for r in results:
        by_entry.setdefault(r["entry"], {})[r["controller"]] = r
    table = {}
    for entry, runs in by_entry.items():
        if set(runs) <= {"adaptive", "fixed"}:
            continue
        fixed = runs.get("fixed", {}).get("metrics")
        table[entry] = {c: {"status": r["status"], **({} if "metrics" not in r else {
            "rms_after_fault_deg": r["metrics"]["tracking_rms_after_fault_deg"],
            "rms_last_60s_deg": r["metrics"].get("tracking_rms_last_60s_deg"),
            "max_bank_deg": r["metrics"]["max_bank_deg"],
            "max_surface_deflection_deg": _worst(r["metrics"]["max_surface_deflection_deg"]),
            "ratio_after_fault_over_fixed": ratio_after_fault(r["metrics"], fixed) if fixed and c != "fixed" else None,
            "true_rms_after_fault_deg": r["metrics"].get("true_tracking_rms_after_fault_deg"),
            "true_rms_last_60s_deg": r["metrics"].get("true_tracking_rms_last_60s_deg"),
            "true_ratio_after_fault_over_fixed":
                ratio_after_fault(r["metrics"], fixed, "true_tracking_rms_after_fault_deg")
                if fixed and c != "fixed" else None})}
            for c, r in runs.items()}
    return table


def _per_output(values: dict) -> str:
    """θ / ψ (/ φ for a three-channel FCC) values of a per-output metric."""
    return " / ".join(_fmt(values.get(name)) for name in ("theta", "psi", "phi") if name in values)


def ratio_after_fault(adaptive: dict, fixed: dict, key: str = "tracking_rms_after_fault_deg") -> float | None:
    """Worst over outputs of RMS e after the fault, adaptive / fixed-gain (< 1: adaptation helps);
    key "true_tracking_rms_after_fault_deg" compares the true outputs' errors."""
    ra, rf = adaptive.get(key) or {}, fixed.get(key) or {}
    ratios = [ra[k] / rf[k] for k in ra if ra.get(k) is not None and rf.get(k)]
    return max(ratios) if ratios else None


def vector_ratio_after_fault(adaptive: dict, fixed: dict) -> float | None:
    """RMS of the whole error vector after the fault (all outputs together), adaptive / fixed-gain."""
    ra, rf = adaptive["tracking_rms_after_fault_deg"], fixed["tracking_rms_after_fault_deg"]
    keys = [k for k in ra if ra.get(k) is not None and rf.get(k) is not None]
    den = sum(rf[k] ** 2 for k in keys)
    return (sum(ra[k] ** 2 for k in keys) / den) ** 0.5 if keys and den > 0 else None


def summary_rows(results: list[dict]) -> list[str]:
    head = ("| # | scenario | status | finished | RMS e after fault θ / ψ (/ φ) [deg] | peak surface Δ [deg] "
            "| peak φ [deg] | detection delay [s] | isolated (delay [s]) | false alarms | failed expectations |")
    rows = [head, "|" + "|".join(["---"] * 11) + "|"]
    for r in results:
        m = r.get("metrics", {})
        rms = m.get("tracking_rms_after_fault_deg", {})
        failed = [e["name"] for e in r.get("expectations", []) if not e["passed"]]
        rows.append(f"| {r['index']} | {r['name']} | {r['status']} | {_fmt(m.get('finished'))} "
                    f"| {_per_output(rms)} "
                    f"| {_fmt(_worst(m.get('max_surface_deflection_deg')))} | {_fmt(m.get('max_bank_deg'))} "
                    f"| {_fmt(m.get('detection_delay_s'))} | {_isolation(m)} | {_fmt(m.get('false_alarms'))} "
                    f"| {', '.join(failed) or ('–' if not r.get('error') else r['error'])} |")
    return rows


def _isolation(m: dict) -> str:
    if not m.get("isolated"):
        return "–"
    delay = m.get("isolation_delay_s")
    return m["isolated"] + ("" if delay is None else f" ({_fmt(delay)})")


def control_rows(results: list[dict]) -> list[str]:
    """Per scenario: tracking RMS before / after the fault, peak transient after it, peak bank,
    surface rates and total variation per second of each command (θ / ψ (/ φ); elevator / aileron
    / rudder)."""
    head = ("| # | scenario | RMS e before fault [deg] | RMS e after fault [deg] | peak e after fault [deg] "
            "| peak φ [deg] | peak surface rate [deg/s] e / a / r | RMS surface rate [deg/s] "
            "| TV per s [deg/s] | airspeed dev. [kt] |")
    rows = [head, "|" + "|".join(["---"] * 10) + "|"]
    for r in results:
        m = r.get("metrics")
        if not m:
            continue
        def surfaces(key: str, m: dict = m) -> str:
            return " / ".join(_fmt(m.get(key, {}).get(n), 2) for n in ("elevator", "aileron", "rudder"))
        rows.append(f"| {r['index']} | {r['name']} | {_per_output(m.get('tracking_rms_before_fault_deg', {}))} "
                    f"| {_per_output(m.get('tracking_rms_after_fault_deg', {}))} "
                    f"| {_per_output(m.get('peak_transient_after_fault_deg', {}))} | {_fmt(m.get('max_bank_deg'))} "
                    f"| {surfaces('peak_surface_rate_degps')} | {surfaces('rms_surface_rate_degps')} "
                    f"| {surfaces('command_tv_per_s_deg')} | {_fmt(m.get('max_airspeed_deviation_kts'))} |")
    return rows


def _markdown(report: dict, pairs: dict) -> str:
    results = report["scenarios"]
    c = report["counts"]
    t = report["timing"]
    made = report.get("made") or {}
    lines = [f"# Campaign report: {report['campaign']}", "", report["description"] or "", "",
             *([f"Made by `{made['command']}` at commit {made['commit'] or '(none)'} on {made['date']}.", ""]
               if made else []),
             f"File `{report['file']}`: {len(results)} scenarios — " + ", ".join(f"{n} {s}" for s, n in c.items() if n)
             + f". Wall time {t['wall_s']:.1f} s with {t['parallel']} at a time "
               f"(sum of scenario wall times {t['scenario_wall_s_sum']:.1f} s)."
             + (" **Interrupted**: the remaining scenarios were not flown." if report["interrupted"] else ""),
             "", "## Summary", "", *summary_rows(results), "",
             "## Control metrics", "", *control_rows(results), ""]
    if pairs:
        lines += ["## Adaptive vs fixed-gain", "",
                  "| scenario | RMS e after fault θ / ψ (/ φ) [deg], adaptive | fixed "
                  "| ratio adaptive/fixed: worst output, error vector "
                  "| peak surface Δ [deg], adaptive | fixed | peak φ [deg], adaptive | fixed |",
                  "|" + "|".join(["---"] * 8) + "|"]
        for entry, (a, f) in pairs.items():
            ra, rf = (r["metrics"]["tracking_rms_after_fault_deg"] for r in (a, f))
            lines.append(f"| {entry} | {_per_output(ra)} | {_per_output(rf)} "
                         f"| {_fmt(ratio_after_fault(a['metrics'], f['metrics']))}, "
                         f"{_fmt(vector_ratio_after_fault(a['metrics'], f['metrics']))} "
                         f"| {_fmt(_worst(a['metrics']['max_surface_deflection_deg']))} "
                         f"| {_fmt(_worst(f['metrics']['max_surface_deflection_deg']))} "
                         f"| {_fmt(a['metrics']['max_bank_deg'])} | {_fmt(f['metrics']['max_bank_deg'])} |")
        lines.append("")
        for entry in pairs:
            lines += [f"![{entry}: adaptive vs fixed](compare-{slug(entry)}.png)", ""]
    if report["controllers"]:
        lines += ["## Controllers compared", "",
                  "FCC's error e = measured y − ym; true e = the simulator's true y − ym (they differ under a "
                  "sensor fault).", "",
                  "| scenario | controller | status | RMS e after fault θ / ψ (/ φ) [deg] | RMS last 60 s [deg] "
                  "| ratio to fixed (worst output) | RMS true e after fault [deg] | RMS true e last 60 s [deg] "
                  "| true ratio to fixed | peak φ [deg] | peak surface Δ [deg] |",
                  "|" + "|".join(["---"] * 11) + "|"]
        for entry, runs in report["controllers"].items():
            for c, m in runs.items():
                lines.append(f"| {entry} | {c} | {m['status']} | {_per_output(m.get('rms_after_fault_deg') or {})} "
                             f"| {_per_output(m.get('rms_last_60s_deg') or {})} "
                             f"| {_fmt(m.get('ratio_after_fault_over_fixed'))} "
                             f"| {_per_output(m.get('true_rms_after_fault_deg') or {})} "
                             f"| {_per_output(m.get('true_rms_last_60s_deg') or {})} "
                             f"| {_fmt(m.get('true_ratio_after_fault_over_fixed'))} | {_fmt(m.get('max_bank_deg'))} "
                             f"| {_fmt(m.get('max_surface_deflection_deg'))} |")
        lines.append("")
    lines += ["## Scenarios", ""]
    for r in results:
        lines += [f"### {r['index']}. {r['name']} — {r['status']}", ""]
        if r.get("description"):
            lines += [r["description"], ""]
        if r.get("error"):
            lines += [f"Error: {r['error']}", ""]
        for inj in r.get("injections", []):
            lines.append(f"- t = {inj['time_s']:.2f} s: {inj['what']} (command {inj['command']}, "
                         f"result {inj['result']})")
        if r.get("expectations"):
            lines += ["", "| expectation | expected | measured | |", "|---|---|---|---|"]
            for e in r["expectations"]:
                lines.append(f"| {e['name']} | {_fmt(e['expected'])} | {_fmt(e['actual'])} "
                             f"| {'pass' if e['passed'] else '**FAIL**'} |")
        if "metrics" in r:
            lines += ["", f"![{r['name']}]({r['dir']}/plot.png)", "",
                      f"Rerun recording: `{r['dir']}/flight.rrd`"]
        lines.append("")
    return "\n".join(lines)


def slug(text: str) -> str:
    """A file-name-safe form of a scenario name."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")[:60] or "scenario"


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend (no display needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _load_telemetry(run_dir: Path) -> dict:
    with np.load(run_dir / "telemetry.npz") as npz:
        return {k: npz[k] for k in npz.files}


def _marks(ax, r: dict) -> None:
    for inj in r.get("injections", []):
        ax.axvline(inj["time_s"], color="tab:red", ls="--", lw=0.8)
    if r["metrics"].get("detection_time_s") is not None:
        ax.axvline(r["metrics"]["detection_time_s"], color="tab:orange", ls=":", lw=1.2)


def plot_scenario(run_dir: Path, r: dict) -> None:
    """Outputs vs reference, surfaces, detector statistics with thresholds; fault onsets (red
    dashed) and the detection time (orange dotted) marked."""
    plt = _pyplot()
    tel = _load_telemetry(run_dir)
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    for ax, (y, ref, label) in zip(axes[:2], (("outputs/theta_deg", "outputs/theta_ref_deg", "θ [deg]"),
                                              ("outputs/psi_deg", "outputs/psi_ref_deg", "ψ [deg]"))):
        for key, style, name in ((y, "-", "measured"), (ref, "--", "reference")):
            if f"{key}/t" in tel:
                ax.plot(tel[f"{key}/t"], tel[f"{key}/v"], style, lw=1, label=name)
        ax.set_ylabel(label)
        ax.legend(loc="upper right", fontsize=8)
    for key in ("surfaces/elevator_deg", "surfaces/aileron_deg", "surfaces/rudder_deg", "attitude/phi_deg"):
        if f"{key}/t" in tel:
            axes[2].plot(tel[f"{key}/t"], tel[f"{key}/v"], lw=1, label=key.split("/")[-1])
    axes[2].set_ylabel("surfaces, φ [deg]")
    axes[2].legend(loc="upper right", fontsize=8)
    for key, style in (("healthy_statistic", "-"), ("damaged_statistic", "-"), ("healthy_threshold", "--"),
                       ("damaged_threshold", "--")):
        full = f"detector/{key}"
        if f"{full}/t" in tel and np.any(tel[f"{full}/v"] > 0):
            axes[3].semilogy(tel[f"{full}/t"], np.maximum(tel[f"{full}/v"], 1e-12), style, lw=1, label=key)
    axes[3].set_ylabel("detector statistic")
    axes[3].legend(loc="upper right", fontsize=8)
    axes[3].set_xlabel("sim time [s]")
    for ax in axes:
        _marks(ax, r)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{r['name']} — {r['status']}")
    fig.tight_layout()
    fig.savefig(run_dir / "plot.png", dpi=80)
    plt.close(fig)


def plot_comparison(out_dir: Path, entry: str, adaptive: dict, fixed: dict) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for r, color in ((adaptive, "tab:blue"), (fixed, "tab:gray")):
        tel = _load_telemetry(out_dir / r["dir"])
        for ax, key in zip(axes, ("tracking/e_theta_deg", "tracking/e_psi_deg", "attitude/phi_deg")):
            if f"{key}/t" in tel:
                ax.plot(tel[f"{key}/t"], tel[f"{key}/v"], color=color, lw=1, label=r["controller"])
    for ax, label in zip(axes, ("e θ [deg]", "e ψ [deg]", "φ [deg]")):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        _marks(ax, adaptive)
    axes[-1].set_xlabel("sim time [s]")
    fig.suptitle(f"{entry}: adaptive vs fixed-gain")
    fig.tight_layout()
    fig.savefig(out_dir / f"compare-{slug(entry)}.png", dpi=80)
    plt.close(fig)
