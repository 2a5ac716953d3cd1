#!/usr/bin/env python3
"""BROAD error metrics for the peer filters, and a check against the peer table
in /work/shared/data/broad/README.md.

Peers (pinned): ahrs 0.4.0 Madgwick, vqf 2.1.2 VQF, imufusion 1.3.3.
Data: BROAD (D. Laidig, M. Caruso, A. Cereatti, T. Seel, Data 6(7):72, 2021,
doi:10.3390/data6070072, https://github.com/dlaidig/broad), CC BY 4.0.

Metric (the dataset's own method, as stated in the data README):
    e = q_est ⊗ q_truth⁻¹ (earth frame, both sensor->ENU);
    total       = 2·acos|e_w|
    heading     = 2·atan(|e_z| / |e_w|)
    inclination = 2·acos(√(e_w² + e_z²))
    RMSE in degrees over samples with movement == 1, NaN truth skipped.
    Madgwick / imufusion (North-West-Up): q_ENU = [cos45°,0,0,sin45°] ⊗ q_NWU.
    6D filters: one constant heading offset per trial is removed first —
    δ = circular mean over the evaluated samples of the signed heading error
    2·atan2(e_z, e_w), and q_est ← [cos(δ/2), 0, 0, −sin(δ/2)] ⊗ q_est
    (rotation about the earth's vertical axis; inclination is unaffected).

Filters are run exactly as for the fixtures (broad_io.py). Extra rows:
ahrs batch mode (constant Dt = 0.0035 s, constructor with arrays) to see whether
the README's Madgwick figures depend on per-sample dt, ahrs MARG gain 0.12 and
imufusion 6D.

Usage:  python3 tools/reference/broad_metrics.py [--data DIR] [--quick]
        (--quick: only the four fixture filters; full run ~2 min)
Library: from broad_metrics import broad_errors
"""

from __future__ import annotations

import argparse
import os
import re
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import broad_io as bio  # noqa: E402


def broad_errors(q_est: np.ndarray, q_truth: np.ndarray, movement: np.ndarray,
                 nwu: bool = False, remove_heading: bool = False) -> dict:
    """RMSE (deg) total / heading / inclination. q_est: (N,4) sensor->earth,
    earth ENU (or NWU if nwu=True). q_truth: (N,4) sensor->ENU, NaN allowed."""
    q_est = np.asarray(q_est, dtype=float)
    if nwu:
        q_est = bio.nwu_to_enu(q_est)
    ok = np.asarray(movement, bool) & ~np.isnan(q_truth).any(axis=1) & ~np.isnan(q_est).any(axis=1)
    e = bio.qmul(q_est[ok], bio.qconj(q_truth[ok]))
    delta = 0.0
    if remove_heading:
        h = 2.0 * np.arctan2(e[:, 3], e[:, 0])
        delta = float(np.arctan2(np.mean(np.sin(h)), np.mean(np.cos(h))))
        qc = np.array([np.cos(delta / 2), 0.0, 0.0, -np.sin(delta / 2)])
        e = bio.qmul(qc, e)
    ew, ez = np.abs(e[:, 0]), np.abs(e[:, 3])
    total = 2.0 * np.arccos(np.clip(ew, 0.0, 1.0))
    heading = 2.0 * np.arctan2(ez, ew)          # = 2·atan(|e_z|/|e_w|), safe at e_w = 0
    incl = 2.0 * np.arccos(np.clip(np.sqrt(ew ** 2 + ez ** 2), 0.0, 1.0))
    rmse = lambda x: float(np.degrees(np.sqrt(np.mean(x ** 2))))  # noqa: E731
    return {"total": rmse(total), "heading": rmse(heading), "incl": rmse(incl),
            "n": int(ok.sum()), "heading_offset_deg": float(np.degrees(delta))}


def parse_readme_table(path: str) -> dict:
    """{row label: {trial prefix or 'mean': (total, heading, incl)}} from the data README."""
    out = {}
    if not os.path.exists(path):
        return out
    cols = None
    for line in open(path, encoding="utf-8"):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 7 and cells[0] == "filter":
            cols = cells[1:]
            continue
        if cols and len(cells) == 7 and re.match(r"^\d", cells[1]):
            out[cells[0]] = {c: tuple(float(x) for x in v.split("/")) for c, v in zip(cols, cells[1:])}
    return out


