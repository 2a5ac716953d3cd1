#!/usr/bin/env python3
"""Make the peer-filter reference fixtures for the skelfuse Rust tests.

Pinned peer versions (the script refuses others unless --allow-other-versions):
    ahrs      == 0.4.0   (pip name AHRS)  -- Madgwick IMU 6D (gain 0.033), MARG 9D (gain 0.041)
    vqf       == 2.1.2                    -- online C++ class vqf.VQF, defaults; vqf.PyVQF for a cross-check
    (numpy is whatever is installed; it is recorded in the outputs)

Input (read-only): BROAD trials in /work/shared/data/broad (or --data DIR):
    D. Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD — A Benchmark for Robust
    Inertial Orientation Estimation", Data 6(7):72, 2021,
    doi:10.3390/data6070072, https://github.com/dlaidig/broad, CC BY 4.0.

Outputs (relative to --repo, default: the repo this file lives in):
    tests/fixtures/broad_excerpt/imu.csv       4000 verbatim lines of trial 07
    tests/fixtures/broad_excerpt/truth.csv     the same lines of its truth.csv
    tests/fixtures/broad_excerpt/README.md     attribution + which lines
    tests/fixtures/broad_excerpt/LICENSE       copy of the BROAD licence
    tests/fixtures/peers/excerpt_<f>.csv       f in madgwick6d, madgwick9d, vqf6d, vqf9d;
                                               every sample of the excerpt, run on the excerpt alone
    tests/fixtures/peers/<pp>_<f>.csv          pp in 02 07 16 25 31; whole trial, every 50th
                                               sample + first + last, extra first column `index`
    tests/fixtures/peers/manifest.toml         machine-readable: Ts, q0, skipped samples, ...
    tests/fixtures/peers/README.md             how they were made
    tests/fixtures/peers/LICENSE               copy of the BROAD licence (derived data)

How each filter is run (see broad_io.py, the single source of truth):
  * Madgwick (ahrs.filters.Madgwick, object built as Madgwick(gain=g, Dt=Ts)):
    row 0 = q0 at t[0] (sample 0 only initialises, as ahrs batch mode does);
    row i = updateIMU(row i-1, gyr[i], acc[i], dt=t[i]-t[i-1])          (6D)
          = updateMARG(row i-1, gyr[i], acc[i], mag[i], dt=t[i]-t[i-1])  (9D)
    q0 = acc2q(acc[0]) (6D) / ecompass(acc[0], mag[0], frame='NED',
    representation='quaternion') (9D) -- exactly what ahrs batch mode uses.
  * VQF (vqf.VQF(Ts), default params, Ts = np.median(np.diff(t))):
    row i = getQuat6D() after update(gyr[i], acc[i])        (separate instance)
          = getQuat9D() after update(gyr[i], acc[i], mag[i]) (separate instance)

Floats are written with Python repr() (shortest string that round-trips to
the identical IEEE double, at most 17 significant digits); time_s is copied
verbatim from imu.csv.

Usage:
    python3 tools/reference/make_peer_fixtures.py [--data DIR] [--repo DIR] [--stride 50]
Runtime ~1 min (pure-Python ahrs dominates).
"""

from __future__ import annotations

import argparse
import datetime
import os
import shutil
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import broad_io as bio  # noqa: E402

EXCERPT_TRIAL = "07"
EXCERPT_LEN = 4000
EXCERPT_LEAD_S = 2.0
FILTERS = ("madgwick6d", "madgwick9d", "vqf6d", "vqf9d")


def run_filter(name: str, tr: bio.Trial) -> np.ndarray:
    if name == "madgwick6d":
        return bio.run_madgwick(tr, marg=False)
    if name == "madgwick9d":
        return bio.run_madgwick(tr, marg=True)
    if name == "vqf6d":
        return bio.run_vqf(tr, nine_d=False)[0]
    if name == "vqf9d":
        return bio.run_vqf(tr, nine_d=True)[0]
    raise ValueError(name)


