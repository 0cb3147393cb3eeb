"""The baseline of benchmarks/bench_navigate.py: a straightforward JAX script doing the job of
`binscal navigate LOG --vertical hold --out NAV.csv` on an increments log in RFU axes.

NumPy `loadtxt`, one `lax.scan` of a simple mechanization (first-order attitude update, no
coning/sculling, Earth rate + transport rate + gravity, vertical held), the Euler angles, and
`np.savetxt` of the navigation-output columns. No validation, no checks: what a user would
write in an afternoon, to measure our whole process against.

    python benchmarks/plain_navigate.py LOG.csv NAV.csv
"""

import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

A, E2, OMEGA = 6378137.0, 6.69437999014e-3, 7.292115e-5


def gravity(lat, h):
    s2 = jnp.sin(lat) ** 2
    g0 = 9.7803253359 * (1 + 0.00193185265241 * s2) / jnp.sqrt(1 - E2 * s2)
    return g0 * (1 - 2 * h / A)


def quat_mul(p, q):
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    w = pw * qw - px * qx - py * qy - pz * qz
    x = pw * qx + px * qw + py * qz - pz * qy
    y = pw * qy - px * qz + py * qw + pz * qx
    z = pw * qz + px * qy - py * qx + pz * qw
    return jnp.stack([w, x, y, z])


def rotvec_quat(r):
    a = jnp.sqrt(jnp.sum(r**2) + 1e-300)
    return jnp.concatenate([jnp.cos(a / 2)[None], jnp.sin(a / 2) / a * r])


def dcm(q):
    w, x, y, z = q
    r0 = [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]
    r1 = [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]
    r2 = [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]
    return jnp.array([r0, r1, r2])


def euler(q):
    c = dcm(q)  # C_nb = Rz(-heading) Rx(pitch) Ry(roll), ENU / RFU
    pitch = jnp.arcsin(c[2, 1])
    roll = jnp.arctan2(-c[2, 0], c[2, 2])
    heading = jnp.arctan2(c[0, 1], c[1, 1])
    return jnp.stack([roll, pitch, heading])


def initial_quat(roll, pitch, heading):
    cr, sr, cp, sp, ch, sh = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(heading), np.sin(heading))  # fmt: skip
    rz = np.array([[ch, sh, 0], [-sh, ch, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    ry = np.array([[cr, 0, sr], [0, 1, 0], [-sr, 0, cr]])
    c = rz @ rx @ ry
    w = np.sqrt(1 + np.trace(c)) / 2
    return np.array([w, (c[2, 1] - c[1, 2]) / (4 * w), (c[0, 2] - c[2, 0]) / (4 * w),
                     (c[1, 0] - c[0, 1]) / (4 * w)])  # fmt: skip


@jax.jit
def navigate(q0, llh0, dth, dv, dt):
    def step(carry, x):
        q, v, llh = carry
        lat, h = llh[0], llh[2]
        s = 1 - E2 * jnp.sin(lat) ** 2
        rn = A / jnp.sqrt(s)
        rm = rn * (1 - E2) / s
        w_ie = OMEGA * jnp.stack([0.0, jnp.cos(lat), jnp.sin(lat)])
        w_en = jnp.stack([-v[1] / (rm + h), v[0] / (rn + h), v[0] * jnp.tan(lat) / (rn + h)])
        f = dcm(q) @ x[3:]
        g = jnp.stack([0.0, 0.0, -gravity(lat, h)])
        v = v + f + (g - jnp.cross(2 * w_ie + w_en, v)) * dt
        v = v.at[2].set(0.0)
        llh = llh + dt * jnp.stack([v[1] / (rm + h), v[0] / ((rn + h) * jnp.cos(lat)), 0.0])
        q = quat_mul(rotvec_quat(-(w_ie + w_en) * dt), quat_mul(q, rotvec_quat(x[:3])))
        q = q / jnp.linalg.norm(q)
        return (q, v, llh), jnp.concatenate([llh, v, euler(q)])

    _, rows = jax.lax.scan(step, (q0, jnp.zeros(3), llh0), jnp.concatenate([dth, dv], axis=1))
    first = jnp.concatenate([llh0, jnp.zeros(3), euler(q0)])
    return jnp.concatenate([first[None], rows])


def main(log, out):
    side = json.loads(Path(log).with_suffix(".json").read_text())
    data = np.loadtxt(log, delimiter=",", skiprows=1)
    t, dth, dv = data[:, 0], data[:, 1:4], data[:, 4:7]
    dt = 1.0 / side["sample_rate_hz"]
    d = np.pi / 180
    q0 = initial_quat(side["roll_deg"] * d, side["pitch_deg"] * d, side["heading_deg"] * d)
    llh0 = np.array([side["latitude_deg"] * d, side["longitude_deg"] * d, side["altitude_m"]])
    rows = np.asarray(navigate(q0, llh0, dth, dv, dt))
    time = np.concatenate([[t[0] - dt], t])
    eul = np.degrees(rows[:, 6:9])
    eul[:, 2] %= 360.0
    table = np.column_stack([time, np.degrees(rows[:, 0]), np.degrees(rows[:, 1]), rows[:, 2],
                             rows[:, 3:6], eul])  # fmt: skip
    fmts = ["%.9f", "%.13f", "%.13f", "%.9f"] + ["%.12f"] * 6
    header = "time,lat_deg,lon_deg,alt_m,v_east,v_north,v_up,roll_deg,pitch_deg,heading_deg"
    np.savetxt(out, table, delimiter=",", fmt=fmts, header=header, comments="")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
