#!/usr/bin/env python3
"""Per-update cost of the Python peer filters (run by hand).

Times µs per sample (median of a few runs) on the full BROAD trial
07_undisturbed_fast_rotation_B (52518 samples, Ts 0.0035 s) for:
  * ahrs 0.4.0   Madgwick.updateIMU Python loop (per-sample dt), and updateMARG loop
  * ahrs 0.4.0   Madgwick batch: Madgwick(gyr=, acc=[, mag=], Dt=) (the same Python loop inside)
  * imufusion 1.3.3  Ahrs.update_no_magnetometer loop (and update() with mag);
                     no batch API in this version
  * vqf 2.1.2    C++ vqf.VQF.update loop (6D, 9D), VQF.updateBatch, vqf.offlineVQF
  * vqf 2.1.2    pure-Python vqf.PyVQF.update loop (on the first 5000 samples only)
Inputs are pre-converted (contiguous float64 rows; imufusion gets deg/s and g)
so the timings are the call cost seen from Python, loop overhead included.

Data: BROAD (Laidig, Caruso, Cereatti, Seel, Data 6(7):72, 2021), CC BY 4.0.

Usage:  python3 tools/bench/peer_speed.py [--data DIR] [--repeats 5] [--out FILE]
Writes a Markdown table to tools/bench/peer_speed_results.md (default).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "reference"))
import broad_io as bio  # noqa: E402


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def timeit(fn, n_samples: int, repeats: int) -> tuple:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    us = [t / n_samples * 1e6 for t in times]
    return statistics.median(us), min(us), max(us)


def main() -> int:
    ap = argparse.ArgumentParser(description="peer filter speed")
    ap.add_argument("--data", default=bio.DEFAULT_DATA)
    ap.add_argument("--repeats", type=int, default=5, help="runs per fast case (slow Python cases use 3)")
    ap.add_argument("--out", default=os.path.join(HERE, "peer_speed_results.md"))
    ap.add_argument("--allow-other-versions", action="store_true")
    args = ap.parse_args()
    versions = bio.check_versions(args.allow_other_versions)

    import imufusion
    import vqf
    from ahrs.filters import Madgwick

    tr = bio.load_trial("07", args.data, with_truth=False)
    n = tr.n
    ts = bio.median_dt(tr.t)
    gyr, acc, mag, t = tr.gyr, tr.acc, tr.mag, tr.t
    gyr_deg = np.ascontiguousarray(np.degrees(gyr))
    acc_g = np.ascontiguousarray(acc / 9.81)
    slow = max(1, min(3, args.repeats))

    def ahrs_imu_loop():
        f = Madgwick(gain=0.033, Dt=ts)
        q = bio.madgwick_q0(acc[0], None)
        for i in range(1, n):
            q = f.updateIMU(q, gyr[i], acc[i], dt=t[i] - t[i - 1])

    def ahrs_marg_loop():
        f = Madgwick(gain=0.041, Dt=ts)
        q = bio.madgwick_q0(acc[0], mag[0])
        for i in range(1, n):
            q = f.updateMARG(q, gyr[i], acc[i], mag[i], dt=t[i] - t[i - 1])

    def ahrs_imu_batch():
        Madgwick(gyr=gyr, acc=acc, gain=0.033, Dt=ts)

    def ahrs_marg_batch():
        Madgwick(gyr=gyr, acc=acc, mag=mag, gain=0.041, Dt=ts)

    def fusion_6d_loop():
        a = imufusion.Ahrs()
        a.set_sample_period(ts)
        for i in range(n):
            a.update_no_magnetometer(gyr_deg[i], acc_g[i])
            a.get_quaternion()

    def fusion_9d_loop():
        a = imufusion.Ahrs()
        a.set_sample_period(ts)
        for i in range(n):
            a.update(gyr_deg[i], acc_g[i], mag[i])
            a.get_quaternion()

    def vqf_6d_loop():
        f = vqf.VQF(ts)
        for i in range(n):
            f.update(gyr[i], acc[i])
            f.getQuat6D()

    def vqf_9d_loop():
        f = vqf.VQF(ts)
        for i in range(n):
            f.update(gyr[i], acc[i], mag[i])
            f.getQuat9D()

    def vqf_6d_batch():
        vqf.VQF(ts).updateBatch(gyr, acc)

    def vqf_9d_batch():
        vqf.VQF(ts).updateBatch(gyr, acc, mag)

    def vqf_offline_6d():
        vqf.offlineVQF(gyr, acc, None, ts)

    def vqf_offline_9d():
        vqf.offlineVQF(gyr, acc, mag, ts)

    n_py = min(5000, n)

    def pyvqf_9d_loop():
        f = vqf.PyVQF(ts)
        for i in range(n_py):
            f.update(gyr[i], acc[i], mag[i])
            f.getQuat9D()

    cases = [
        ("ahrs 0.4.0 Madgwick.updateIMU loop (6D)", ahrs_imu_loop, n, slow),
        ("ahrs 0.4.0 Madgwick batch IMU (constructor with arrays)", ahrs_imu_batch, n, slow),
        ("ahrs 0.4.0 Madgwick.updateMARG loop (9D)", ahrs_marg_loop, n, slow),
        ("ahrs 0.4.0 Madgwick batch MARG (constructor with arrays)", ahrs_marg_batch, n, slow),
        ("imufusion 1.3.3 Ahrs.update_no_magnetometer loop (6D)", fusion_6d_loop, n, args.repeats),
        ("imufusion 1.3.3 Ahrs.update loop (9D)", fusion_9d_loop, n, args.repeats),
        ("imufusion 1.3.3 batch", None, n, 0),
        ("vqf 2.1.2 VQF.update loop (6D, C++)", vqf_6d_loop, n, args.repeats),
        ("vqf 2.1.2 VQF.update loop (9D, C++)", vqf_9d_loop, n, args.repeats),
        ("vqf 2.1.2 VQF.updateBatch (6D)", vqf_6d_batch, n, args.repeats),
        ("vqf 2.1.2 VQF.updateBatch (9D)", vqf_9d_batch, n, args.repeats),
        ("vqf 2.1.2 offlineVQF (6D, acausal)", vqf_offline_6d, n, args.repeats),
        ("vqf 2.1.2 offlineVQF (9D, acausal)", vqf_offline_9d, n, args.repeats),
        (f"vqf 2.1.2 PyVQF.update loop (9D, pure Python, first {n_py} samples)", pyvqf_9d_loop, n_py, slow),
    ]

    def loadavg() -> str:
        try:
            return " ".join(open("/proc/loadavg").read().split()[:3])
        except OSError:
            return "?"

    load_start = loadavg()
    rows = []
    for name, fn, ns, reps in cases:
        if fn is None:
            rows.append((name, None, None, None, 0))
            print(f"{name:70s}      n/a (no batch API in this version)")
            continue
        fn()  # warm-up
        med, lo, hi = timeit(fn, ns, reps)
        rows.append((name, med, lo, hi, reps))
        print(f"{name:70s} {med:10.3f} µs/sample  (min {lo:.3f}, max {hi:.3f}, {reps} runs)")

    now = datetime.datetime.now().astimezone()
    md = [
        "# Peer filter speed (Python packages)",
        "",
        "Made by `python3 tools/bench/peer_speed.py` (run by hand; re-run to refresh).",
        "",
        f"* date: {now.strftime('%Y-%m-%d %H:%M %Z')}",
        f"* machine: {cpu_model()} (/proc/cpuinfo), nproc = "
        f"{len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else os.cpu_count()}"
        f" (single-threaded runs); load average (1/5/15 min) at start {load_start}, at end {loadavg()}"
        " — other jobs on the machine inflate the figures",
        f"* software: {platform.platform()}; " + ", ".join(f"{k} {v}" for k, v in versions.items()),
        f"* input: BROAD trial {tr.folder}, {n} samples, Ts = {ts!r} s "
        "(BROAD: Laidig, Caruso, Cereatti, Seel, Data 6(7):72, 2021, CC BY 4.0)",
        "* figure: wall time of the whole run / samples, median over the runs (min–max in brackets);"
        " loop cases include the Python loop and the getQuat/get_quaternion call.",
        "",
        "| case | µs / sample (median) | min – max | runs |",
        "|---|---|---|---|",
    ]
    for name, med, lo, hi, reps in rows:
        if med is None:
            md.append(f"| {name} | n/a (no batch API) | | |")
        else:
            md.append(f"| {name} | {med:.3f} | {lo:.3f} – {hi:.3f} | {reps} |")
    md += ["", "Notes: ahrs batch mode is the same per-sample Python loop run by the constructor "
           "(constant Dt). `VQF.updateBatch` is the online filter looped in C++; `offlineVQF` is the "
           "acausal variant (different output). imufusion 1.3.3 has no batch function.", ""]
    with open(args.out, "w", newline="\n") as fh:
        fh.write("\n".join(md))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
