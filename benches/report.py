#!/usr/bin/env python3
"""Turns criterion's saved estimates (target/criterion or $CARGO_TARGET_DIR/criterion) into
the markdown tables of the README: mean throughput per benchmark, and the ratio to the best
baseline of the same group and kind (obvhs for traversal — closest hit against closest hit,
occlusion against occlusion —, kiddo for the photon grid). Groups with Embree benchmarks
(`cargo bench ... --features embree`) get a "vs Embree" column too: the ratio to the best
Embree benchmark of the same group and kind (traversal: the fastest of embree intersect1/8/16
for closest hit, of embree occluded1/8/16 for occlusion, on the same mesh and rays; build/*:
the faster of Embree's HIGH and MEDIUM builds); groups without Embree data leave it out.

Usage: python3 benches/report.py [criterion_dir]
"""
import json
import os
import sys
from collections import defaultdict

root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.environ.get("CARGO_TARGET_DIR", "target"), "criterion")
rows = defaultdict(dict)
for dirpath, _, files in os.walk(root):
    if os.path.basename(dirpath) != "new" or "estimates.json" not in files:
        continue
    with open(os.path.join(dirpath, "benchmark.json")) as f:
        bench = json.load(f)
    with open(os.path.join(dirpath, "estimates.json")) as f:
        est = json.load(f)
    # The estimate criterion prints: the slope of the linear fit when it sampled linearly,
    # else the mean.
    point = est.get("slope") or est["mean"]
    mean_ns = point["point_estimate"]
    thr = bench.get("throughput") or {}
    elems = thr.get("Elements") or thr.get("Bytes")
    group = bench["group_id"]
    name = bench["function_id"] or ""
    if bench.get("value_str"):
        group = f"{group}/{bench['value_str']}"
    rate = elems / (mean_ns * 1e-9) if elems else None
    rows[group][name] = (mean_ns, rate)

def fmt_rate(r):
    if r is None:
        return "-"
    for unit, div in (("G", 1e9), ("M", 1e6), ("K", 1e3)):
        if r >= div:
            return f"{r / div:.2f} {unit}/s"
    return f"{r:.1f} /s"

for group in sorted(rows):
    benches = rows[group]

    def kind(name):
        # Occlusion kernels are compared with occlusion baselines, closest-hit with closest-hit.
        return "occluded" in name

    def best_of(prefixes, name):
        base = [v[1] for k, v in benches.items()
                if k.startswith(prefixes) and v[1] and kind(k) == kind(name)]
        return max(base) if base else None

    def ratio(r, b):
        return f"{r / b:.2f}×" if (b and r) else "-"

    has_embree = any(k.startswith("embree") for k in benches)
    print(f"\n**{group}**\n")
    if has_embree:
        print("| kernel | mean time | throughput | vs best baseline of its kind | vs Embree |")
        print("|---|---:|---:|---:|---:|")
    else:
        print("| kernel | mean time | throughput | vs best baseline of its kind |")
        print("|---|---:|---:|---:|")
    for name in sorted(benches, key=lambda n: (not n.startswith("bdpm"), n)):
        t, r = benches[name]
        vs_base = ratio(r, best_of(("obvhs", "kiddo"), name))
        time = f"{t / 1e6:.2f} ms" if t >= 1e5 else f"{t / 1e3:.1f} µs"
        if has_embree:
            vs_embree = ratio(r, best_of(("embree",), name))
            print(f"| {name} | {time} | {fmt_rate(r)} | {vs_base} | {vs_embree} |")
        else:
            print(f"| {name} | {time} | {fmt_rate(r)} | {vs_base} |")
