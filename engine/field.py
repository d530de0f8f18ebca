"""The dynamic neural field of equation 1 of the paper, batched, integrated with Euler steps.

    tau du(x,t)/dt = -u + sum_y w(x - y) f[u(y)] + h + s(x,t)

State ``u`` is shaped ``(*batch_shape, size)`` so many fields (trials, conditions, the 100 cases
of the cross-validation suite) step together as one array program. The Euler update uses the
previous state's output (ordinary explicit Euler, as COSIVINA and cedar do):

    u <- u + (dt / tau) (-u + h + s + W f(u)) + (sqrt(dt) / tau) * noise * xi,   xi ~ N(0, 1)

The noise term is COSIVINA's convention: a white-noise input of strength ``noise`` whose effect
per step scales with sqrt(dt), so results do not depend on the step size.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from threadpoolctl import threadpool_limits

from engine.output import OutputFunction

# The engine's matrix products are small (36 x 36, batches of at most a few thousand rows), and
# trials run in parallel processes: BLAS threads only add synchronisation, and on a busy 2-core
# machine they cut the batched field's speed by up to 4x. One BLAS thread per process, set here,
# where every computation that multiplies matrices starts, rather than at `import engine`, which
# every `bindbot` command (even --help) pays for.
threadpool_limits(limits=1, user_api="blas")


class Field:
    """A batch of 1-D Amari fields sharing size and output function.

    ``weights`` is one interaction matrix ``(size, size)`` shared by the batch, or one per field
    ``(*batch_shape, size, size)``. ``h``, ``tau`` and ``dt`` are scalars or per-field arrays
    shaped ``batch_shape`` (they broadcast along the field's cells).

    ``circulant=True`` promises that the matrices are circulant (circular fields); per-field
    matrices are then applied as circular convolutions by FFT, as cedar does, which is about
    twice as fast as a stack of matrix products for a batch of 100-cell fields.
    """

    def __init__(
        self,
        weights: np.ndarray,
        *,
        h: float | np.ndarray,
        tau: float | np.ndarray,
        dt: float | np.ndarray,
        output: OutputFunction = OutputFunction(),
        noise: float = 0.0,
        batch_shape: Sequence[int] = (),
        rng: np.random.Generator | None = None,
        circulant: bool = False,
    ) -> None:
        weights = np.asarray(weights, dtype=float)
        if weights.ndim < 2 or weights.shape[-1] != weights.shape[-2]:
            raise ValueError(f"weights: expected (..., size, size), got shape {weights.shape}")
        self.size = weights.shape[-1]
        per_field_weights = weights.ndim > 2
        if per_field_weights:
            batch_shape = weights.shape[:-2]
        self.batch_shape = tuple(batch_shape)
        self.shape = (*self.batch_shape, self.size)
        self.output = output
        self._heaviside = output.kind == "heaviside"  # f is 0 where no cell is above 0
        self.noise = float(noise)
        if self.noise < 0:
            raise ValueError(f"noise: must be >= 0, got {noise}")
        self.rng = rng if rng is not None else np.random.default_rng()

        self._h = _per_field(h, self.batch_shape, "h")
        tau_arr = _per_field(tau, self.batch_shape, "tau")
        dt_arr = _per_field(dt, self.batch_shape, "dt")
        if np.any(np.asarray(tau_arr) <= 0):
            raise ValueError("tau: must be > 0")
        if np.any(np.asarray(dt_arr) <= 0):
            raise ValueError("dt: must be > 0")
        self._rate = dt_arr / tau_arr
        self._noise_gain = self.noise * np.sqrt(dt_arr) / tau_arr
        # (W @ f)[i] for a shared matrix is f @ W.T; keep the transposed copy contiguous.
        self._weights_t = None if per_field_weights else np.ascontiguousarray(weights.T)
        self._weights = weights if per_field_weights and not circulant else None
        # a circulant W is fixed by its first column: W[i, j] = c[(i - j) mod size]
        self._spectrum = np.fft.rfft(weights[..., :, 0], axis=-1) if per_field_weights and circulant else None

        self.u = np.empty(self.shape)
        self._f = np.empty(self.shape)
        self._du = np.empty(self.shape)
        self.reset()

    def reset(self, u0: np.ndarray | None = None) -> np.ndarray:
        """Start from ``u = h`` everywhere (the resting state) unless ``u0`` is given."""
        if u0 is None:
            self.u[...] = self._h
        else:
            self.u[...] = u0
        return self.u

    @property
    def h(self) -> float | np.ndarray:
        return self._h

    def interaction(self, out: np.ndarray | None = None) -> np.ndarray:
        """``sum_y w(x - y) f[u(y)]`` for the current state."""
        if out is None:
            out = np.empty(self.shape)
        if self._heaviside and self.u.max() <= 0.0:
            # No cell above the threshold: f is 0 everywhere, so is the sum (the common case in
            # the closed loop, where the field rests between decisions).
            out.fill(0.0)
            return out
        f = self.output(self.u, out=self._f)
        if self._weights_t is not None:
            return np.matmul(f, self._weights_t, out=out)
        if self._spectrum is not None:
            out[...] = np.fft.irfft(np.fft.rfft(f, axis=-1) * self._spectrum, n=self.size, axis=-1)
            return out
        np.matmul(self._weights, f[..., None], out=out[..., None])
        return out

    def step(self, stimulus: np.ndarray | float | None = None) -> np.ndarray:
        """One Euler step with input ``s(x, t)`` (broadcastable to the state); returns ``u``."""
        du = self.interaction(out=self._du)
        if stimulus is not None:
            du += stimulus
        du += self._h
        du -= self.u
        du *= self._rate
        self.u += du
        if self.noise:
            self.u += self._noise_gain * self.rng.standard_normal(self.shape)
        return self.u

    def run(self, steps: int, stimulus: np.ndarray | float | None = None) -> np.ndarray:
        """``steps`` Euler steps with a constant input; returns ``u``."""
        for _ in range(steps):
            self.step(stimulus)
        return self.u


def _per_field(value: float | np.ndarray, batch_shape: tuple[int, ...], name: str) -> float | np.ndarray:
    """A scalar stays a scalar; an array must fit the batch and gets a trailing cell axis."""
    if np.ndim(value) == 0:
        number = float(value)
        if not math.isfinite(number):
            raise ValueError(f"{name}: must be finite, got {value}")
        return number
    array = np.asarray(value, dtype=float)
    if array.shape != batch_shape:
        raise ValueError(f"{name}: expected a scalar or shape {batch_shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: must be finite")
    return array[..., None]