# (label, README row label, runner, nwu, remove_heading, extra?)
def filter_table():
    return [
        ("madgwick6d (ahrs IMU, g .033, per-sample dt)", "ahrs 0.4.0 Madgwick IMU 6D, gain 0.033",
         lambda tr: bio.run_madgwick(tr, marg=False), True, True, False),
        ("madgwick6d batch (Dt=0.0035)", "ahrs 0.4.0 Madgwick IMU 6D, gain 0.033",
         lambda tr: bio.run_madgwick_batch(tr, marg=False, dt=0.0035), True, True, True),
        ("madgwick9d (ahrs MARG, g .041, per-sample dt)", "ahrs 0.4.0 Madgwick MARG 9D, gain 0.041",
         lambda tr: bio.run_madgwick(tr, marg=True), True, False, False),
        ("madgwick9d batch (Dt=0.0035)", "ahrs 0.4.0 Madgwick MARG 9D, gain 0.041",
         lambda tr: bio.run_madgwick_batch(tr, marg=True, dt=0.0035), True, False, True),
        ("madgwick9d g .12 (per-sample dt)", "ahrs 0.4.0 Madgwick MARG 9D, gain 0.12",
         lambda tr: bio.run_madgwick(tr, marg=True, gain=0.12), True, False, True),
        ("imufusion 6D defaults", "imufusion 1.3.3 6D, defaults",
         lambda tr: bio.run_imufusion_6d(tr), True, True, True),
        ("vqf6d (VQF online, defaults)", "vqf 2.1.2 VQF 6D, defaults",
         lambda tr: bio.run_vqf(tr, nine_d=False)[0], False, True, False),
        ("vqf9d (VQF online, defaults)", "vqf 2.1.2 VQF 9D, defaults",
         lambda tr: bio.run_vqf(tr, nine_d=True)[0], False, False, False),
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description="BROAD metrics of the peer filters")
    ap.add_argument("--data", default=bio.DEFAULT_DATA)
    ap.add_argument("--quick", action="store_true", help="only the four fixture filters")
    ap.add_argument("--allow-other-versions", action="store_true")
    args = ap.parse_args()
    versions = bio.check_versions(args.allow_other_versions)
    print("# broad_metrics.py  " + ", ".join(f"{k} {v}" for k, v in versions.items()))
    ref = parse_readme_table(os.path.join(args.data, "README.md"))

    rows = [r for r in filter_table() if not (args.quick and r[5])]
    res = {r[0]: {} for r in rows}
    qs = {}
    for pp in bio.TRIALS:
        tr = bio.load_trial(pp, args.data)
        for label, _, run, nwu, rh, _ in rows:
            Q = run(tr)
            qs[(pp, label)] = Q
            res[label][pp] = broad_errors(Q, tr.truth_q, tr.movement, nwu=nwu, remove_heading=rh)
        print(f"  trial {pp} done", file=sys.stderr)

    def cell(d):
        return f"{d['total']:.2f} / {d['heading']:.2f} / {d['incl']:.2f}"

    print("\nRMSE deg, total / heading / inclination (movement phase)\n")
    print("| filter | " + " | ".join(bio.TRIALS) + " | mean | max |Δ| vs data README |")
    print("|---|" + "---|" * (len(bio.TRIALS) + 2))
    for label, rlabel, *_ in rows:
        per = res[label]
        mean = {k: float(np.mean([per[p][k] for p in bio.TRIALS])) for k in ("total", "heading", "incl")}
        cells = [cell(per[p]) for p in bio.TRIALS] + [cell(mean)]
        dmax = "n/a"
        if rlabel in ref:
            d = []
            for p in bio.TRIALS:
                d += [abs(round(per[p][k], 2) - v) for k, v in zip(("total", "heading", "incl"), ref[rlabel][p])]
            d += [abs(round(mean[k], 2) - v) for k, v in zip(("total", "heading", "incl"), ref[rlabel]["mean"])]
            dmax = f"{max(d):.2f}"
        print(f"| {label} | " + " | ".join(cells) + f" | {dmax} |")

    if not args.quick:
        print("\nper-sample dt vs batch (constant Dt = 0.0035 s), max |Δq| over the whole trial:")
        for pp in bio.TRIALS:
            d6 = np.abs(qs[(pp, rows[0][0])] - qs[(pp, rows[1][0])]).max()
            d9 = np.abs(qs[(pp, rows[2][0])] - qs[(pp, rows[3][0])]).max()
            print(f"  {pp}: 6D {d6:.2e}   9D {d9:.2e}")
    # Consistency with the committed fixtures (if present): rows must be identical.
    fx = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "fixtures", "peers")
    fmap = {"madgwick6d": rows[0][0], "madgwick9d": next(r[0] for r in rows if r[0].startswith("madgwick9d (")),
            "vqf6d": next(r[0] for r in rows if r[0].startswith("vqf6d")),
            "vqf9d": next(r[0] for r in rows if r[0].startswith("vqf9d"))}
    worst = None
    for pp in bio.TRIALS:
        for f, lab in fmap.items():
            path = os.path.join(fx, f"{pp}_{f}.csv")
            if not os.path.exists(path):
                continue
            a = np.loadtxt(path, delimiter=",", skiprows=1)
            d = float(np.abs(qs[(pp, lab)][a[:, 0].astype(int)] - a[:, 2:6]).max())
            worst = d if worst is None else max(worst, d)
    if worst is not None:
        print(f"\nfixtures tests/fixtures/peers/<pp>_<f>.csv vs these runs: max |Δq| = {worst:.1e}")
    print("\n6D heading offsets removed (deg): " + ", ".join(
        f"{lab.split(' ')[0]} " + "/".join(f"{res[lab][p]['heading_offset_deg']:.1f}" for p in bio.TRIALS)
        for lab, _, _, _, rh, _ in rows if rh and "batch" not in lab))
    return 0


if __name__ == "__main__":
    sys.exit(main())
