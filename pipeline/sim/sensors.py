"""The accelerometer measurement chain after the model's anti-aliasing filter: delay, noise, quantisation.

The anti-aliasing filter itself is part of the assembled ASE model (``model.sensor_filter``); what the
real-time computer adds on top of the filtered signal -- a transport delay, measurement noise and the ADC's
resolution (paper Table 1) -- is stepped here, one controller sample at a time, vectorised over runs.
The compiled engine (:mod:`pipeline.sim.compiled`) packs a :class:`SensorBank` into arrays and runs the same
step; a test holds the two equal.
"""

from __future__ import annotations

import numpy as np

from pipeline.sim.actuators import ParamValue, delay_in_samples


class SensorBank:
    """Measurement delay, Gaussian noise and optional quantisation of ``n_sensors`` signals in ``n_runs`` runs.

    ``step(values)`` takes the true values ``(n_runs, n_sensors)`` and returns the measurement
    ``(n_runs, n_sensors)``: the value from ``round(delay_s/dt)`` samples ago plus noise of standard deviation
    ``noise_std`` (scalar or per sensor; same units as the values), rounded to multiples of ``quantisation``
    if given. ``rng`` (a numpy Generator or a seed) makes the noise reproducible. Noise is drawn in blocks of
    samples for speed; the stream is the same as drawing one sample at a time.
    """

    compiled_form = "sensor_bank"
    _NOISE_BLOCK = 1024

    def __init__(self, delay_s: float | None, noise_std: ParamValue, dt: float, n_runs: int, n_sensors: int,
                 rng: np.random.Generator | int | None = None, quantisation: float | None = None,
                 max_delay_samples: int | None = None, stream_rows: tuple[int, np.ndarray] | None = None):
        """``max_delay_samples``: room in the delay line for per-run delays up to that many samples
        (:meth:`vary_delay`); None = the nominal delay only. ``stream_rows = (n_stream_runs, rows)``: the bank's
        runs are the rows ``rows`` (n_runs,) of a bank of ``n_stream_runs`` runs on the same generator -- each
        run gets the noise it would get in that larger batch (a batch simulated in parts)."""
        self.dt = float(dt)
        self.n_runs = int(n_runs)
        self.n_sensors = int(n_sensors)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._delay = int(delay_in_samples(delay_s, dt, 1)[0])
        reserve = 0 if max_delay_samples is None else int(max_delay_samples)
        if reserve < 0:
            raise ValueError(f"max_delay_samples must be >= 0, got {max_delay_samples}")
        self._length = max(self._delay, reserve) + 1   # delay-line length (the nominal delay + 1 by default)
        self._run_delays = None                         # (n_runs,) samples once runs have their own delay
        std = np.zeros(n_sensors) if noise_std is None else np.broadcast_to(
            np.asarray(noise_std, dtype=float), (n_sensors,)).copy()
        if np.any(std < 0):
            raise ValueError(f"noise std must be >= 0, got {std}")
        self.noise_std = std
        self._use_noise = bool(np.any(std > 0))
        self._noise_scale = None
        self.quantisation = quantisation if quantisation else None
        self._stream_rows = None
        if stream_rows is not None:
            n_stream, rows = int(stream_rows[0]), np.asarray(stream_rows[1], dtype=int).reshape(-1)
            if rows.size != self.n_runs or np.any(rows < 0) or np.any(rows >= n_stream):
                raise ValueError(f"stream rows must be {self.n_runs} indices in [0, {n_stream}), got {rows}")
            self._stream_rows = (n_stream, rows)
        self.reset()

    @property
    def delay_samples(self) -> int:
        """The measurement delay in whole samples."""
        return self._delay

    @property
    def uses_noise(self) -> bool:
        return self._use_noise

    def draw_noise(self, n_samples: int) -> np.ndarray:
        """The noise that ``n_samples`` steps after :meth:`reset` would add, drawn now from the generator in the
        blocks :meth:`step` draws (so the stream and the generator's final state are the same):
        (n_drawn >= n_samples, n_runs, n_sensors), scaled by ``noise_std``. For a compiled copy of the step."""
        n_blocks = -(-int(n_samples) // self._NOISE_BLOCK)
        noise = self._standard_normal(n_blocks * self._NOISE_BLOCK)
        noise *= self.noise_std
        return noise

    def _standard_normal(self, n_samples: int) -> np.ndarray:
        """The next ``n_samples`` standard normal draws of the stream, (n_samples, n_runs, n_sensors): with
        ``stream_rows``, the bank's rows of the larger batch's draw."""
        if self._stream_rows is None:
            return self.rng.standard_normal((n_samples, self.n_runs, self.n_sensors))
        n_stream, rows = self._stream_rows
        return self.rng.standard_normal((n_samples, n_stream, self.n_sensors))[:, rows]

    def reset(self, n_runs: int | None = None) -> None:
        """Empty the delay line (zeros) and discard buffered noise; the random stream continues."""
        if n_runs is not None and int(n_runs) != self.n_runs:
            self.n_runs = int(n_runs)
            self._noise_scale = self._run_delays = self._stream_rows = None
        self._buffer = np.zeros((self._length, self.n_runs, self.n_sensors))
        self._write = 0
        self._noise_block = np.empty((0, self.n_runs, self.n_sensors))
        self._noise_next = 0

    @property
    def varies_by_run(self) -> bool:
        """True once :meth:`scale_noise` or :meth:`vary_delay` gave runs their own noise level or delay (the
        compiled engine then declines)."""
        return self._noise_scale is not None or self._run_delays is not None

    @property
    def run_delay_samples(self) -> np.ndarray:
        """The measurement delay of each run in whole samples, (n_runs,) (a copy)."""
        return (np.full(self.n_runs, self._delay) if self._run_delays is None else self._run_delays.copy())

    def vary_delay(self, runs: np.ndarray, delay_samples: np.ndarray) -> None:
        """Give the runs ``runs`` (index array) their own measurement delay ``delay_samples`` (len(runs),) [whole
        samples, 0 .. max_delay_samples] from now on -- a training episode's draw (domain randomisation). The
        values already in a run's delay line are read at its new delay; the noise stream is unchanged."""
        samples = np.asarray(delay_samples)
        if samples.dtype.kind not in "iu" or np.any(samples < 0) or np.any(samples > self._length - 1):
            raise ValueError(f"delays must be whole samples in [0, {self._length - 1}] (SensorBank "
                             f"max_delay_samples), got {samples}")
        if self._run_delays is None:
            self._run_delays = np.full(self.n_runs, self._delay)
            self._run_index = np.arange(self.n_runs)
        self._run_delays[runs] = samples

    def scale_noise(self, runs: np.ndarray, factor: np.ndarray) -> None:
        """Multiply the noise of the runs ``runs`` (index array) by ``factor`` (len(runs),) >= 0 from now on --
        a training episode's draw of the noise level (domain randomisation). The random stream is unchanged."""
        factor = np.asarray(factor, dtype=float)
        if np.any(factor < 0):
            raise ValueError(f"noise factors must be >= 0, got {factor}")
        if self._noise_scale is None:
            self._noise_scale = np.ones(self.n_runs)
        self._noise_scale[runs] = factor

    def clear_runs(self, runs: np.ndarray) -> None:
        """Empty the delay line of some runs (index array); the noise stream goes on unchanged."""
        self._buffer[:, runs] = 0.0

    def step(self, values: np.ndarray) -> np.ndarray:
        """Measured values ``(n_runs, n_sensors)`` for true ``values`` of the same shape."""
        if self._run_delays is not None:   # per-run delays (vary_delay): the entry written d_r samples ago
            self._buffer[self._write] = values
            measured = self._buffer[(self._write - self._run_delays) % self._length, self._run_index]
            self._write = (self._write + 1) % self._length
        elif self._delay:
            self._buffer[self._write] = values
            measured = self._buffer[(self._write - self._delay) % self._length].copy()  # written delay samples ago
            self._write = (self._write + 1) % self._length
        else:
            measured = np.array(values, dtype=float, copy=True)
        if self._use_noise:
            if self._noise_next == self._noise_block.shape[0]:
                self._noise_block = self._standard_normal(self._NOISE_BLOCK)
                self._noise_block *= self.noise_std
                self._noise_next = 0
            if self._noise_scale is None:
                measured += self._noise_block[self._noise_next]
            else:
                measured += self._noise_block[self._noise_next] * self._noise_scale[:, None]
            self._noise_next += 1
        if self.quantisation is not None:
            measured = quantise(measured, self.quantisation)
        return measured


def quantise(values: np.ndarray, step: float) -> np.ndarray:
    """Round ``values`` to the nearest multiple of ``step`` (a digital sensor's resolution)."""
    return np.round(np.asarray(values) / step) * step
