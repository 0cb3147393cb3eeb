"""Monte Carlo of simulated benches: many seeds of one bench configuration at once.

A `Config` says what a bench experiment is (site, attitude and its draws, the sensor, the
base, leveling and control windows, the sample rate); `records` draws `n_seeds` of it from
one key, mapped over the seeds inside one `eqx.filter_jit` program, so that every caller of
the same configuration (tests, notebooks, benchmarks) shares one compilation and no caller
writes its own loop over seeds to build records. `readout_errors` runs a read-out over the
seeds and subtracts the truth.

Seed i gets `jax.random.fold_in(key, i)`, split into five: the sensor's draw (when `sensor`
is a function of a key, e.g. `simulate.bins_tek_errors`), the attitude's draw, the base's
motion, the sensor noise, the vibration. A seed's record depends on its own key only, so it
is the same whichever `n_seeds` it is drawn among.

Why in `sim`: a record needs the navigation core (`nav`) and the bench (`simulate`) only;
the read-out and the truth it is compared with (the effective bias of `calib.calibrate`)
are the caller's, passed in as functions, so calibration, tuning, notebooks and benchmarks
above can all use it. `tuning.tune.monte_carlo` keeps its own differentiable program (its
records are drawn inside the gradient, with the gains traced).
"""

from collections.abc import Callable
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..nav.imu import ImuErrors, apply_errors
from . import simulate


class Wander(NamedTuple):
    """A base that tilts and yaws as a first-order Gauss-Markov process per axis
    (`simulate.base_wander_increments`): std of the tilt about East and North and of the
    yaw [arcsec], correlation time [s]."""

    tilt_arcsec: float = 20.0
    yaw_arcsec: float = 20.0
    tau_s: float = 30.0


class Config(NamedTuple):
    """One bench experiment (degrees, metres, seconds, Hz at the edges, as `simulate.bench`).

    **Fields:**
    - lat_deg, lon_deg, alt_m: the site.
    - roll_deg, pitch_deg, heading_deg: the bench's attitude (the mean of its draws).
    - tilt_std_deg, heading_std_deg: per-seed normal draws of roll and pitch, and of the
      heading, about that attitude [deg] (0: the same attitude every seed).
    - align_s, control_s: leveling and control windows [s]; the record lasts their sum.
    - rate_hz: sample rate [Hz].
    - wander: a `Wander` of the base, or None for a quiet base.
    - vibration_m_s: a horizontal base velocity white from sample to sample, along body x
      and y (the accelerometers sense its differences) [m/s]; 0 for none. Its spectral
      density scales with 1/rate_hz: keep the rate when comparing with another record.
    """

    lat_deg: float = 55.75
    lon_deg: float = 37.62
    alt_m: float = 150.0
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    heading_deg: float = 0.0
    tilt_std_deg: float = 0.0
    heading_std_deg: float = 0.0
    align_s: float = 60.0
    control_s: float = 60.0
    rate_hz: float = 100.0
    wander: Wander | None = None
    vibration_m_s: float = 0.0

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def duration_s(self) -> float:
        return self.align_s + self.control_s

    @property
    def n_samples(self) -> int:
        return int(round(self.duration_s * self.rate_hz))

    def bench(self) -> simulate.Bench:
        """The mean bench (no draw)."""
        return simulate.bench(
            self.lat_deg, self.lon_deg, self.alt_m, self.roll_deg, self.pitch_deg,
            self.heading_deg,
        )  # fmt: skip


class Records(eqx.Module):
    """`n_seeds` simulated bench records of one `Config`, seed axis first.

    **Fields:**
    - bench: the `simulate.Bench` of each seed (its fields of shape (n_seeds,)).
    - errs: the `ImuErrors` of each seed (fields with a leading seed axis).
    - dtheta, dv: the increments (n_seeds, n, 3) [rad], [m/s].
    - config: the `Config` they were drawn from.
    """

    bench: simulate.Bench
    errs: ImuErrors
    dtheta: Float[Array, "s n 3"]
    dv: Float[Array, "s n 3"]
    config: Config = eqx.field(static=True)

    @property
    def n_seeds(self) -> int:
        return self.dtheta.shape[0]

    def seed(self, i: int) -> tuple[simulate.Bench, ImuErrors, jax.Array, jax.Array]:
        """The bench, errors, dtheta and dv of seed `i`."""
        pick = lambda x: x[i]
        return (
            jax.tree.map(pick, self.bench),
            jax.tree.map(pick, self.errs),
            self.dtheta[i],
            self.dv[i],
        )


def records(
    config: Config, sensor: ImuErrors | Callable[[jax.Array], ImuErrors], n_seeds: int, key
) -> Records:
    """Draw `n_seeds` records of `config` (module docstring for the keys).

    One compiled program per configuration and sensor function, whatever the number of
    seeds (`chunk_seeds`): `config` and a function `sensor` are static (a module-level function
    keeps its compilation, a lambda made anew at each call compiles anew), an `ImuErrors`
    sensor is traced.

    **Arguments:**
    - config: the `Config`.
    - sensor: the sensor's errors, the same for every seed (only the noise is new), or a
      function of a key giving each seed its own (`simulate.bins_tek_errors`).
    - n_seeds: number of records.
    - key: a `jax.random` key.

    **Returns:** `Records`.
    """
    if not (isinstance(n_seeds, int | np.integer) and n_seeds >= 1):
        raise ValueError(f"montecarlo.records: n_seeds must be a positive integer, got {n_seeds!r}")
    if not config.n_samples >= 1:
        raise ValueError(
            f"montecarlo.records: {config.duration_s:g} s at {config.rate_hz:g} Hz holds no sample"
        )
    n, chunk = int(n_seeds), chunk_seeds(config)
    chunks = [_records(config, sensor, key, jnp.asarray(i0)) for i0 in range(0, n, chunk)]
    # joined in NumPy: an XLA concatenation would compile for every number of chunks
    join = lambda *x: jnp.asarray(np.concatenate([np.asarray(c) for c in x])[:n])
    bench, errs, dtheta, dv = jax.tree.map(join, *chunks)
    return Records(bench, errs, dtheta, dv, config)


