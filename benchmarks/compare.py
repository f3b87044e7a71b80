"""Print each benchmark's ratio (peer / ours) against the committed baseline, or a target table.

    python benchmarks/compare.py benchmarks/baseline.json benchmarks/results/latest.json
    python benchmarks/compare.py --markdown benchmarks/results/latest.json     # README table, targets met or not
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def ratios(path: Path) -> dict[str, dict]:
    data = json.loads(Path(path).read_text())
    return {b["extra_info"].get("key", b["name"]): b["extra_info"] for b in data["benchmarks"] if b.get("extra_info")}


def markdown(path: Path) -> str:
    import tomllib

    targets = tomllib.loads(Path(__file__).with_name("targets.toml").read_text())
    got = ratios(path)
    walls = {k: t for k, t in targets.items() if "seconds_max" in t}
    lines = ["| benchmark | ours (µs) | peer (µs) | ratio peer/ours | target | met |", "|---|---|---|---|---|---|"]
    # the entry points a user calls first (targets.toml: entry = true), then the component benchmarks
    order = lambda key: (not targets.get(key, {}).get("entry", False), key)
    for key in sorted((set(targets) | set(got)) - set(walls), key=order):
        t, r = targets.get(key, {}), got.get(key)
        if r is None:
            lines.append(f"| {t.get('what', key)} | – | – | – | – | not measured |")
            continue
        if "bytes_per_run_step" in r:  # a memory benchmark: bytes, not a ratio
            met = "yes" if r["bytes_per_run_step"] <= t["bytes_max"] else "**no**"
            lines.append(f"| {t.get('what', key)} | {r['bytes_per_run_step']:.0f} B | – | – | <= {t['bytes_max']:g} B | {met} |")
            continue
        if "peak_rss_bytes" in r:  # bounded memory (bench_memory.py): the peak RSS and its growth with the seeds
            met = "yes" if r["peak_rss_bytes"] <= t["peak_max"] and r["growth"] <= t["growth_max"] else "**no**"
            lines.append(f"| {t.get('what', key)} | {r['peak_rss_bytes'] / 2**20:.0f} MiB at {r['seeds']} seeds, "
                         f"{r['peak_rss_bytes_few'] / 2**20:.0f} MiB at {r['seeds_few']} | – | – | <= {t['peak_max'] / 2**30:g} GiB, "
                         f"growth <= {100 * t['growth_max']:g} % | {met} |")
            continue
        if "seconds_local2" in r:  # a wall time in seconds (bench_scale_e6.py), not µs per unit
            met = "yes" if r["ratio"] >= t["ratio_min"] else "**no**"
            lines.append(f"| {t.get('what', key)} | {r['seconds_local2']:.2f} s | {r['seconds_local1']:.2f} s | "
                         f"{r['ratio']:.3g} | ratio >= {t['ratio_min']:g} | {met} |")
            continue
        if "ratio_min" in t:
            target, met = f"ratio >= {t['ratio_min']:g}", r["ratio"] >= t["ratio_min"]
        elif "ours_us_max" in t:
            target, met = f"<= {t['ours_us_max']:g} µs", r["ours_us"] <= t["ours_us_max"]
        else:
            target, met = "–", None
        verdict = "–" if met is None else ("yes" if met else "**no**")
        lines.append(f"| {t.get('what', key)} | {r['ours_us']:.3g} | {r['peer_us']:.3g} | {r['ratio']:.3g} | {target} | {verdict} |")
    lines += ["", "| wall time | seconds | per experiment (s) | target | met |", "|---|---|---|---|---|"]
    for key, t in walls.items():
        per = wall_times(t, got.get(key))
        if per is None:
            lines.append(f"| {t['what']} | – | – | <= {t['seconds_max']:g} s | not measured |")
            continue
        total = sum(per.values())
        detail = ", ".join(f"{k} {v:.1f}" for k, v in per.items())
        met = "yes" if total <= t["seconds_max"] else "**no**"
        lines.append(f"| {t['what']} | {total:.1f} | {detail} | <= {t['seconds_max']:g} s | {met} |")
    return "\n".join(lines)


def wall_times(target: dict, measured: dict | None) -> dict[str, float] | None:
    """Seconds per experiment: from the benchmark run, or from the timings file `make reproduce` writes."""
    if "timings" in target:
        path = Path(__file__).resolve().parent.parent / target["timings"]
        if not path.exists():
            return None
        return {k: v["seconds"] for k, v in sorted(json.loads(path.read_text()).items())}
    return None if measured is None else dict(measured["per_experiment"])


def main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "--markdown":
        print(markdown(Path(argv[1])))
        return 0
    if len(argv) != 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    base, new = (ratios(Path(p)) for p in argv)
    print(f"{'benchmark':40s} {'baseline':>10s} {'now':>10s} {'change':>8s} {'ours µs':>10s} {'peer µs':>10s}")
    for key in sorted(set(base) | set(new)):
        b, n = base.get(key, {}), new.get(key, {})
        rb, rn = b.get("ratio"), n.get("ratio")
        change = f"{100 * (rn / rb - 1):+.0f}%" if rb and rn else "–"
        fmt = lambda v: f"{v:10.3g}" if isinstance(v, (int, float)) else f"{'–':>10s}"
        if "bytes_per_run_step" in n or "bytes_per_run_step" in b:  # a memory benchmark: bytes per run-step
            mb, mn = b.get("bytes_per_run_step"), n.get("bytes_per_run_step")
            change = f"{100 * (mn / mb - 1):+.0f}%" if mb and mn else "–"
            print(f"{key + ' (bytes)':40s} {fmt(mb)} {fmt(mn)} {change:>8s}")
            continue
        print(f"{key:40s} {fmt(rb)} {fmt(rn)} {change:>8s} {fmt(n.get('ours_us'))} {fmt(n.get('peer_us'))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