def fmt(x: float) -> str:
    return repr(float(x))


def write_csv(path: str, tr: bio.Trial, Q: np.ndarray, rows=None) -> None:
    with open(path, "w", newline="\n") as fh:
        if rows is None:
            fh.write("time_s,qw,qx,qy,qz\n")
            for i in range(tr.n):
                fh.write(",".join([tr.time_text[i]] + [fmt(v) for v in Q[i]]) + "\n")
        else:
            fh.write("index,time_s,qw,qx,qy,qz\n")
            for i in rows:
                fh.write(",".join([str(i), tr.time_text[i]] + [fmt(v) for v in Q[i]]) + "\n")


def check_skips(name: str, tr: bio.Trial, Q: np.ndarray, skips: list) -> None:
    """Confirm that ahrs really returned q unchanged on the zero-gyro samples."""
    for i in skips:
        d = np.abs(Q[i] - Q[i - 1]).max()
        if d > 1e-15:
            raise AssertionError(f"{name} {tr.prefix}: sample {i} zero gyro but q changed by {d}")


def toml_list(xs) -> str:
    return "[" + ", ".join(fmt(x) if isinstance(x, float) else str(x) for x in xs) + "]"


def main() -> int:
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=bio.DEFAULT_DATA)
    ap.add_argument("--repo", default=os.path.abspath(os.path.join(here, "..", "..")))
    ap.add_argument("--stride", type=int, default=50)
    ap.add_argument("--allow-other-versions", action="store_true")
    args = ap.parse_args()

    versions = bio.check_versions(args.allow_other_versions)
    print("# make_peer_fixtures.py")
    print("# pinned: " + ", ".join(f"{k}=={v}" for k, v in bio.PINNED.items() if k != "imufusion"))
    print("# installed: " + ", ".join(f"{k} {v}" for k, v in versions.items()))

    peers_dir = os.path.join(args.repo, "tests", "fixtures", "peers")
    ex_dir = os.path.join(args.repo, "tests", "fixtures", "broad_excerpt")
    os.makedirs(peers_dir, exist_ok=True)
    os.makedirs(ex_dir, exist_ok=True)
    lic = os.path.join(args.data, "LICENSE")

    # ---------------- excerpt ----------------
    full07 = bio.load_trial(EXCERPT_TRIAL, args.data)
    first_mov = int(np.argmax(full07.movement))
    ts07 = bio.median_dt(full07.t)
    start = first_mov - int(round(EXCERPT_LEAD_S / ts07))
    stop = start + EXCERPT_LEN
    ex = full07.slice(start, stop)
    with open(os.path.join(ex_dir, "imu.csv"), "w", newline="\n") as fh:
        fh.write(full07.header + "\n")
        for ln in ex.lines:
            fh.write(ln + "\n")
    # truth.csv excerpt: the same file lines of the trial's truth.csv, verbatim
    with open(os.path.join(args.data, full07.folder, "truth.csv"), "r", newline="") as fh:
        tlines = fh.read().splitlines()
    if len(tlines) != full07.n + 1:
        raise ValueError("truth.csv and imu.csv line counts differ")
    with open(os.path.join(ex_dir, "truth.csv"), "w", newline="\n") as fh:
        fh.write(tlines[0] + "\n")
        for ln in tlines[1 + start:1 + stop]:
            fh.write(ln + "\n")
    shutil.copyfile(lic, os.path.join(ex_dir, "LICENSE"))
    shutil.copyfile(lic, os.path.join(peers_dir, "LICENSE"))
    print(f"excerpt: trial {full07.folder}, data rows {start}..{stop - 1} (0-based), "
          f"file lines {start + 2}..{stop + 1}, movement 0->1 at row {first_mov}, "
          f"t = {ex.time_text[0]} .. {ex.time_text[-1]} s")

    ex_ts = bio.median_dt(ex.t)
    ex_out = {}
    for name in FILTERS:
        Q = run_filter(name, ex)
        ex_out[name] = Q
        write_csv(os.path.join(peers_dir, f"excerpt_{name}.csv"), ex, Q)
    ex_skip6 = bio.madgwick_skip_report(ex, marg=False)
    ex_skip9 = bio.madgwick_skip_report(ex, marg=True)
    check_skips("madgwick6d", ex, ex_out["madgwick6d"], ex_skip6["zero_gyr"])
    check_skips("madgwick9d", ex, ex_out["madgwick9d"], ex_skip9["zero_gyr"])

    # C++ vs pure-Python VQF on the excerpt, and Ts sensitivity.
    py6, _ = bio.run_vqf(ex, nine_d=False, python=True)
    py9, _ = bio.run_vqf(ex, nine_d=True, python=True)
    d_py6 = float(np.abs(py6 - ex_out["vqf6d"]).max())
    d_py9 = float(np.abs(py9 - ex_out["vqf9d"]).max())
    alt6, _ = bio.run_vqf(ex, nine_d=False, ts=ts07)
    d_ts6 = float(np.abs(alt6 - ex_out["vqf6d"]).max())
    # 6D quaternion of a 9D-fed instance vs the 6D-only instance
    import vqf as _vqf
    f9 = _vqf.VQF(ex_ts)
    q6_of9 = np.empty((ex.n, 4))
    for i in range(ex.n):
        f9.update(ex.gyr[i], ex.acc[i], ex.mag[i])
        q6_of9[i] = f9.getQuat6D()
    d_6of9 = float(np.abs(q6_of9 - ex_out["vqf6d"]).max())
    print(f"excerpt VQF Ts = {ex_ts!r}; max|PyVQF-VQF| 6D {d_py6:.3e}, 9D {d_py9:.3e}; "
          f"Ts={ts07!r} instead: 6D max diff {d_ts6:.3e}; 6D of 9D-fed instance diff {d_6of9:.3e}")
    print(f"excerpt Madgwick zero-gyro skips (excerpt-relative rows): {ex_skip6['zero_gyr']}")

    # ---------------- whole trials ----------------
    trial_info = {}
    ecompass_check = []  # |NWU->ENU(ecompass 'NED') - ecompass 'ENU'| per trial
    for pp in bio.TRIALS:
        t0 = time.time()
        tr = full07 if pp == EXCERPT_TRIAL else bio.load_trial(pp, args.data)
        rows = list(range(0, tr.n, args.stride))
        if rows[-1] != tr.n - 1:
            rows.append(tr.n - 1)
        outs = {}
        for name in FILTERS:
            outs[name] = run_filter(name, tr)
            write_csv(os.path.join(peers_dir, f"{pp}_{name}.csv"), tr, outs[name], rows)
        s6 = bio.madgwick_skip_report(tr, marg=False)
        s9 = bio.madgwick_skip_report(tr, marg=True)
        check_skips("madgwick6d", tr, outs["madgwick6d"], s6["zero_gyr"])
        check_skips("madgwick9d", tr, outs["madgwick9d"], s9["zero_gyr"])
        dts = np.diff(tr.t)
        from ahrs.common.orientation import ecompass
        q_enu = bio.nwu_to_enu(outs["madgwick9d"][0])
        q_ecu = ecompass(tr.acc[0], tr.mag[0], frame="ENU", representation="quaternion")
        ecompass_check.append(min(np.abs(q_enu - q_ecu).max(), np.abs(q_enu + q_ecu).max()))
        trial_info[pp] = dict(folder=tr.folder, n=tr.n, ts=bio.median_dt(tr.t),
                              dt_min=float(dts.min()), dt_max=float(dts.max()),
                              q06=outs["madgwick6d"][0], q09=outs["madgwick9d"][0],
                              skip6=s6, skip9=s9, rows=len(rows))
        print(f"trial {pp}: n={tr.n} Ts={trial_info[pp]['ts']!r} zero-gyro samples "
              f"{len(s6['zero_gyr'])} at {s6['zero_gyr']}; zero acc {len(s6['zero_acc'])}, "
              f"zero mag {len(s9['zero_mag'])}  ({time.time() - t0:.1f} s)")

    # ---------------- manifest ----------------
    today = datetime.date.today().isoformat()
    m = []
    m.append("# Machine-readable companion of README.md (generated by tools/reference/make_peer_fixtures.py).")
    m.append("# Data derived from BROAD (Laidig, Caruso, Cereatti, Seel, Data 6(7):72, 2021), CC BY 4.0.")
    m.append(f'generated = "{today}"')
    m.append("[versions]")
    for k, v in versions.items():
        m.append(f'{k} = "{v}"')
    m.append("[madgwick]")
    m.append(f"gain_6d = {bio.GAIN_IMU!r}")
    m.append(f"gain_9d = {bio.GAIN_MARG!r}")
    m.append('q0_6d_rule = "ahrs.common.orientation.acc2q(acc[0])"')
    m.append("q0_9d_rule = \"ahrs.common.orientation.ecompass(acc[0], mag[0], frame='NED', "
             "representation='quaternion')  # yields North-West-Up\"")
    m.append('dt_rule = "t[i] - t[i-1] (f64 difference of the parsed time_s values)"')
    m.append('earth_frame = "NWU"')
    m.append("[vqf]")
    m.append('ts_rule = "numpy.median(numpy.diff(t)) of the run\'s own samples"')
    m.append('earth_frame_9d = "ENU"')
    m.append('earth_frame_6d = "z up, heading arbitrary (starts at identity)"')
    m.append("[excerpt]")
    m.append(f'source_trial = "{full07.folder}"')
    m.append(f"first_row = {start}  # 0-based data row of the source imu.csv")
    m.append(f"rows = {EXCERPT_LEN}")
    m.append(f"source_file_lines = [{start + 2}, {stop + 1}]  # 1-based, header = line 1")
    m.append(f"movement_onset_row = {first_mov}")
    m.append(f"vqf_ts = {ex_ts!r}")
    m.append(f"madgwick6d_q0 = {toml_list(ex_out['madgwick6d'][0])}")
    m.append(f"madgwick9d_q0 = {toml_list(ex_out['madgwick9d'][0])}")
    m.append(f"zero_gyr_rows = {toml_list(ex_skip6['zero_gyr'])}  # excerpt-relative")
    m.append(f"zero_acc_rows = {toml_list(ex_skip6['zero_acc'])}")
    m.append(f"zero_mag_rows = {toml_list(ex_skip9['zero_mag'])}")
    m.append(f"pyvqf_max_abs_diff_6d = {d_py6!r}")
    m.append(f"pyvqf_max_abs_diff_9d = {d_py9!r}")
    for pp, ti in trial_info.items():
        m.append(f'[trials."{pp}"]')
        m.append(f'folder = "{ti["folder"]}"')
        m.append(f"samples = {ti['n']}")
        m.append(f"stride = {args.stride}")
        m.append(f"rows_written = {ti['rows']}")
        m.append(f"vqf_ts = {ti['ts']!r}")
        m.append(f"dt_min = {ti['dt_min']!r}")
        m.append(f"dt_max = {ti['dt_max']!r}")
        m.append(f"madgwick6d_q0 = {toml_list(ti['q06'])}")
        m.append(f"madgwick9d_q0 = {toml_list(ti['q09'])}")
        m.append(f"zero_gyr_rows = {toml_list(ti['skip6']['zero_gyr'])}")
        m.append(f"zero_acc_rows = {toml_list(ti['skip6']['zero_acc'])}")
        m.append(f"zero_mag_rows = {toml_list(ti['skip9']['zero_mag'])}")
    with open(os.path.join(peers_dir, "manifest.toml"), "w", newline="\n") as fh:
        fh.write("\n".join(m) + "\n")

    # ---------------- READMEs ----------------
    attribution = (
        "Derived from **BROAD** — the Berlin Robust Orientation Estimation Assessment Dataset:\n"
        "D. Laidig, M. Caruso, A. Cereatti, T. Seel, \"BROAD — A Benchmark for Robust Inertial\n"
        "Orientation Estimation\", *Data* 6(7):72, 2021, doi:10.3390/data6070072;\n"
        "data repository <https://github.com/dlaidig/broad>. Licensed under\n"
        "[CC BY 4.0](https://creativecommons.org/licenses/by/4.0/) (full text in `LICENSE`).\n"
        "Changes: converted to the skelfuse IMU CSV layout (by the data provider of this\n"
        "project), then cut / filtered as described below.\n")
    with open(os.path.join(ex_dir, "README.md"), "w", newline="\n") as fh:
        fh.write(f"""# BROAD excerpt (trial {full07.folder})

{attribution}
## What this is

`imu.csv` = the header line plus **{EXCERPT_LEN} consecutive data lines copied verbatim** from
`{full07.folder}/imu.csv`: data rows {start}..{stop - 1} (0-based, header excluded), i.e.
file lines {start + 2}..{stop + 1} (1-based, header = line 1), t = {ex.time_text[0]} .. {ex.time_text[-1]} s.

The excerpt starts {EXCERPT_LEAD_S:g} s (round({EXCERPT_LEAD_S:g}/Ts) = {first_mov - start} samples) before the
movement phase begins (truth.csv `movement` goes 0 -> 1 at data row {first_mov}), so it holds
the end of the rest phase and then fast rotations ({int(ex.movement.sum())} of the {EXCERPT_LEN} samples
are in the movement phase).

Columns: `time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,mag_x,mag_y,mag_z` — s, m/s², rad/s,
µT; sensor frame; ~285.714 Hz (nominal dt 0.0035 s).

`truth.csv` = the header plus the same file lines {start + 2}..{stop + 1} of the trial's `truth.csv`,
verbatim: `time_s,qw,qx,qy,qz,movement`, the optical orientation of the IMU (sensor → ENU).

Excerpt row(s) {', '.join(map(str, ex_skip6['zero_gyr'])) or 'none'} (0-based; source row(s) {', '.join(str(start + i) for i in ex_skip6['zero_gyr']) or 'none'}) have an exactly zero gyro vector
(see `../peers/README.md` for why that matters).

Reference filter outputs on this excerpt: `../peers/excerpt_*.csv`. Made by
`tools/reference/make_peer_fixtures.py`.
""")

    def skip_line(pp, ti):
        return (f"| {pp} | {ti['n']} | `{ti['ts']!r}` | {len(ti['skip6']['zero_gyr'])} | "
                f"{', '.join(map(str, ti['skip6']['zero_gyr'])) or '—'} | "
                f"{len(ti['skip6']['zero_acc'])} | {len(ti['skip9']['zero_mag'])} |")

    trial_rows = "\n".join(skip_line(pp, ti) for pp, ti in trial_info.items())
    vers = ", ".join(f"{k} {v}" for k, v in versions.items())
    with open(os.path.join(peers_dir, "README.md"), "w", newline="\n") as fh:
        fh.write(f"""# Peer-filter reference outputs

{attribution}
Generated {today} by

    python3 tools/reference/make_peer_fixtures.py --stride {args.stride}

with {vers}. Do not edit by hand; re-run the script. `manifest.toml` holds the same
facts in machine-readable form (Ts, q0, zero-gyro rows per run).

## Files

| file | content |
|---|---|
| `excerpt_<f>.csv` | filter `f` run on `../broad_excerpt/imu.csv` **alone** (starts at its first line), every sample; columns `time_s,qw,qx,qy,qz` |
| `<pp>_<f>.csv` | filter `f` run over the **whole** BROAD trial `pp` (02, 07, 16, 25, 31 = folder prefix in `/work/shared/data/broad`); only rows 0, {args.stride}, {2 * args.stride}, … and the last row written; columns `index,time_s,qw,qx,qy,qz`, `index` = 0-based data row of `imu.csv` |
| `manifest.toml` | per-run Ts, q0, zero-gyro rows, versions |

`f` ∈ `madgwick6d`, `madgwick9d`, `vqf6d`, `vqf9d`. `time_s` is copied verbatim from imu.csv;
quaternions `[w, x, y, z]` are Python `repr()` of the float64 (shortest text that parses back
to the identical double, ≤ 17 significant digits). Row *i* is the state after sample *i*.

## How each filter was run

All inputs in SI units straight from imu.csv (gyr rad/s, acc m/s², mag µT), parsed with
Python `float()` (correctly rounded, same as Rust `str::parse::<f64>`).

### ahrs 0.4.0 `ahrs.filters.Madgwick` — `madgwick6d` (gain 0.033), `madgwick9d` (gain 0.041)

* Object `Madgwick(gain=g, Dt=Ts)` (no data arrays → no batch run), then a Python loop:
  `Q[i] = f.updateIMU(Q[i-1], gyr[i], acc[i], dt=t[i]-t[i-1])` or
  `Q[i] = f.updateMARG(Q[i-1], gyr[i], acc[i], mag[i], dt=t[i]-t[i-1])`, i ≥ 1.
  dt is the **real per-sample step**, the f64 difference of the parsed times (on BROAD it
  varies only by float noise around 0.0035 s: min/max per trial in `manifest.toml`).
* **q0 rule (row 0)** — exactly what ahrs batch mode (`Madgwick._compute_all`) uses; sample 0
  is *only* used to initialise, it is not filtered:
  * 6D: `ahrs.common.orientation.acc2q(acc[0])` — roll = atan2(ay, az),
    pitch = atan2(−ax, √(ay²+az²)) of the normalised acc, yaw = 0;
    q = [cr·cp, sr·cp, cr·sp, −sr·sp] (cr = cos(roll/2) …), normalised.
  * 9D: `ahrs.common.orientation.ecompass(acc[0], mag[0], frame='NED', representation='quaternion')`.
    Despite the name, with an accelerometer that reads +g upwards at rest this gives a
    **North-West-Up** frame: rows of R are Rz = â, Ry = (â × m̂)/|…| (West), Rx = Ry × Rz
    (magnetic North); R maps sensor → earth; q = `chiaverini(R)` (q_w = ½√(tr R + 1),
    q_x = ½·sign(R₂₁−R₁₂)·√(R₀₀−R₁₁−R₂₂+1), …, each radicand clipped to [−1, 3], normalised).
    Batch MARG ignores a `q0=` kwarg and always uses this. It is consistent with the filter's
    NWU frame (checked on the 5 trials: `[cos45°,0,0,sin45°] ⊗ ecompass(…,'NED')` equals
    `ecompass(…, frame='ENU')` to {max(ecompass_check):.0e}).
* **Convention**: Hamilton `[w,x,y,z]`, q rotates sensor-frame vectors into the earth frame
  (v_E = q ⊗ v_S ⊗ q*); earth frame **North-West-Up** (gravity reference +z, magnetic reference
  in the x–z plane). For BROAD's ENU truth: `q_ENU = [cos45°, 0, 0, sin45°] ⊗ q_NWU`.
* **Integration**: q ← normalise(q + dt·(½ q⊗[0,ω] − g·∇f/|∇f|)). ahrs normalises the incoming
  q (`Quaternion(q)`), and the result twice (`Quaternion.__add__` then `/= norm`); expect
  agreement to ~1e-15 per step, not bit-exactness.
* **Quirks of ahrs 0.4.0 (verified on the installed code and by the script)**:
  * `updateIMU` and `updateMARG` both start with `if np.linalg.norm(gyr) == 0: return q.to_array()`:
    a gyro sample that is **exactly** (0,0,0) returns the input q (re-normalised) and **skips the
    accelerometer/magnetometer correction too**. The script asserts Q[i] == Q[i-1] there.
  * `updateIMU`: acc norm 0 → gyro-only integration (`if a_norm > 0:` guards the correction).
  * `updateMARG`: mag norm 0 → `return self.updateIMU(q, gyr, acc)` **without dt** — it uses the
    object's `Dt` (constructor default 0.01 s; here Ts) and the MARG gain; acc norm 0 → gyro-only
    integration (both corrections skipped).
  * The gradient is divided by its norm unguarded (only `|f| > 0` is checked).
  * On BROAD only the zero-gyro case occurs (table below); zero acc / zero mag never.

### vqf 2.1.2 — `vqf6d`, `vqf9d`

* Online C++ class `vqf.VQF(Ts)`, **default parameters**, one instance per output, fed one
  sample at a time: `update(gyr[i], acc[i])` → `getQuat6D()`, or
  `update(gyr[i], acc[i], mag[i])` → `getQuat9D()`. VQF has no initialisation sample: row 0 is
  the state after the first update. Its state starts at identity and the acc low-pass filter
  initialises itself from the first samples.
* **Ts** (fixed sampling time, VQF ignores timestamps) = `numpy.median(numpy.diff(t))` of the
  samples of that run: whole trials `{trial_info['07']['ts']!r}` (all five), excerpt
  `{ex_ts!r}` (the excerpt's own median; using the trial's instead changes the 6D excerpt
  output by at most {d_ts6:.1e}).
* **Convention**: Hamilton `[w,x,y,z]`, q rotates sensor → earth (VQF's ^S_E q).
  9D earth frame = **ENU** (z up; heading set by atan2(m_E,x, m_E,y), i.e. magnetic North on +y).
  6D earth frame = z up with arbitrary heading (the heading the gyro integration started with).
  Zero gyro is harmless in VQF (it only skips the gyro rotation when |ω−bias| ≤ eps); an all-zero
  acc or mag sample is ignored for that correction.
* The 6D quaternion of a 9D-fed instance equals the 6D-only run to {d_6of9:.1e} on the excerpt.
* Cross-check on the excerpt, pure-Python `vqf.PyVQF` vs the C++ `vqf.VQF`:
  max |Δq| 6D = {d_py6:.2e}, 9D = {d_py9:.2e}.

## Zero-gyro samples (Madgwick skips), per run

Rows i ≥ 1 with gyr exactly (0,0,0) — Madgwick 6D and 9D both return q unchanged there.

| run | samples | VQF Ts | zero-gyro count | rows (0-based) | zero-acc | zero-mag |
|---|---|---|---|---|---|---|
| excerpt (07 rows {start}..{stop - 1}) | {ex.n} | `{ex_ts!r}` | {len(ex_skip6['zero_gyr'])} | {', '.join(map(str, ex_skip6['zero_gyr'])) or '—'} | {len(ex_skip6['zero_acc'])} | {len(ex_skip9['zero_mag'])} |
{trial_rows}

## Checks

`python3 tools/reference/broad_metrics.py` recomputes the BROAD error figures of these runs
(see tools/reference/README.md for the results against the data README's peer table).
""")

    total = 0
    for d in (peers_dir, ex_dir):
        for fn in os.listdir(d):
            total += os.path.getsize(os.path.join(d, fn))
    print(f"wrote fixtures to {peers_dir} and {ex_dir}: {total / 1e6:.2f} MB total")
    return 0


if __name__ == "__main__":
    sys.exit(main())