def chunk_seeds(config: Config) -> int:
    """Seeds per compiled call of `records`: it runs its program on this many seeds at a
    time (the last call's surplus seeds are dropped), so that the program's shapes depend
    on the configuration only and every number of seeds shares one compilation. At most 16,
    and at most 2^22 samples (a chunk's increments then stay below 200 MB)."""
    return int(min(16, max(1, 2**22 // config.n_samples)))


@eqx.filter_jit
def _records(config: Config, sensor, key, i0):
    c = config
    n, dt = c.n_samples, c.dt
    d = jnp.pi / 180.0
    # seed i's key depends on i only, not on n_seeds (module docstring)
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(i0 + jnp.arange(chunk_seeds(c)))

    def one(k):
        k_sensor, k_att, k_base, k_noise, k_vib = jax.random.split(k, 5)
        errs = sensor(k_sensor) if callable(sensor) else sensor
        draw = jax.random.normal(k_att, (3,))
        b = simulate.bench(c.lat_deg, c.lon_deg, c.alt_m)
        b = eqx.tree_at(
            lambda x: (x.roll, x.pitch, x.heading),
            b,
            (
                (c.roll_deg + c.tilt_std_deg * draw[0]) * d,
                (c.pitch_deg + c.tilt_std_deg * draw[1]) * d,
                (c.heading_deg + c.heading_std_deg * draw[2]) * d,
            ),
        )
        if c.wander is None:
            th, dv = simulate.bench_increments(b, n, dt)
        else:
            arcsec = d / 3600.0
            w = c.wander
            th, dv = simulate.base_wander_increments(
                b, k_base, n, dt, tilt_rad=w.tilt_arcsec * arcsec,
                yaw_rad=w.yaw_arcsec * arcsec, tau_s=w.tau_s,
            )  # fmt: skip
        if c.vibration_m_s > 0.0:
            v = c.vibration_m_s * jax.random.normal(k_vib, (n + 1, 2))
            dv = dv.at[:, :2].add(jnp.diff(v, axis=0))
        th, dv = apply_errors(errs, th, dv, dt, k_noise)
        return b, errs, th, dv

    # lax.map, not vmap: the program holds one seed's draws and scans, which XLA compiles
    # faster than their batched form (the threefry draws and the Gauss-Markov scans over a
    # seed axis; the compile times are in benchmarks/RESULTS.md), and the seeds' records cost
    # no more to run one after another
    return jax.lax.map(one, keys)


class Errors(NamedTuple):
    """What `readout_errors` returns, seed axis first: estimate - truth (n_seeds, ...),
    the estimate's reported 1-sigma where the read-out gives one (else None), and the
    read-out's own results (a list, one per seed)."""

    error: np.ndarray
    std: np.ndarray | None
    results: list


def readout_errors(recs: Records, readout: Callable, truth: Callable) -> Errors:
    """Run `readout` on every seed of `recs` and compare it with `truth`.

    The read-out is any calibration of one record (Python, not traced: the package's
    read-outs choose windows and noise models from the data), called once per seed on that
    seed's arrays; the records themselves were drawn in one program (`records`), and the
    truth is computed for all seeds at once (vmapped).

    **Arguments:**
    - recs: `Records`.
    - readout: readout(bench, dtheta, dv, dt) -> an estimate [any unit], or a result with
      `bias_rad_s` (and `std_rad_s`), as `calib.calibrate.calibrate_control` returns.
    - truth: truth(bench, errs) -> what the estimate should be, in its unit, a JAX function
      of one seed's bench and errors (e.g.
      `lambda b, e: calibrate.effective_bias(e, b.c_nb, b.lat)`).

    **Returns:** `Errors`.
    """
    # one transfer to the host, then each seed's arrays from it: slicing the batched device
    # arrays seed by seed would dispatch one operation per field and seed
    bench, errs, dtheta, dv = jax.tree.map(
        np.asarray, (recs.bench, recs.errs, recs.dtheta, recs.dv)
    )
    want = np.asarray(jax.vmap(truth)(recs.bench, recs.errs))
    err, std, results = [], [], []
    for i in range(recs.n_seeds):
        b, e = jax.tree.map(lambda x: jnp.asarray(x[i]), (bench, errs))
        r = readout(b, jnp.asarray(dtheta[i]), jnp.asarray(dv[i]), recs.config.dt)
        err.append(np.asarray(getattr(r, "bias_rad_s", r)) - want[i])
        s = getattr(r, "std_rad_s", None)
        std.append(None if s is None else np.asarray(s))
        results.append(r)
    sig = None if any(s is None for s in std) else np.array(std)
    return Errors(np.array(err), sig, results)


__all__ = ["Config", "Wander", "Records", "records", "chunk_seeds", "Errors", "readout_errors"]
