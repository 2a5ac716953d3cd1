#!/usr/bin/env python3
"""skelfuse's filters against the Python peers, timed in one command (run by hand).

Runs `cargo bench --bench orientation` and then tools/bench/peer_speed.py on the
same BROAD trial, one after the other on this machine, and prints each peer's
per-update cost as a ratio to skelfuse's. Needs the peer packages of
peer_speed.py (ahrs 0.4.0, vqf 2.1.2, imufusion 1.3.3) and ../shared.

Usage:  python3 tools/bench/compare.py [--out tools/bench/comparison.md]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
SAMPLES = 52518  # BROAD trial 07, what both benchmarks run on

OURS = {
    "madgwick_6d/one_filter": 1,
    "madgwick_9d/one_filter": 1,
    "vqf_6d/one_filter": 1,
    "madgwick_6d/nine_in_lanes_one_core": 9,
    "madgwick_6d/nine_in_lanes": 9,
}

# (peer row in peer_speed.py's table, our counterpart)
PAIRS = [
    ("ahrs 0.4.0 Madgwick.updateIMU loop (6D)", "madgwick_6d/one_filter"),
    ("ahrs 0.4.0 Madgwick.updateMARG loop (9D)", "madgwick_9d/one_filter"),
    ("imufusion 1.3.3 Ahrs.update_no_magnetometer loop (6D)", "madgwick_6d/one_filter"),
    ("vqf 2.1.2 VQF.update loop (6D, C++)", "vqf_6d/one_filter"),
    ("vqf 2.1.2 VQF.updateBatch (6D)", "vqf_6d/one_filter"),
]


def ours_ns() -> dict:
    subprocess.run(["cargo", "bench", "--bench", "orientation"], cwd=ROOT, check=True)
    out = {}
    for case, sensors in OURS.items():
        path = os.path.join(ROOT, "target", "criterion", "orientation", case, "new", "estimates.json")
        with open(path) as fh:
            ns_per_run = json.load(fh)["mean"]["point_estimate"]
        out[case] = ns_per_run / (SAMPLES * sensors)
    return out


def peers_us() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        md = os.path.join(tmp, "peers.md")
        subprocess.run([sys.executable, os.path.join(HERE, "peer_speed.py"), "--out", md], check=True)
        rows = {}
        for line in open(md):
            m = re.match(r"\|\s*(.+?)\s*\|\s*([0-9.]+)\s*\|", line)
            if m:
                rows[m.group(1)] = float(m.group(2))
        return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(HERE, "comparison.md"))
    args = ap.parse_args()
    ours = ours_ns()
    peers = peers_us()
    base = ours["madgwick_6d/one_filter"]
    lines = [
        "# skelfuse vs the Python peers, one command",
        "",
        f"Made by `python3 tools/bench/compare.py` on {datetime.datetime.utcnow():%Y-%m-%d %H:%M} UTC,",
        f"nproc {os.cpu_count()}, BROAD trial 07 ({SAMPLES} samples). skelfuse: criterion means;",
        "peers: medians of tools/bench/peer_speed.py, run right after in the same command.",
        "",
        "| skelfuse case | ns / update | ratio to one Madgwick 6D |",
        "|---|---|---|",
    ]
    lines += [f"| {case} | {ns:.1f} | {ns / base:.2f} |" for case, ns in ours.items()]
    lines += ["", "| peer | µs / update | skelfuse counterpart | peer / skelfuse |", "|---|---|---|---|"]
    for peer, case in PAIRS:
        if peer in peers:
            ratio = peers[peer] * 1000 / ours[case]
            lines.append(f"| {peer} | {peers[peer]:.3f} | {case} | {ratio:.1f}× |")
    text = "\n".join(lines) + "\n"
    print(text)
    with open(args.out, "w") as fh:
        fh.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
