"""Shared helpers for the BROAD reference tools (loading trials, running the
peer filters exactly the way the fixtures are made, quaternion maths).

Used by make_peer_fixtures.py, broad_metrics.py and ../bench/peer_speed.py.
Nothing here writes files.

Data: BROAD — Berlin Robust Orientation Estimation Assessment Dataset,
D. Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD — A Benchmark for Robust
Inertial Orientation Estimation", Data 6(7):72, 2021, doi:10.3390/data6070072,
https://github.com/dlaidig/broad, licence CC BY 4.0.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

# Pinned peer versions. The scripts refuse to run with anything else unless
# --allow-other-versions is given (the fixtures must be reproducible).
PINNED = {"ahrs": "0.4.0", "vqf": "2.1.2", "imufusion": "1.3.3"}

DEFAULT_DATA = "/work/shared/data/broad"
TRIALS = {
    "02": "02_undisturbed_slow_rotation_B",
    "07": "07_undisturbed_fast_rotation_B",
    "16": "16_undisturbed_fast_translation_B",
    "25": "25_disturbed_tapping_B",
    "31": "31_disturbed_stationary_magnet_D",
}

GAIN_IMU = 0.033
GAIN_MARG = 0.041


def installed_versions() -> dict:
    import importlib.metadata as md
    import platform

    out = {"python": platform.python_version(), "numpy": np.__version__}
    for dist, key in (("AHRS", "ahrs"), ("vqf", "vqf"), ("imufusion", "imufusion")):
        try:
            out[key] = md.version(dist)
        except md.PackageNotFoundError:
            out[key] = "missing"
    return out


def check_versions(allow_other: bool = False) -> dict:
    v = installed_versions()
    bad = {k: (v.get(k), want) for k, want in PINNED.items() if v.get(k) != want}
    if bad and not allow_other:
        raise SystemExit(f"peer package versions differ from the pinned ones: {bad} "
                         "(pass --allow-other-versions to run anyway)")
    return v


@dataclass
class Trial:
    prefix: str
    folder: str
    header: str                      # imu.csv header line (no newline)
    lines: list                      # imu.csv data lines, verbatim (no newline)
    time_text: list                  # time_s column as text, verbatim
    t: np.ndarray                    # (N,)   s
    acc: np.ndarray                  # (N,3)  m/s^2
    gyr: np.ndarray                  # (N,3)  rad/s
    mag: np.ndarray                  # (N,3)  uT
    truth_q: np.ndarray = field(default=None)    # (N,4) ENU, NaN where lost
    movement: np.ndarray = field(default=None)   # (N,) bool

    @property
    def n(self) -> int:
        return len(self.t)

    def slice(self, start: int, stop: int) -> "Trial":
        s = slice(start, stop)
        return Trial(self.prefix, self.folder, self.header, self.lines[s], self.time_text[s],
                     self.t[s].copy(), self.acc[s].copy(), self.gyr[s].copy(), self.mag[s].copy(),
                     None if self.truth_q is None else self.truth_q[s].copy(),
                     None if self.movement is None else self.movement[s].copy())


def _parse_csv(path: str):
    """Parse with Python float() (correctly rounded, same result as Rust's
    str::parse::<f64>) and keep the raw lines."""
    with open(path, "r", newline="") as fh:
        text = fh.read().splitlines()
    header = text[0]
    lines = [ln for ln in text[1:] if ln.strip()]
    rows = [ln.split(",") for ln in lines]
    return header, lines, rows


def load_trial(prefix: str, data_dir: str = DEFAULT_DATA, with_truth: bool = True) -> Trial:
    folder = TRIALS[prefix]
    header, lines, rows = _parse_csv(os.path.join(data_dir, folder, "imu.csv"))
    want = "time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,mag_x,mag_y,mag_z"
    if header != want:
        raise ValueError(f"{folder}/imu.csv: unexpected header {header!r}")
    arr = np.array([[float(x) for x in r] for r in rows], dtype=np.float64)
    tr = Trial(prefix, folder, header, lines, [r[0] for r in rows],
               np.ascontiguousarray(arr[:, 0]), np.ascontiguousarray(arr[:, 1:4]),
               np.ascontiguousarray(arr[:, 4:7]), np.ascontiguousarray(arr[:, 7:10]))
    if with_truth:
        th, _, trows = _parse_csv(os.path.join(data_dir, folder, "truth.csv"))
        if th != "time_s,qw,qx,qy,qz,movement":
            raise ValueError(f"{folder}/truth.csv: unexpected header {th!r}")
        tarr = np.array([[float(x) for x in r] for r in trows], dtype=np.float64)
        if len(tarr) != tr.n or not np.array_equal(tarr[:, 0], tr.t):
            raise ValueError(f"{folder}: truth.csv time column differs from imu.csv")
        tr.truth_q = np.ascontiguousarray(tarr[:, 1:5])
        tr.movement = tarr[:, 5] == 1.0
    return tr


def median_dt(t: np.ndarray) -> float:
    """VQF sampling time rule: median of the per-sample differences t[i]-t[i-1]."""
    return float(np.median(np.diff(t)))


# --------------------------------------------------------------------------
# Quaternion helpers ([w, x, y, z], Hamilton product)
# --------------------------------------------------------------------------

def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product, row-wise for (N,4) or (4,) inputs (broadcasting)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def qconj(q: np.ndarray) -> np.ndarray:
    q = np.array(q, dtype=float, copy=True)
    q[..., 1:] *= -1.0
    return q


# q_ENU = Q_NWU_TO_ENU ⊗ q_NWU  (rotation by +90° about the vertical axis)
Q_NWU_TO_ENU = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])


def nwu_to_enu(q_nwu: np.ndarray) -> np.ndarray:
    return qmul(Q_NWU_TO_ENU, q_nwu)


# --------------------------------------------------------------------------
# Peer runners — these define the fixtures. Keep them in sync with the README.
# --------------------------------------------------------------------------

def madgwick_q0(acc0: np.ndarray, mag0: np.ndarray | None) -> np.ndarray:
    """Initial quaternion exactly as ahrs 0.4.0 Madgwick._compute_all (batch
    mode) chooses it when no q0 is passed:
      IMU : ahrs.common.orientation.acc2q(acc[0])
      MARG: ahrs.common.orientation.ecompass(acc[0], mag[0], frame='NED',
            representation='quaternion')   (batch MARG ignores a q0 kwarg)."""
    from ahrs.common.orientation import acc2q, ecompass
    if mag0 is None:
        return np.asarray(acc2q(np.array(acc0, dtype=float)), dtype=float)
    return np.asarray(ecompass(np.array(acc0, dtype=float), np.array(mag0, dtype=float),
                               frame="NED", representation="quaternion"), dtype=float)


def madgwick_skip_report(tr: Trial, marg: bool) -> dict:
    """Samples i >= 1 on which ahrs 0.4.0 Madgwick does not do a full update.

    updateIMU / updateMARG:  `if np.linalg.norm(gyr) == 0: return q` (q is only
      re-normalised by the Quaternion() constructor; no acc/mag correction).
    updateIMU:  `if a_norm > 0:` guards the accelerometer correction (zero acc
      -> pure gyro integration).
    updateMARG: `if np.linalg.norm(mag) == 0: return self.updateIMU(q, gyr, acc)`
      -- NOTE: called WITHOUT dt, so it uses the object's Dt (constructor
      default 0.01 s!) -- and `if a_norm > 0:` guards both corrections.
    """
    g0 = np.where(np.linalg.norm(tr.gyr, axis=1) == 0)[0]
    a0 = np.where(np.linalg.norm(tr.acc, axis=1) == 0)[0]
    m0 = np.where(np.linalg.norm(tr.mag, axis=1) == 0)[0]
    g0, a0, m0 = g0[g0 >= 1], a0[a0 >= 1], m0[m0 >= 1]
    rep = {"zero_gyr": g0.tolist(), "zero_acc": [int(i) for i in a0 if i not in set(g0)]}
    if marg:
        rep["zero_mag"] = [int(i) for i in m0 if i not in set(g0)]
    return rep


def run_madgwick(tr: Trial, marg: bool, gain: float | None = None,
                 per_sample_dt: bool = True, dt_const: float | None = None) -> np.ndarray:
    """ahrs 0.4.0 Madgwick, sample by sample.

    Row 0 = q0 (sample 0 only initialises), row i = update(row i-1, sample i,
    dt = t[i]-t[i-1]) if per_sample_dt else dt_const. The object is built with
    Dt = median dt so that the dt-less fallback inside updateMARG (zero mag)
    would use a sensible step (never triggered on BROAD)."""
    from ahrs.filters import Madgwick
    if gain is None:
        gain = GAIN_MARG if marg else GAIN_IMU
    ts = median_dt(tr.t)
    f = Madgwick(gain=gain, Dt=ts)
    assert f.gain == gain
    n = tr.n
    Q = np.empty((n, 4))
    Q[0] = madgwick_q0(tr.acc[0], tr.mag[0] if marg else None)
    t, gyr, acc, mag = tr.t, tr.gyr, tr.acc, tr.mag
    for i in range(1, n):
        dt = (t[i] - t[i - 1]) if per_sample_dt else dt_const
        if marg:
            Q[i] = f.updateMARG(Q[i - 1], gyr[i], acc[i], mag[i], dt=dt)
        else:
            Q[i] = f.updateIMU(Q[i - 1], gyr[i], acc[i], dt=dt)
    return Q


def run_madgwick_batch(tr: Trial, marg: bool, gain: float | None = None,
                       dt: float | None = None) -> np.ndarray:
    """ahrs batch mode: Madgwick(gyr=, acc=[, mag=], Dt=const)."""
    from ahrs.filters import Madgwick
    if gain is None:
        gain = GAIN_MARG if marg else GAIN_IMU
    dt = median_dt(tr.t) if dt is None else dt
    kw = dict(gyr=tr.gyr, acc=tr.acc, gain=gain, Dt=dt)
    if marg:
        kw["mag"] = tr.mag
    return np.asarray(Madgwick(**kw).Q)


def run_vqf(tr: Trial, nine_d: bool, ts: float | None = None, python: bool = False):
    """vqf 2.1.2 online filter (C++ class vqf.VQF, or pure-Python vqf.PyVQF),
    default parameters, fixed sampling time Ts (default: median dt), fed one
    sample at a time. Row i = getQuat6D()/getQuat9D() AFTER update(sample i)
    (VQF has no separate initialisation sample). Returns (Q, bias) where bias
    is getBiasEstimate()[0] after each sample."""
    import vqf
    ts = median_dt(tr.t) if ts is None else ts
    f = vqf.PyVQF(ts) if python else vqf.VQF(ts)
    n = tr.n
    Q = np.empty((n, 4))
    B = np.empty((n, 3))
    gyr, acc, mag = tr.gyr, tr.acc, tr.mag
    get = f.getQuat9D if nine_d else f.getQuat6D
    for i in range(n):
        if nine_d:
            f.update(gyr[i], acc[i], mag[i])
        else:
            f.update(gyr[i], acc[i])
        Q[i] = get()
        B[i] = f.getBiasEstimate()[0]
    return Q, B


def run_imufusion_6d(tr: Trial) -> np.ndarray:
    """imufusion 1.3.3 Ahrs() with its defaults, update_no_magnetometer(gyr in
    deg/s, acc in g = m/s^2 / 9.81). This version's update takes no dt
    argument: the sample period is set once with set_sample_period(median dt).
    Convention NWU. Row i = quaternion after sample i."""
    import imufusion
    G = 9.81
    ts = median_dt(tr.t)
    a = imufusion.Ahrs()
    a.set_sample_period(ts)
    gd = np.degrees(tr.gyr)
    ag = tr.acc / G
    Q = np.empty((tr.n, 4))
    for i in range(tr.n):
        a.update_no_magnetometer(gd[i], ag[i])
        Q[i] = a.get_quaternion()
    return Q
