# Copyright 2026 The gear_vib_sim Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Gear condition indicators of vibration blocks: the pure numerical core.

What is here (definitions: ``docs/monitor.md``, section "Indicators"; paper: Chen & Shao 2011):

* statistical indicators of a block: :func:`rms` (paper Eq. 23), :func:`kurtosis` (Eq. 24),
  :func:`crest_factor`, :func:`standardized_moment`;
* spectral lines of a time-domain block at arbitrary (non bin-centred) frequencies with a
  flat-top window: :class:`LineAmplitudes`, :func:`line_amplitudes`, and the frequency
  tables of mesh harmonics and their sidebands, :func:`sideband_frequencies`;
* the time-synchronous average (TSA) from a shaft angle or a once-per-revolution pulse,
  band-limited (:func:`interpolate_band_limited`: no interpolation images) with equal
  weights, on the once-per-revolution angle or the shaft angle of every sample
  (:data:`TSA_ANGLES`): :func:`resample_revolutions`, :func:`tsa_from_angle`,
  :func:`tsa_from_pulses`, :class:`RollingTSA` (streaming, the same numbers), and its
  order spectrum :func:`order_amplitudes`;
* the regular / residual / difference signals (:func:`decompose_tsa`) and the classical
  gear indicators FM0, FM4, M6A, M8A, NA4 (:class:`NA4History`), energy ratio, sideband
  amplitudes and the Sideband Energy Ratio, all of one TSA by :func:`tsa_indicators`
  (with the guard :func:`degenerate`); the simulation-only "Method 2" residual;
* numerically stable, mergeable streaming moments (:class:`Moments`, Pebay 2008) and a
  rolling window of them (:class:`RollingMoments`);
* :class:`IndicatorPipeline`: all of the above, block by block, as a monitor needs it.

Conventions: signals are 1-D float arrays (any unit; amplitudes come out in the same
unit); amplitudes are PEAK amplitudes (a sine ``A cos(...)`` has amplitude ``A``); shaft
angles are the unwrapped pinion angle in radians, increasing.  Everything is vectorised
with numpy per block: no per-sample Python loop anywhere.  Indicators whose denominator is
zero (a constant or noise-free signal) return ``nan`` instead of dividing by zero.

Pure module: numpy and scipy only, no ROS import.
"""
from __future__ import annotations

from dataclasses import dataclass
import functools
import math
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.interpolate import CubicSpline
from scipy.signal import firwin, get_window, kaiserord
from scipy.signal.windows import general_cosine

__all__ = [
    'rms', 'kurtosis', 'crest_factor', 'standardized_moment',
    'HFT90D', 'window', 'LineAmplitudes', 'line_amplitudes', 'sideband_frequencies',
    'sideband_orders',
    'TSA', 'TSA_ANGLES', 'TSA_METHODS', 'anti_imaging_fir', 'band_limited_margin',
    'interpolate_band_limited', 'upsample_band_limited', 'angle_from_pulses',
    'resample_revolutions', 'tsa_from_angle',
    'tsa_from_pulses', 'RollingTSA', 'order_amplitudes',
    'TSAComponents', 'decompose_tsa', 'DEGENERATE_RATIO', 'degenerate', 'TSAIndicators',
    'tsa_indicators',
    'method2_residual',
    'fm0', 'fm4', 'm6a', 'm8a', 'NA4History', 'energy_ratio', 'sideband_amplitudes',
    'sideband_energy_ratio', 'tsa_sideband_energy_ratio',
    'Moments', 'RollingMoments',
    'PipelineConfig', 'IndicatorFrame', 'IndicatorPipeline',
]

TWO_PI = 2.0 * math.pi
_NAN = float('nan')
FloatArray = NDArray[np.float64]


# -- helpers ---------------------------------------------------------------------------
def _as_1d(x: ArrayLike, what: str = 'signal') -> FloatArray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f'{what} must be a 1-D array, got shape {a.shape}')
    if a.size == 0:
        raise ValueError(f'{what} is empty')
    return a


def _centre(a: FloatArray) -> tuple[float, FloatArray]:
    """Mean and deviations, with one corrective pass (accurate under a large DC offset)."""
    mean = float(a.mean())
    d = a - mean
    c = float(d.mean())
    if c != 0.0:
        d -= c
        mean += c
    return mean, d


# -- statistical indicators (paper Eqs. 23-24) -----------------------------------------
def rms(x: ArrayLike) -> float:
    """
    Root mean square about the mean, ``sqrt(mean((x - xbar)^2))`` (paper Eq. 23).

    Note that this is the standard deviation (population form), as in the paper: a DC
    offset does not count.
    """
    a = _as_1d(x)
    _, d = _centre(a)
    return math.sqrt(float(np.dot(d, d)) / a.size)


def standardized_moment(x: ArrayLike, order: int) -> float:
    """
    ``m_k / m_2^(k/2)`` with ``m_k = mean((x - xbar)^k)`` (docs/monitor.md, "Indicators").

    Equal to ``N^(k/2 - 1) sum d^k / (sum d^2)^(k/2)`` with ``d = x - xbar``; computed on
    ``d / sqrt(m_2)`` so large values cannot overflow.  Scale free.  ``nan`` when the
    variance is zero (never a division by zero).
    """
    if order < 2:
        raise ValueError(f'order must be >= 2, got {order}')
    a = _as_1d(x)
    _, d = _centre(a)
    m2 = float(np.dot(d, d)) / a.size
    if not m2 > 0.0:
        return _NAN
    z = d / math.sqrt(m2)
    return float(np.mean(_int_power(z, int(order))))


def _int_power(z: FloatArray, k: int) -> FloatArray:
    """``z ** k`` by repeated squaring (several times faster than np.power for k >= 4)."""
    result = None
    base = z
    while k:
        if k & 1:
            result = base if result is None else result * base
        k >>= 1
        if k:
            base = base * base
    return result


def kurtosis(x: ArrayLike) -> float:
    """
    Kurtosis ``m4 / m2^2 = N sum d^4 / (sum d^2)^2`` (paper Eq. 24; not the excess form).

    3 for Gaussian noise, 1.5 for a sine.  A zero variance (constant block, noise-free
    simulation of a residual) returns ``nan``.
    """
    return standardized_moment(x, 4)


def crest_factor(x: ArrayLike, centre: bool = False) -> float:
    """
    Crest factor ``max|x| / RMS`` (docs/monitor.md; sqrt 2 for a sine).

    RMS is about the mean (:func:`rms`), as docs/monitor.md defines it, while the peak is of
    ``x`` itself: for a zero-mean vibration signal that is the textbook crest factor.  A
    signal with a DC offset (a displacement under static load) inflates it; pass
    ``centre=True`` to use ``max|x - xbar|`` instead.  ``nan`` for a zero RMS.
    """
    a = _as_1d(x)
    _, d = _centre(a)
    r = math.sqrt(float(np.dot(d, d)) / a.size)
    if not r > 0.0:
        return _NAN
    peak = float(np.max(np.abs(d if centre else a)))
    return peak / r


# -- spectral lines of a time-domain block ---------------------------------------------
HFT90D = (1.0, 1.942604, 1.340318, 0.440811, 0.043097)
"""Coefficients of the HFT90D flat-top window (Heinzel, Ruediger, Schilling 2002, "Spectrum
and spectral density estimation by the DFT", Appendix C): side lobes -90 dB beyond 5 bins,
amplitude flat to 0.05 % within +/- 0.5 bin of the line (checked in the tests)."""

_LOBE_BINS = {'hft90d': 5.0, 'flattop': 5.0, 'hann': 2.0, 'boxcar': 1.0}


def window(name: str, n: int) -> FloatArray:
    """
    Return a periodic (DFT-even) window of ``n`` points.

    ``'hft90d'`` (default elsewhere, :data:`HFT90D`), ``'flattop'`` (scipy's 5-term flat
    top, 0.01 dB), ``'hann'`` (up to 1.4 dB scalloping) or ``'boxcar'`` (none).
    """
    if n < 1:
        raise ValueError(f'window length must be >= 1, got {n}')
    if name == 'hft90d':
        return np.asarray(general_cosine(n, HFT90D, sym=False), dtype=float)
    if name in ('flattop', 'hann', 'boxcar'):
        return np.asarray(get_window(name, n, fftbins=True), dtype=float)
    raise ValueError(f"unknown window {name!r} (use 'hft90d', 'flattop', 'hann', 'boxcar')")


class LineAmplitudes:
    """
    Peak amplitudes of chosen spectral lines of blocks of a fixed length.

    The windowed DFT is evaluated exactly at each requested frequency (not at the FFT bins)
    by one matrix product with a precomputed matrix of windowed cosines and sines, and
    divided by the window's coherent gain (``sum(w)``; a line ``A cos(2 pi f t + p)``
    gives ``A``).  Cost: ``2 L N`` multiply-adds for ``L`` lines of an ``N``-sample block.

    Accuracy (HFT90D): exact for a line at the evaluated frequency up to the leakage of the
    other components; their leakage is below -90 dB when they are at least
    :attr:`min_separation_hz` (5 bins, ``5 fs / N``) away, and a frequency error of up to
    half a bin (``fs / 2N``) costs at most 0.05 %.  So sidebands ``k fs`` apart need
    ``N >= 5 fs_sample / f_shaft`` (5 revolutions).  Lines closer than that to 0 Hz or to
    the Nyquist frequency are biased by their negative-frequency image.

    ``freqs_hz`` may have any shape (a :func:`sideband_frequencies` table); the result has
    the shape ``x.shape[:-1] + freqs.shape``.
    """

    def __init__(self, freqs_hz: ArrayLike, sample_rate_hz: float, n_samples: int,
                 window_name: str = 'hft90d'):
        f = np.asarray(freqs_hz, dtype=float)
        if sample_rate_hz <= 0 or not math.isfinite(sample_rate_hz):
            raise ValueError(f'sample_rate_hz must be positive, got {sample_rate_hz!r}')
        if not np.all(np.isfinite(f)) or np.any(f < 0) or np.any(f > sample_rate_hz / 2):
            raise ValueError('line frequencies must be finite and within [0, fs/2]')
        self.freqs_hz = f
        self.sample_rate_hz = float(sample_rate_hz)
        self.n_samples = int(n_samples)
        self.window_name = window_name
        w = window(window_name, self.n_samples)
        self._n_lines = f.size
        self._basis = self._windowed_basis(f.ravel(), self.sample_rate_hz, w)
        self._scale = np.where(f.ravel() == 0.0, 1.0, 2.0) / float(np.sum(w))

    @staticmethod
    def _windowed_basis(f: FloatArray, fs: float, w: FloatArray, chunk: int = 128) -> FloatArray:
        """
        Rows ``w cos(2 pi f n / fs)`` then ``w sin(...)``, shape (2L, N).

        ``exp(i w n)`` is built as ``exp(i w q chunk) * exp(i w r)`` with ``n = q chunk + r``:
        L (N / chunk + chunk) complex exponentials instead of 2 L N sines and cosines (ten
        times faster, which matters when the pipeline retunes to a new speed); the phase
        error is below 1e-11.
        """
        n, n_lines = w.size, f.size
        q = -(-n // chunk)
        omega = TWO_PI * f / fs
        e_r = np.exp(1j * np.outer(omega, np.arange(chunk)))
        e_q = np.exp(1j * np.outer(omega, chunk * np.arange(q)))
        e = (e_q[:, :, None] * e_r[:, None, :]).reshape(n_lines, q * chunk)[:, :n]
        basis = np.empty((2 * n_lines, n))
        np.multiply(e.real, w, out=basis[:n_lines])
        np.multiply(e.imag, w, out=basis[n_lines:])
        return basis

    @property
    def resolution_hz(self) -> float:
        """Return the bin spacing ``fs / N`` of the block."""
        return self.sample_rate_hz / self.n_samples

    @property
    def min_separation_hz(self) -> float:
        """Distance beyond which another component leaks less than the window's side lobes."""
        return _LOBE_BINS[self.window_name] * self.resolution_hz

    def complex_amplitudes(self, x: ArrayLike) -> NDArray[np.complex128]:
        """Complex amplitudes ``A exp(i p)`` of ``A cos(2 pi f t + p)``, t = 0 at sample 0."""
        a = np.asarray(x, dtype=float)
        if a.shape[-1] != self.n_samples:
            raise ValueError(f'expected blocks of {self.n_samples} samples, got {a.shape[-1]}')
        y = a @ self._basis.T
        c = (y[..., :self._n_lines] - 1j * y[..., self._n_lines:]) * self._scale
        return c.reshape(a.shape[:-1] + self.freqs_hz.shape)

    def amplitudes(self, x: ArrayLike) -> FloatArray:
        """Peak amplitudes of the lines (signal units)."""
        return np.abs(self.complex_amplitudes(x))


def line_amplitudes(x: ArrayLike, sample_rate_hz: float, freqs_hz: ArrayLike,
                    window_name: str = 'hft90d') -> FloatArray:
    """One-shot :meth:`LineAmplitudes.amplitudes` (builds the matrix: reuse the class)."""
    a = np.asarray(x, dtype=float)
    return LineAmplitudes(freqs_hz, sample_rate_hz, a.shape[-1], window_name).amplitudes(a)


def sideband_frequencies(mesh_hz: float, shaft_hz: float, harmonics: Sequence[int],
                         n_sidebands: int) -> FloatArray:
    """
    Table of ``h fm + k fs``: row per harmonic ``h``, column ``k + n`` for k = -n..n.

    The centre column (``k = 0``) is the mesh harmonic itself; ``fs`` is the rotation
    frequency of the shaft whose sidebands are wanted (the pinion's for a cracked pinion).
    """
    h = np.asarray(harmonics, dtype=float).reshape(-1, 1)
    k = np.arange(-n_sidebands, n_sidebands + 1, dtype=float).reshape(1, -1)
    return h * mesh_hz + k * shaft_hz


def sideband_orders(teeth: int, harmonics: Sequence[int], n_sidebands: int) -> NDArray:
    """:func:`sideband_frequencies` in shaft orders (TSA bins): ``h Z + k``."""
    h = np.asarray(harmonics, dtype=int).reshape(-1, 1)
    k = np.arange(-n_sidebands, n_sidebands + 1).reshape(1, -1)
    return h * int(teeth) + k


# -- time-synchronous average ----------------------------------------------------------
@dataclass(frozen=True)
class TSA:
    """
    A time-synchronous average: one revolution, ``points_per_rev`` points.

    Point ``j`` is at pinion angle ``2 pi j / P`` (mod 2 pi), so shaft order ``m`` is rFFT
    bin ``m``.  ``first_rev`` is the index ``r`` of the first revolution averaged
    (revolution ``r`` spans angles ``[2 pi r, 2 pi (r + 1))``), ``n_revs`` their number M.
    """

    signal: FloatArray
    n_revs: int
    first_rev: int

    @property
    def points_per_rev(self) -> int:
        return int(self.signal.size)


def _check_angle(a: FloatArray) -> None:
    if not np.all(np.isfinite(a)):
        raise ValueError('angle must be finite')
    if a.size > 1 and not np.all(np.diff(a) > 0.0):
        raise ValueError('angle must be strictly increasing (unwrapped, forward rotation)')


def _lerp(a: FloatArray, x: FloatArray, theta: FloatArray) -> FloatArray:
    """Linear interpolation that extrapolates linearly (np.interp would clamp)."""
    i = np.clip(np.searchsorted(a, theta), 1, a.size - 1)
    a0, a1 = a[i - 1], a[i]
    return x[i - 1] + (x[i] - x[i - 1]) * (theta - a0) / (a1 - a0)


def _bspline3(coef: FloatArray, pos: FloatArray) -> FloatArray:
    """
    Evaluate the cubic B-spline with coefficients ``coef`` at positions ``pos``.

    Cubic B-spline with coefficients ``coef`` (unit knot spacing) at positions ``pos``
    with 1 <= pos <= coef.size - 3 (what ndimage.map_coordinates(order=3) computes, here
    vectorised, ~3x faster for a 1-D signal).

    With ``c0..c3`` the coefficients at ``i - 1 .. i + 2`` (``i = floor(pos)``) and
    ``u = pos - i``, the sum of ``c_k`` times the four uniform cubic B-spline weights
    ``(1-u)^3/6, (3u^3 - 6u^2 + 4)/6, (-3u^3 + 3u^2 + 3u + 1)/6, u^3/6`` is evaluated as
    the cubic in ``u`` it is (Horner's scheme; a quarter fewer array passes).
    """
    i = pos.astype(np.intp)
    u = pos - i
    c0, c1, c2, c3 = coef.take(i - 1), coef.take(i), coef.take(i + 1), coef.take(i + 2)
    k0 = (c0 + 4.0 * c1 + c2) * (1.0 / 6.0)
    k1 = (c2 - c0) * 0.5
    k2 = (c0 + c2) * 0.5 - c1
    k3 = (c3 - c0) * (1.0 / 6.0) + (c1 - c2) * 0.5
    return k0 + u * (k1 + u * (k2 + u * k3))


TSA_METHODS = ('band_limited', 'cubic', 'linear')
"""Interpolation of the samples to the TSA's angle grid (:func:`resample_revolutions`)."""

TSA_ANGLES = ('once_per_rev', 'shaft')
"""Angle conventions of the TSA (:func:`resample_revolutions`): the shaft angle read once per
revolution, as a tachometer gives it (classical TSA, default), or at every sample."""

_UP = 4                 # upsampling factor of the band-limited interpolation
_FIR_ATTEN_DB = 100.0   # stop-band attenuation of the anti-imaging filter
_FIR_PASS = 0.4         # pass-band edge, fraction of the sample rate (the simulator's anti-alias
_FIR_STOP = 0.6         # cut-off is 0.4 fs); stop band from 0.6 fs: images of <= 0.4 fs removed


@functools.lru_cache(maxsize=4)
def anti_imaging_fir(up: int = _UP, atten_db: float = _FIR_ATTEN_DB,
                     pass_edge: float = _FIR_PASS, stop_edge: float = _FIR_STOP) -> FloatArray:
    """
    Kaiser-window low-pass FIR interpolating by ``up`` (:func:`scipy.signal.resample_poly`).

    Pass band to ``pass_edge`` and stop band (``atten_db`` down) from ``stop_edge``, both as
    fractions of the input sample rate (Kaiser 1974; length and beta by
    :func:`scipy.signal.kaiserord`).  The length is ``2 up half + 1``: ``half`` input samples
    on each side.  Read-only (cached).
    """
    width = (stop_edge - pass_edge) * 2.0 / up          # relative to the output Nyquist
    n, beta = kaiserord(atten_db, width)
    half = -(-n // (2 * up))
    h = firwin(2 * up * half + 1, (pass_edge + stop_edge) / up, window=('kaiser', beta))
    h.flags.writeable = False
    return h


@functools.lru_cache(maxsize=4)
def _phases(up: int = _UP) -> tuple[tuple[int, float | FloatArray], ...]:
    """
    Return the polyphase parts of ``up * anti_imaging_fir(up)``: per output phase, its taps.

    A phase with a single tap that is not negligible (the phase through the centre tap: the
    cut-off at the input Nyquist frequency puts the windowed sinc's zeros on its other
    taps) is given as ``(offset, gain)``, a scaled and shifted copy of the input.
    """
    h = up * anti_imaging_fir(up)
    out = []
    for j in range(up):
        hj = np.array(h[j::up])
        big = np.flatnonzero(np.abs(hj) > 1e-12 * np.abs(hj).max())
        out.append((int(big[0]), float(hj[big[0]])) if big.size == 1 else (-1, hj))
    return tuple(out)


def upsample_band_limited(x: ArrayLike, up: int = _UP) -> FloatArray:
    """
    Interpolate ``x`` by ``up`` with :func:`anti_imaging_fir`.

    What ``scipy.signal.resample_poly(x, up, 1, window=anti_imaging_fir(up))`` returns (to
    rounding), computed per output phase (``np.convolve`` of the input with that phase's
    taps, Crochiere & Rabiner 1983), the centre tap's phase as a scaled copy: 2-2.5 times
    faster than :func:`scipy.signal.upfirdn` here (``python bench/bench_tsa.py``).
    """
    xs = np.asarray(x, dtype=float)
    n = xs.size
    y = np.empty(up * n)
    half = (anti_imaging_fir(up).size // 2) // up      # input samples of delay per side
    for j, (offset, taps) in enumerate(_phases(up)):
        if offset >= 0:
            shift = half - offset          # y[up i + j] = gain * x[i + shift]
            seg = np.zeros(n)
            lo, hi = max(0, -shift), min(n, n - shift)
            if hi > lo:
                seg[lo:hi] = xs[lo + shift:hi + shift]
            y[j::up] = taps * seg
        else:
            y[j::up] = np.convolve(xs, taps)[half:half + n]
    return y


def band_limited_margin() -> int:
    """Input samples needed beyond both ends of the positions of interpolate_band_limited."""
    return (anti_imaging_fir().size // 2) // _UP + 8


def interpolate_band_limited(x: ArrayLike, pos: ArrayLike) -> FloatArray:
    """
    Band-limited value of a sampled signal at fractional sample positions ``pos``.

    Upsampling by 4 with :func:`anti_imaging_fir` (:func:`upsample_band_limited`, a
    polyphase FIR: flat to 0.4 fs, images of everything below 0.4 fs 100 dB down), then the
    interpolating cubic spline of the upsampled sequence (its images, near multiples of
    4 fs, are at most ``((0.1 / 0.9) ** 4)``, -76 dB, of the content at 0.4 fs and far less
    for lower frequencies).  Content between 0.4 fs and the Nyquist frequency is attenuated
    and partly imaged: a TSA is exact up to shaft order ``0.4 fs / f_shaft``.  ``pos`` must
    lie at least :func:`band_limited_margin` samples inside both ends of ``x``.
    """
    xs = _as_1d(x)
    p = np.asarray(pos, dtype=float)
    m = band_limited_margin() - 8
    if p.size and (p.min() < m or p.max() > xs.size - 1 - m):
        raise ValueError(f'positions must lie {m} samples inside the signal')
    y = upsample_band_limited(xs)
    coef = ndimage.spline_filter1d(y, order=3, mode='mirror')
    return _bspline3(coef, np.clip(p * _UP, 1.0, y.size - 3.0))


def _crossings(a: FloatArray, ks: NDArray) -> FloatArray:
    """Fractional sample positions where the angle crosses ``2 pi k`` (linear inversion)."""
    return _lerp(a, np.arange(a.size, dtype=float), TWO_PI * np.asarray(ks, dtype=float))


@functools.lru_cache(maxsize=8)
def _lagrange_weights(points: int) -> FloatArray:
    """Cubic Lagrange weights of nodes -1, 0, 1, 2 at ``u = j / points``, shape (P, 4)."""
    u = np.arange(points, dtype=float)[:, None] / points
    w = np.hstack((-u * (u - 1) * (u - 2) / 6, (u + 1) * (u - 1) * (u - 2) / 2,
                   -(u + 1) * u * (u - 2) / 2, (u + 1) * u * (u - 1) / 6))
    w.flags.writeable = False
    return w


def _revolution_positions(a: FloatArray, r_first: int, r_end: int, points: int,
                          angle: str) -> FloatArray:
    """
    Sample positions of the TSA points of revolutions ``r_first .. r_end - 1``, shape (M, P).

    ``'once_per_rev'``: from the times the shaft angle crosses ``2 pi k`` only, as a
    once-per-revolution tachometer gives them (the torsional vibration within a revolution
    is not followed); between crossings ``k`` and ``k + 1`` the position is the cubic
    through the crossings ``k - 1 .. k + 2`` (Lagrange; computed order tracking with a
    polynomial fit of the pulse times, Fyfe & Munck 1997).  At constant speed that is the
    linear interpolation of the classical TSA; under a speed ramp it has no phase error of
    the first orders (a revolution where the cubic would not be monotonic is interpolated
    linearly).  Needs the crossings of ``2 pi (r_first - 1)`` and ``2 pi (r_end + 1)``.
    ``'shaft'``: the angle of every sample, inverted band-limited (the angle's deviation
    from a straight line upsampled like the signal, then inverted linearly on the 4x grid),
    so the TSA follows the torsional vibration too.
    """
    if angle == 'once_per_rev':
        c = _crossings(a, np.arange(r_first - 1, r_end + 2))
        k = np.arange(r_end - r_first)[:, None] + np.arange(4)
        pos = c[k] @ _lagrange_weights(points).T
        # a speed that changes within a revolution (a shaft stopping) can make the cubic
        # overshoot: such revolutions are interpolated linearly between their crossings
        lo, hi = c[1:-2, None], c[2:-1, None]
        bad = (np.any(np.diff(pos, axis=1) <= 0.0, axis=1) | np.any(pos < lo, axis=1)
               | np.any(pos >= hi, axis=1))
        if bad.any():
            u = np.arange(points, dtype=float) / points
            pos[bad] = lo[bad] + u * (hi[bad] - lo[bad])
        return pos
    if angle != 'shaft':
        raise ValueError(f"angle must be one of {', '.join(TSA_ANGLES)}, got {angle!r}")
    u = np.arange(points, dtype=float) / points
    theta = TWO_PI * (np.arange(r_first, r_end, dtype=float)[:, None] + u)
    m = band_limited_margin()
    i0 = max(int(np.searchsorted(a, theta[0, 0])) - m, 0)
    i1 = min(int(np.searchsorted(a, theta[-1, -1])) + m, a.size)
    aa = a[i0:i1]
    n = aa.size
    slope = (aa[-1] - aa[0]) / (n - 1)
    dev = aa - (aa[0] + slope * np.arange(n))
    up = upsample_band_limited(dev)
    grid = np.arange(up.size, dtype=float) / _UP
    au = up + aa[0] + slope * grid
    k = (m - 8) * _UP           # the filter's edge transients (zero padding) left out
    return i0 + np.interp(theta, au[k:-k], grid[k:-k])


def _resample(x: FloatArray, a: FloatArray, r_first: int, r_end: int, points: int,
              method: str, pad: int = 16, angle: str = 'once_per_rev') -> FloatArray:
    """Revolutions ``r_first .. r_end - 1`` resampled to ``points`` each: shape (M, P)."""
    if method == 'band_limited':
        pos = _revolution_positions(a, r_first, r_end, points, angle)
        m = band_limited_margin()
        i0 = max(int(math.floor(pos.min())) - m, 0)
        i1 = min(int(math.ceil(pos.max())) + m + 1, x.size)
        return interpolate_band_limited(x[i0:i1], pos - i0)
    if angle != 'shaft':
        raise ValueError(f'method {method!r} interpolates the angle as sampled: use '
                         "angle='shaft' (or method='band_limited')")
    revs = np.arange(r_first, r_end, dtype=float).reshape(-1, 1)
    theta = (TWO_PI * revs + TWO_PI * np.arange(points) / points).ravel()
    i0 = max(int(np.searchsorted(a, theta[0])) - pad, 0)
    i1 = min(int(np.searchsorted(a, theta[-1])) + pad, a.size)
    aa, xx = a[i0:i1], x[i0:i1]
    inside = (aa.size >= 2 * pad + 4 and theta[0] >= aa[pad - 1]
              and theta[-1] <= aa[aa.size - pad])
    if method == 'cubic' and inside:
        # pad samples beyond both ends (a stream): the interpolating cubic spline of the
        # samples on their uniform time grid (B-spline prefilter from scipy.ndimage, its
        # mirror boundary decaying by 0.27 per sample, ~1e-9 after 16; then _bspline3;
        # 3-4x faster than CubicSpline), read at the sample positions of the wanted
        # angles (the angle inverted piecewise linearly): at constant speed the same
        # spline as in angle
        pos = np.interp(theta, aa, np.arange(aa.size, dtype=float))
        coef = ndimage.spline_filter1d(xx, order=3, mode='mirror')
        y = _bspline3(coef, pos)
    elif method == 'cubic' and aa.size >= 4:    # a record's ends: not-a-knot spline
        y = CubicSpline(aa, xx)(theta)
    elif method in ('cubic', 'linear'):
        y = _lerp(aa, xx, theta)
    else:
        raise ValueError(f"method must be one of {', '.join(TSA_METHODS)}, got {method!r}")
    return y.reshape(r_end - r_first, points)


def _rev_range(a: FloatArray, margin: int, angle: str) -> tuple[int, int]:
    """
    First and end revolution a record (or a stream's buffer) can resample.

    Every revolution needs ``margin`` samples beyond both of its ends and, with
    ``'once_per_rev'``, the crossings of the revolution before it and after it.
    """
    n = a.size
    if n <= 2 * margin + 1:
        return 0, 0
    r_first = math.ceil(a[margin] / TWO_PI - 1e-9)
    r_end = math.floor(a[n - 1 - margin] / TWO_PI + 1e-9)
    if angle == 'once_per_rev':      # the crossings inside the samples (not extrapolated:
        if TWO_PI * (r_first - 1) < a[0]:      # that would depend on where a block ends)
            r_first += 1
        r_end = min(r_end, math.floor(a[-1] / TWO_PI + 1e-9) - 1)
    return r_first, r_end


def resample_revolutions(x: ArrayLike, angle_rad: ArrayLike, points_per_rev: int = 2048,
                         method: str = 'band_limited', max_rev: int | None = None,
                         angle: str = 'once_per_rev',
                         min_rev: int | None = None) -> tuple[FloatArray, int]:
    """
    Resample every complete revolution of a record to ``points_per_rev`` angles.

    Revolution ``r`` spans pinion angles ``[2 pi r, 2 pi (r + 1))`` and point ``j`` of it is
    at ``2 pi (r + j / P)``: the revolutions are locked to the angle origin, so records
    averaged separately stay in phase.  ``min_rev`` and ``max_rev`` bound ``r`` and
    ``r + 1``.

    ``method``: ``'band_limited'`` (default, :func:`interpolate_band_limited`: no
    interpolation images; a revolution is used when :func:`band_limited_margin` samples
    lie beyond both of its ends, and, for ``angle='once_per_rev'``, the revolution before
    it starts inside the record), or the interpolating ``'cubic'`` (cubic spline through
    the samples) and ``'linear'``, which take the angle as sampled (``angle='shaft'``) and
    whose images fold back between the mesh harmonics (docs/monitor.md, "TSA").
    ``angle``: :data:`TSA_ANGLES`, see :func:`_revolution_positions`.
    Choose ``P`` at least the samples per revolution (1536 at 2000 rpm, 51.2 kHz);
    2048 is the default.

    Returns ``(revolutions, first_rev)`` with ``revolutions`` of shape (M, P).
    """
    xs = _as_1d(x)
    a = _as_1d(angle_rad, 'angle')
    if a.size != xs.size:
        raise ValueError(f'signal and angle differ in length ({xs.size} != {a.size})')
    if points_per_rev < 4:
        raise ValueError(f'points_per_rev must be >= 4, got {points_per_rev}')
    if method not in TSA_METHODS:
        raise ValueError(f"method must be one of {', '.join(TSA_METHODS)}, got {method!r}")
    if angle not in TSA_ANGLES:
        raise ValueError(f"angle must be one of {', '.join(TSA_ANGLES)}, got {angle!r}")
    _check_angle(a)
    if a.size < 2:
        raise ValueError('record holds no complete revolution')
    if method == 'band_limited':
        r_first, r_end = _rev_range(a, band_limited_margin(), angle)
    else:
        r_first = math.ceil(a[0] / TWO_PI - 1e-9)
        r_end = math.floor((a[-1] + (a[-1] - a[-2])) / TWO_PI + 1e-9)
    if max_rev is not None:
        r_end = min(r_end, max_rev)
    if min_rev is not None:
        r_first = max(r_first, min_rev)
    if r_end <= r_first:
        raise ValueError('record holds no complete revolution (with the interpolation margin)')
    return _resample(xs, a, r_first, r_end, points_per_rev, method, angle=angle), r_first


def tsa_from_angle(x: ArrayLike, angle_rad: ArrayLike, points_per_rev: int = 2048,
                   method: str = 'band_limited', angle: str = 'once_per_rev') -> TSA:
    """
    Time-synchronous average of every complete revolution (:func:`resample_revolutions`).

    Equal weights (the TSA of the literature, McFadden 1987): components locked to the
    shaft keep their amplitude; the rest (noise, the other gear's orders when not
    commensurate) falls as ``1 / sqrt(M)`` in RMS.  ``TSA.n_revs`` is the number averaged.
    """
    revs, first = resample_revolutions(x, angle_rad, points_per_rev, method, angle=angle)
    return TSA(revs.mean(axis=0), revs.shape[0], first)


def angle_from_pulses(pulse_positions: ArrayLike, n_samples: int) -> FloatArray:
    """
    Unwrapped shaft angle per sample from once-per-revolution pulses.

    ``pulse_positions``: increasing sample positions of the pulses (fractional positions
    allowed, e.g. from an interpolated tach edge).  The angle is 0 at the first pulse,
    ``2 pi k`` at pulse ``k`` and linear in between (constant speed within a revolution);
    before the first and after the last pulse it is extrapolated with the nearest interval.
    """
    p = _as_1d(pulse_positions, 'pulse positions')
    if p.size < 2:
        raise ValueError('need at least two pulses (one revolution)')
    _check_angle(p)
    idx = np.arange(n_samples, dtype=float)
    rev = np.interp(idx, p, np.arange(p.size, dtype=float))
    left = idx < p[0]
    rev[left] = (idx[left] - p[0]) / (p[1] - p[0])
    right = idx > p[-1]
    rev[right] = p.size - 1 + (idx[right] - p[-1]) / (p[-1] - p[-2])
    return TWO_PI * rev


def tsa_from_pulses(x: ArrayLike, pulse_positions: ArrayLike, points_per_rev: int = 2048,
                    method: str = 'band_limited') -> TSA:
    """
    TSA of the revolutions between consecutive once-per-revolution pulses.

    Revolution 0 starts at the first pulse; only revolutions between pulses are used (no
    extrapolated speed; the band-limited default also needs a pulse before and after each
    revolution, so revolutions 1 .. K - 3 of K pulses).  See :func:`angle_from_pulses`.
    """
    xs = _as_1d(x)
    p = _as_1d(pulse_positions, 'pulse positions')
    angle = angle_from_pulses(p, xs.size)
    if method == 'band_limited':     # the cubic through the pulses needs one on each side
        revs, first = resample_revolutions(xs, angle, points_per_rev, method,
                                           max_rev=p.size - 2, min_rev=1)
    else:
        revs, first = resample_revolutions(xs, angle, points_per_rev, method,
                                           max_rev=p.size - 1, angle='shaft')
    return TSA(revs.mean(axis=0), revs.shape[0], first)


class RollingTSA:
    """
    Streaming TSA over the last ``n_revs`` complete revolutions.

    :meth:`push` takes blocks of samples with their pinion angles (any block length, the
    revolutions need not align with blocks); samples of an unfinished revolution are kept
    for the next block.  A revolution is resampled (:func:`resample_revolutions`, same
    ``method`` and ``angle``) once ``margin`` samples beyond its end have arrived, so it
    sees the same neighbourhood as in a long record: the rolling TSA of a window equals
    :func:`tsa_from_angle` of any record holding those revolutions with their margins
    (default :func:`band_limited_margin` for ``'band_limited'``, 16 for the splines,
    whose end effects decay by about 0.27 per sample).  The first revolution used is the
    first that starts at least ``margin`` samples into the stream (and, for
    ``'once_per_rev'``, after the crossing of the revolution before it).  If the shaft
    stops and more than ``max_buffer`` samples pile up without a revolution, the oldest
    are dropped and the stream is re-synchronised.
    """

    def __init__(self, points_per_rev: int = 2048, n_revs: int = 10,
                 method: str = 'band_limited', margin: int | None = None,
                 max_buffer: int = 1 << 20, angle: str = 'once_per_rev'):
        if n_revs < 1:
            raise ValueError(f'n_revs must be >= 1, got {n_revs}')
        if points_per_rev < 4:
            raise ValueError(f'points_per_rev must be >= 4, got {points_per_rev}')
        if method not in TSA_METHODS:
            raise ValueError(f"method must be one of {', '.join(TSA_METHODS)}, got {method!r}")
        if angle not in TSA_ANGLES or (method != 'band_limited' and angle != 'shaft'):
            raise ValueError(f'angle {angle!r} does not go with method {method!r}')
        if margin is None:
            margin = band_limited_margin() if method == 'band_limited' else 16
        if method == 'band_limited':
            margin = max(int(margin), band_limited_margin())
        self.points_per_rev = int(points_per_rev)
        self.n_revs = int(n_revs)
        self.method = method
        self.angle = angle
        self.margin = max(int(margin), 1)
        self.max_buffer = int(max_buffer)
        self._ring = np.zeros((self.n_revs, self.points_per_rev))
        self.reset()

    def reset(self) -> None:
        """Forget all revolutions and buffered samples."""
        self._x: FloatArray | None = None
        self._a: FloatArray | None = None
        self._next_rev: int | None = None
        self._count = 0
        self._pos = 0
        self.total_revs = 0
        self.last_rev: int | None = None

    @property
    def n_stored(self) -> int:
        """Return the number of revolutions in the window (at most ``n_revs``)."""
        return min(self._count, self.n_revs)

    @property
    def full(self) -> bool:
        return self._count >= self.n_revs

    @property
    def lookahead_revs(self) -> int:
        """Revolutions after a revolution's end before it can be resampled (the next crossing)."""
        return 1 if self.angle == 'once_per_rev' else 0

    def ready_at(self, end_rev: int) -> tuple[float, int]:
        """
        When revolutions up to ``end_rev - 1`` can be resampled: ``(angle, samples)``.

        They are, once a block's angle at ``samples`` samples before its last sample
        reaches ``angle``.
        """
        if self.lookahead_revs:
            return TWO_PI * (end_rev + self.lookahead_revs), 0
        return TWO_PI * end_rev, self.margin

    def push(self, x: ArrayLike, angle_rad: ArrayLike) -> int:
        """Add a block; return the number of revolutions completed by it."""
        xs = np.asarray(x, dtype=float).ravel()
        a = np.asarray(angle_rad, dtype=float).ravel()
        if xs.size != a.size:
            raise ValueError(f'signal and angle differ in length ({xs.size} != {a.size})')
        if xs.size == 0:
            return 0
        if self._x is not None:
            if not a[0] > self._a[-1]:
                raise ValueError('angle must increase across blocks')
            xs = np.concatenate((self._x, xs))
            a = np.concatenate((self._a, a))
        _check_angle(a)
        m = self.margin
        done = 0
        r_first, r_end = _rev_range(a, m, self.angle)
        if self._next_rev is None and r_end > r_first:
            self._next_rev = r_first
        if self._next_rev is not None and r_end > self._next_rev:
            revs = _resample(xs, a, self._next_rev, r_end, self.points_per_rev,
                             self.method, pad=m, angle=self.angle)
            for row in revs[-self.n_revs:]:
                self._ring[self._pos] = row
                self._pos = (self._pos + 1) % self.n_revs
            done = revs.shape[0]
            self._count += done
            self.total_revs += done
            self._next_rev = r_end
            self.last_rev = r_end - 1
        if self._next_rev is not None:
            back = 1 if self.angle == 'once_per_rev' else 0    # the crossing before
            keep = max(int(np.searchsorted(a, TWO_PI * (self._next_rev - back))) - m - 1, 0)
        else:
            keep = 0
        self._x, self._a = xs[keep:].copy(), a[keep:].copy()
        if self._x.size > self.max_buffer:
            self._x = self._x[-self.max_buffer // 2:]
            self._a = self._a[-self.max_buffer // 2:]
            self._next_rev = None
        return done

    def revolutions(self) -> FloatArray:
        """Return the stored revolutions, oldest first, shape (n_stored, P)."""
        k = self.n_stored
        if k < self.n_revs:
            return self._ring[:k].copy()
        return np.roll(self._ring, -self._pos, axis=0)

    def tsa(self) -> TSA | None:
        """Return the average of the stored revolutions, or None before the first one."""
        k = self.n_stored
        if k == 0:
            return None
        return TSA(self._ring[:k].mean(axis=0), k, int(self.last_rev) - k + 1)


def order_amplitudes(tsa: ArrayLike) -> FloatArray:
    """
    Peak amplitude per shaft order of a one-revolution TSA (rFFT bin m = order m).

    ``2 |X_m| / P`` for 0 < m < P/2, ``|X_m| / P`` at m = 0 and at m = P/2.  Exact for the
    shaft-locked components: no window, no leakage.
    """
    s = _as_1d(tsa, 'tsa')
    amp = np.abs(np.fft.rfft(s)) * (2.0 / s.size)
    amp[0] *= 0.5
    if s.size % 2 == 0:
        amp[-1] *= 0.5
    return amp


# -- regular / residual / difference ---------------------------------------------------
@dataclass(frozen=True)
class TSAComponents:
    """
    The TSA split into its parts (all of length P, one revolution).

    * ``regular``: DC, shaft orders 1..``n_shaft_orders`` and every mesh harmonic
      ``h Z`` (h >= 1, up to the Nyquist order P/2);
    * ``residual`` = TSA - regular (still holds the sidebands and everything else);
    * ``difference`` = residual minus the sidebands ``h Z +/- k`` for k = 1..
      ``difference_sidebands`` (1: the first-order sidebands, the classical FM4 input).

    ``amplitudes`` is :func:`order_amplitudes` of the TSA.
    """

    tsa: FloatArray
    regular: FloatArray
    residual: FloatArray
    difference: FloatArray
    amplitudes: FloatArray
    teeth: int


@functools.lru_cache(maxsize=32)
def _order_masks(points: int, teeth: int, n_shaft_orders: int,
                 difference_sidebands: int) -> tuple[NDArray, NDArray]:
    """
    Return the bins of the regular signal and of the first-order sidebands.

    Cached: a monitor asks for the same ones every update; the arrays are read-only.
    """
    nb = points // 2 + 1
    orders = np.arange(nb)
    regular = (orders == 0) | ((orders % teeth) == 0) | (orders <= n_shaft_orders)
    sidebands = np.zeros(nb, dtype=bool)
    mesh = orders[(orders > 0) & (orders % teeth == 0)]
    for k in range(1, difference_sidebands + 1):
        for b in (mesh - k, mesh + k):
            b = b[(b >= 0) & (b < nb)]
            sidebands[b] = True
    sidebands &= ~regular
    regular.flags.writeable = False
    sidebands.flags.writeable = False
    return regular, sidebands


def decompose_tsa(tsa: ArrayLike, teeth: int, n_shaft_orders: int = 2,
                  difference_sidebands: int = 1) -> TSAComponents:
    """
    Regular, residual and difference signals of a TSA (docs/monitor.md, "Definitions").

    Which residual: the classical one (Stewart; Zakrajsek et al. for NA4): TSA minus the
    regular signal, where regular = DC + shaft orders 1..``n_shaft_orders`` (default 2:
    once- and twice-per-revolution, unbalance and misalignment) + all mesh harmonics ``hZ``.
    The first-order sidebands stay in the residual and are removed in the difference
    signal.  Done exactly by zeroing rFFT bins (one revolution per record: order = bin).
    ``teeth`` is the tooth count of the gear on the averaged shaft (pinion: 30).
    """
    s = _as_1d(tsa, 'tsa')
    teeth = int(teeth)
    if teeth < 1 or teeth > s.size // 2:
        raise ValueError(f'teeth must be in 1..{s.size // 2} for {s.size} points per rev')
    if n_shaft_orders < 0 or difference_sidebands < 0:
        raise ValueError('n_shaft_orders and difference_sidebands must be >= 0')
    spec = np.fft.rfft(s)
    regular_mask, sb_mask = _order_masks(s.size, teeth, n_shaft_orders, difference_sidebands)
    regular = np.fft.irfft(np.where(regular_mask, spec, 0.0), n=s.size)
    residual = s - regular
    difference = residual - np.fft.irfft(np.where(sb_mask, spec, 0.0), n=s.size)
    amp = np.abs(spec) * (2.0 / s.size)
    amp[0] *= 0.5
    if s.size % 2 == 0:
        amp[-1] *= 0.5
    return TSAComponents(s.copy(), regular, residual, difference, amp, teeth)


DEGENERATE_RATIO = 1e-5
"""A residual (or difference signal) whose RMS is below this fraction of the TSA's (-100 dB)
is the floor of the arithmetic, not a signal: its shape indicators are not defined
(:func:`degenerate`).  The band-limited TSA's floor is about 2e-6 of its RMS (the
anti-imaging filter's 100 dB stop band: pure mesh harmonics give a residual of 1.8e-6, the
noise-free simulation of the healthy gear 2.8e-6)."""


def degenerate(part: ArrayLike, tsa: ArrayLike, ratio: float = DEGENERATE_RATIO) -> bool:
    """
    Whether ``part`` (a residual or difference signal of ``tsa``) is too small to have a shape.

    True when ``rms(part) < ratio * rms(tsa)`` (or the TSA is constant).  Kurtosis, crest
    factor, FM4, M6A, M8A and NA4 of such a signal measure the rounding of the arithmetic,
    not the gear: they are reported as not defined (``nan``).
    """
    ref = rms(tsa)
    return not (ref > 0.0 and rms(part) >= ratio * ref)


@dataclass(frozen=True)
class TSAIndicators:
    """
    The indicators of one TSA (:func:`tsa_indicators`).

    ``values``: ``fm0``, ``fm4``, ``m6a``, ``m8a``, ``na4`` (``nan`` without a history),
    ``energy_ratio``, ``ser``, ``residual_rms``, ``residual_kurtosis``,
    ``residual_crest_factor``; ``sidebands``: :func:`sideband_amplitudes` of ``harmonics``;
    ``parts``: the :class:`TSAComponents`.
    """

    values: dict[str, float]
    sidebands: FloatArray
    parts: TSAComponents


def tsa_indicators(tsa: ArrayLike, teeth: int, harmonics: Sequence[int] = (1,),
                   n_sidebands: int = 6, ser_harmonic: int = 1, n_shaft_orders: int = 2,
                   na4: NA4History | None = None) -> TSAIndicators:
    """
    Every TSA-based indicator of one average, as the monitor and ``gear-vib indicators`` give them.

    :func:`decompose_tsa` (classical residual; difference = residual minus the first-order
    sidebands), then FM0, FM4, M6A, M8A, NA4 (``na4``: the run history, updated), energy
    ratio, residual RMS / kurtosis / crest factor and the Sideband Energy Ratio of mesh
    harmonic ``ser_harmonic`` with ``min(n_sidebands, 6)`` sidebands a side.  Shape
    indicators of a :func:`degenerate` residual or difference signal are ``nan`` (and a
    degenerate residual does not enter NA4's history); so is the SER of a mesh harmonic
    whose line is below :data:`DEGENERATE_RATIO` of the TSA's RMS.
    """
    parts = decompose_tsa(tsa, teeth, n_shaft_orders)
    res_bad = degenerate(parts.residual, parts.tsa)
    diff_bad = degenerate(parts.difference, parts.tsa)
    n_ser = min(int(n_sidebands), 6)
    if ser_harmonic < 1 or ser_harmonic * teeth + n_ser >= parts.amplitudes.size:
        raise ValueError(f'ser_harmonic {ser_harmonic}: its sidebands are beyond the TSA')
    ser_bad = not (parts.amplitudes[ser_harmonic * teeth]
                   >= DEGENERATE_RATIO * rms(parts.tsa) > 0.0)
    values = {
        'fm0': fm0(parts.tsa, teeth),
        'fm4': _NAN if diff_bad else fm4(parts.difference),
        'm6a': _NAN if diff_bad else m6a(parts.difference),
        'm8a': _NAN if diff_bad else m8a(parts.difference),
        'na4': _NAN if (res_bad or na4 is None) else na4.update(parts.residual),
        'energy_ratio': energy_ratio(parts.difference, parts.regular),
        'ser': (tsa_sideband_energy_ratio(parts.amplitudes, teeth, ser_harmonic, n_ser)
                if n_ser >= 1 and not ser_bad else _NAN),
        'residual_rms': rms(parts.residual),
        'residual_kurtosis': _NAN if res_bad else kurtosis(parts.residual),
        'residual_crest_factor': _NAN if res_bad else crest_factor(parts.residual),
    }
    sb = sideband_amplitudes(parts.amplitudes, teeth, harmonics, n_sidebands)
    return TSAIndicators(values, sb, parts)


def method2_residual(cracked: ArrayLike, healthy: ArrayLike) -> FloatArray:
    """
    Return the "Method 2" residual (Wu, Zuo & Parey 2008, as used by the paper for Eqs. 23-24).

    The response of the cracked gear minus the response of the healthy gear at the same
    operating point, sample by sample (same start time, rate and speed).  Simulation only;
    in the field the nearest thing is a TSA minus a healthy baseline TSA.
    """
    c = _as_1d(cracked, 'cracked')
    h = _as_1d(healthy, 'healthy')
    if c.shape != h.shape:
        raise ValueError(f'cracked and healthy differ in length ({c.size} != {h.size})')
    return c - h


# -- gear indicators -------------------------------------------------------------------
def fm0(tsa: ArrayLike, teeth: int, n_harmonics: int | None = None) -> float:
    """
    FM0 = peak-to-peak of the TSA / sum of the mesh-harmonic amplitudes (Stewart 1977).

    Harmonics ``h = 1..n_harmonics`` of the mesh order ``Z`` (default: all up to the
    Nyquist order of the TSA).  Amplitudes are peak amplitudes, so a pure mesh sine gives
    FM0 = 2.  ``nan`` if the denominator is zero.
    """
    s = _as_1d(tsa, 'tsa')
    amp = order_amplitudes(s)
    top = (amp.size - 1) // teeth if n_harmonics is None else int(n_harmonics)
    bins = teeth * np.arange(1, top + 1)
    bins = bins[bins < amp.size]
    denom = float(amp[bins].sum())
    if not denom > 0.0:
        return _NAN
    return float(np.ptp(s)) / denom


def fm4(difference: ArrayLike) -> float:
    """FM4 = kurtosis of the difference signal (Stewart 1977), :func:`kurtosis`; ~3 healthy."""
    return kurtosis(difference)


def m6a(difference: ArrayLike) -> float:
    """
    M6A = N^2 sum d^6 / (sum d^2)^3 of the difference signal (Martin 1989); 15 Gaussian.

    Deviations ``d`` are about the mean (the same for a zero-mean difference signal).
    """
    return standardized_moment(difference, 6)


def m8a(difference: ArrayLike) -> float:
    """
    M8A = N^3 sum d^8 / (sum d^2)^4 of the difference signal (Martin 1989); 105 Gaussian.

    The factor is N^3 (= m8 / m2^4), not N^2 as in two public codes.
    """
    return standardized_moment(difference, 8)


class NA4History:
    """
    NA4 with its run history kept incrementally (Zakrajsek, Townsend, Decker 1993).

    NA4 of record j = m4(residual_j) / (mean over records 1..j of m2(residual_i))^2, with
    m_k the central moments of one record (``mean((r - rbar)^k)``).  The current record is
    part of the mean, as in the original definition; only the count and the running mean of
    the variances are stored (Welford-style mean update), so the history costs O(1).
    """

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Start a new run (forget the variances of earlier records)."""
        self.n_records = 0
        self.mean_variance = 0.0

    @staticmethod
    def _moments(residual: ArrayLike) -> tuple[float, float]:
        r = _as_1d(residual, 'residual')
        _, d = _centre(r)
        d2 = d * d
        return float(d2.mean()), float(np.dot(d2, d2)) / r.size

    def peek(self, residual: ArrayLike) -> float:
        """NA4 the record would get, without adding it to the history."""
        m2, m4 = self._moments(residual)
        mean_var = self.mean_variance + (m2 - self.mean_variance) / (self.n_records + 1)
        return m4 / mean_var ** 2 if mean_var > 0.0 else _NAN

    def update(self, residual: ArrayLike) -> float:
        """Add a record (ignored if non-finite) and return its NA4 (``nan``: zero variance)."""
        m2, m4 = self._moments(residual)
        if not (math.isfinite(m2) and math.isfinite(m4)):
            return _NAN
        self.n_records += 1
        self.mean_variance += (m2 - self.mean_variance) / self.n_records
        return m4 / self.mean_variance ** 2 if self.mean_variance > 0.0 else _NAN


def energy_ratio(difference: ArrayLike, regular: ArrayLike) -> float:
    """Energy ratio = RMS(difference) / RMS(regular) (Swansson 1980); ``nan`` for RMS 0."""
    den = rms(regular)
    return rms(difference) / den if den > 0.0 else _NAN


def sideband_amplitudes(amplitudes: ArrayLike, teeth: int, harmonics: Sequence[int],
                        n_sidebands: int) -> FloatArray:
    """
    Amplitudes ``A(h Z + k)`` from an order spectrum (:func:`order_amplitudes`).

    Same layout as :func:`sideband_frequencies`: row per harmonic, column ``k + n`` for
    k = -n..n (centre: the mesh harmonic).  Orders outside the spectrum give ``nan``.
    """
    amp = _as_1d(amplitudes, 'amplitudes')
    orders = sideband_orders(teeth, harmonics, n_sidebands)
    ok = (orders >= 0) & (orders < amp.size)
    out = np.full(orders.shape, _NAN)
    out[ok] = amp[orders[ok]]
    return out


def sideband_energy_ratio(row: ArrayLike, n_sidebands: int = 6) -> float:
    """
    SER = sum over k = 1..n of both sidebands / the centre line (Bently Nevada; n = 6).

    ``row``: amplitudes laid out as one row of :func:`sideband_amplitudes` or of
    :class:`LineAmplitudes` applied to :func:`sideband_frequencies` (odd length, centre =
    mesh harmonic).  ``nan`` if the centre amplitude is zero.
    """
    r = _as_1d(row, 'row')
    c = r.size // 2
    if r.size % 2 != 1 or n_sidebands > c or n_sidebands < 1:
        raise ValueError(f'row of length {r.size} cannot hold {n_sidebands} sidebands a side')
    centre = float(r[c])
    if not centre > 0.0:
        return _NAN
    side = r[c - n_sidebands:c].sum() + r[c + 1:c + 1 + n_sidebands].sum()
    return float(side) / centre


def tsa_sideband_energy_ratio(amplitudes: ArrayLike, teeth: int, harmonic: int = 1,
                              n_sidebands: int = 6) -> float:
    """SER of mesh harmonic ``harmonic`` from an order spectrum (exact TSA bins)."""
    row = sideband_amplitudes(amplitudes, teeth, [harmonic], n_sidebands)[0]
    return sideband_energy_ratio(row, n_sidebands)


# -- streaming moments -----------------------------------------------------------------
@dataclass(frozen=True)
class Moments:
    """
    Count, mean and central power sums ``sum (x - mean)^p`` (p = 2, 3, 4) of a sample.

    Mergeable without loss (Pebay 2008, SAND2008-6212, Eqs. 3.1 and 2.1-2.2 for p <= 4):
    the merge of two blocks equals the statistics of their concatenation, so per-block
    statistics (two vectorised passes, :meth:`of`) combine into rolling or run totals.
    Welford's / Terriberry's per-sample update is the special case of merging a one-sample
    block.  Unlike raw power sums, this stays exact under a large DC offset.
    """

    n: int = 0
    mean: float = 0.0
    sum2: float = 0.0
    sum3: float = 0.0
    sum4: float = 0.0

    @classmethod
    def of(cls, x: ArrayLike) -> Moments:
        """Statistics of one block (flattened; an empty block gives the empty Moments)."""
        a = np.asarray(x, dtype=float).ravel()
        if a.size == 0:
            return cls()
        mean, d = _centre(a)
        d2 = d * d
        return cls(int(a.size), mean, float(d2.sum()), float(np.dot(d2, d)),
                   float(np.dot(d2, d2)))

    def merge(self, other: Moments) -> Moments:
        """Statistics of the union of both samples (Pebay 2008, pairwise update)."""
        if other.n == 0:
            return self
        if self.n == 0:
            return other
        na, nb = float(self.n), float(other.n)
        n = na + nb
        delta = other.mean - self.mean
        d_n = delta / n
        mean = self.mean + nb * d_n
        s2 = self.sum2 + other.sum2 + delta * d_n * na * nb
        s3 = (self.sum3 + other.sum3 + delta * d_n * d_n * na * nb * (na - nb)
              + 3.0 * d_n * (na * other.sum2 - nb * self.sum2))
        s4 = (self.sum4 + other.sum4
              + delta * d_n ** 3 * na * nb * (na * na - na * nb + nb * nb)
              + 6.0 * d_n * d_n * (na * na * other.sum2 + nb * nb * self.sum2)
              + 4.0 * d_n * (na * other.sum3 - nb * self.sum3))
        return Moments(self.n + other.n, mean, s2, s3, s4)

    __add__ = merge

    @property
    def variance(self) -> float:
        """Return the population variance ``sum2 / n`` (``nan`` if empty)."""
        return self.sum2 / self.n if self.n else _NAN

    @property
    def sample_variance(self) -> float:
        """Unbiased variance ``sum2 / (n - 1)`` (``nan`` below two samples)."""
        return self.sum2 / (self.n - 1) if self.n > 1 else _NAN

    @property
    def rms(self) -> float:
        """RMS about the mean (paper Eq. 23), ``sqrt(variance)``."""
        return math.sqrt(self.variance) if self.n else _NAN

    @property
    def skewness(self) -> float:
        """``m3 / m2^1.5`` (biased form); ``nan`` for a zero variance."""
        if not self.sum2 > 0.0:
            return _NAN
        return math.sqrt(self.n) * self.sum3 / self.sum2 ** 1.5

    @property
    def kurtosis(self) -> float:
        """``m4 / m2^2`` (paper Eq. 24, 3 for Gaussian); ``nan`` for a zero variance."""
        if not self.sum2 > 0.0:
            return _NAN
        return self.n * self.sum4 / self.sum2 ** 2


class RollingMoments:
    """
    Moments of the last ``n_blocks`` blocks, O(1) amortised merges per block.

    Blocks are never subtracted (that would be unstable): a two-stack sliding-window
    aggregation keeps, for the older blocks, suffix merges and, for the newer ones, a
    running merge; the window total is one merge of the two.
    """

    def __init__(self, n_blocks: int):
        if n_blocks < 1:
            raise ValueError(f'n_blocks must be >= 1, got {n_blocks}')
        self.n_blocks = int(n_blocks)
        self.reset()

    def reset(self) -> None:
        self._front: list[Moments] = []   # suffix aggregates, oldest block on top (end)
        self._back: list[Moments] = []    # newer blocks, in arrival order
        self._back_total = Moments()

    def __len__(self) -> int:
        return len(self._front) + len(self._back)

    def push(self, block: ArrayLike | Moments) -> Moments:
        """Add a block (samples or its :class:`Moments`); return the window's moments."""
        m = block if isinstance(block, Moments) else Moments.of(block)
        self._back.append(m)
        self._back_total = self._back_total.merge(m)
        if len(self) > self.n_blocks:
            if not self._front:
                agg = Moments()
                for b in reversed(self._back):
                    agg = b.merge(agg)
                    self._front.append(agg)
                self._back = []
                self._back_total = Moments()
            self._front.pop()
        return self.total

    @property
    def total(self) -> Moments:
        """Moments of all blocks in the window."""
        front = self._front[-1] if self._front else Moments()
        return front.merge(self._back_total)


# -- pipeline --------------------------------------------------------------------------
@dataclass(frozen=True)
class PipelineConfig:
    """
    Settings of :class:`IndicatorPipeline` (defaults: the paper's pair, 51.2 kHz).

    ``shaft_hz`` is the nominal pinion rotation frequency (Table 2: 2000 rpm); the windows
    hold ``window_revs`` revolutions: ``round(window_revs fs / shaft_hz)`` samples for the
    time-domain lines and ``round(that / block_size)`` blocks of rolling moments.
    """

    sample_rate_hz: float = 51200.0
    teeth: int = 30
    shaft_hz: float = 2000.0 / 60.0
    block_size: int = 1024
    window_revs: int = 10
    points_per_rev: int = 2048
    harmonics: tuple[int, ...] = (1, 2, 3, 4)
    n_sidebands: int = 6
    n_shaft_orders: int = 2
    line_window: str = 'hft90d'
    retune_bins: float = 0.5
    ser_harmonic: int = 1
    tsa_angle: str = 'once_per_rev'

    def __post_init__(self) -> None:
        checks = (
            ('sample_rate_hz', self.sample_rate_hz > 0),
            ('teeth', self.teeth >= 1 and self.teeth <= self.points_per_rev // 2),
            ('shaft_hz', 0 < self.shaft_hz < self.sample_rate_hz / 2),
            ('block_size', self.block_size >= 1),
            ('window_revs', self.window_revs >= 1),
            ('points_per_rev', self.points_per_rev >= 4),
            ('harmonics', len(self.harmonics) >= 1 and min(self.harmonics) >= 1),
            ('n_sidebands', self.n_sidebands >= 0),
            ('n_shaft_orders', self.n_shaft_orders >= 0),
            ('line_window', self.line_window in _LOBE_BINS),
            ('retune_bins', self.retune_bins >= 0),
            ('ser_harmonic', self.ser_harmonic >= 1),
            ('tsa_angle', self.tsa_angle in TSA_ANGLES),
        )
        for name, ok in checks:
            if not ok:
                raise ValueError(f'{name}: invalid value {getattr(self, name)!r}')

    @classmethod
    def from_params(cls, params: Mapping[str, object], **overrides: object) -> PipelineConfig:
        """
        Build a configuration from the package parameters.

        From the package parameters (``pinion_teeth``, ``pinion_speed_rpm``,
        ``sample_rate_hz``; see :mod:`gear_vib_sim.physics.params`).
        """
        kw: dict[str, object] = {}
        if 'pinion_teeth' in params:
            kw['teeth'] = int(params['pinion_teeth'])
        if 'pinion_speed_rpm' in params:
            kw['shaft_hz'] = float(params['pinion_speed_rpm']) / 60.0
        if 'sample_rate_hz' in params:
            kw['sample_rate_hz'] = float(params['sample_rate_hz'])
        kw.update(overrides)
        return cls(**kw)

    @property
    def mesh_hz(self) -> float:
        return self.teeth * self.shaft_hz

    @property
    def window_samples(self) -> int:
        return int(round(self.window_revs * self.sample_rate_hz / self.shaft_hz))

    @property
    def rolling_blocks(self) -> int:
        return max(1, int(round(self.window_samples / self.block_size)))


@dataclass
class IndicatorFrame:
    """
    What one block produced.

    ``scalars`` always holds every key; values not available yet are ``nan``.  Block keys:
    ``rms``, ``kurtosis``, ``crest_factor``; rolling window: ``rolling_rms``,
    ``rolling_skewness``, ``rolling_kurtosis``, ``line_ser`` (time-domain SER of the first
    harmonic in ``harmonics``); TSA (updated when ``tsa_updated``, else the last values):
    ``fm0``, ``fm4``, ``m6a``, ``m8a``, ``na4``, ``energy_ratio``, ``ser``,
    ``residual_rms``, ``residual_kurtosis``.  ``lines`` (time domain, at ``line_freqs_hz``)
    and ``sidebands`` (TSA orders) are :func:`sideband_frequencies`-shaped tables.
    """

    scalars: dict[str, float]
    lines: FloatArray | None = None
    line_freqs_hz: FloatArray | None = None
    sidebands: FloatArray | None = None
    tsa_updated: bool = False
    new_revs: int = 0


_TSA_KEYS = ('fm0', 'fm4', 'm6a', 'm8a', 'na4', 'energy_ratio', 'ser', 'residual_rms',
             'residual_kurtosis')


class IndicatorPipeline:
    """
    The whole indicator set, block by block (the core of a monitoring node).

    Per block: RMS, kurtosis and crest factor of the block; rolling moments over the
    window; flat-top line amplitudes of mesh harmonics and sidebands over the last window
    of raw samples (at the nominal speed ``shaft_hz``; when angles are given, at the mean
    speed over the window: the matrix is rebuilt when the highest line would move by more
    than ``retune_bins`` bins, default 0.5, where the flat top still reads within 0.05 %,
    so a steady speed costs no rebuild); and, when
    the pinion angle is given, a rolling TSA of ``window_revs`` revolutions whose
    indicators are recomputed each time a revolution completes, once the window is full.
    NA4's history counts every such TSA.
    """

    def __init__(self, config: PipelineConfig | None = None):
        self.config = config or PipelineConfig()
        c = self.config
        self._roll = RollingMoments(c.rolling_blocks)
        self._tsa = RollingTSA(c.points_per_rev, c.window_revs, angle=c.tsa_angle)
        self._na4 = NA4History()
        self._win = np.zeros(0)
        self._awin = np.zeros(0)
        self._line_shaft_hz = c.shaft_hz
        self._lines = self._make_lines(c.shaft_hz)
        self._last_tsa = dict.fromkeys(_TSA_KEYS, _NAN)
        self._last_sidebands: FloatArray | None = None

    def _make_lines(self, shaft_hz: float) -> LineAmplitudes:
        c = self.config
        freqs = sideband_frequencies(c.teeth * shaft_hz, shaft_hz, c.harmonics, c.n_sidebands)
        freqs = np.clip(freqs, 0.0, c.sample_rate_hz / 2)
        self._line_shaft_hz = shaft_hz
        return LineAmplitudes(freqs, c.sample_rate_hz, c.window_samples, c.line_window)

    def reset(self) -> None:
        """Forget all windows and the NA4 history."""
        self.__init__(self.config)

    def push(self, x: ArrayLike, angle_rad: ArrayLike | None = None) -> IndicatorFrame:
        """Process one block of samples (and optionally its pinion angles)."""
        c = self.config
        xs = _as_1d(x)
        m = Moments.of(xs)
        r = m.rms
        out = {'rms': r, 'kurtosis': m.kurtosis,
               'crest_factor': float(np.max(np.abs(xs))) / r if r > 0.0 else _NAN}
        w = self._roll.push(m)
        out.update(rolling_rms=w.rms, rolling_skewness=w.skewness, rolling_kurtosis=w.kurtosis)

        n_win = c.window_samples
        self._win = np.concatenate((self._win, xs))[-n_win:]
        if angle_rad is not None:
            a = _as_1d(angle_rad, 'angle')
            if a.size != xs.size:
                raise ValueError(f'signal and angle differ in length ({xs.size} != {a.size})')
            self._awin = np.concatenate((self._awin, a))[-n_win:]
        lines = None
        out['line_ser'] = _NAN
        if self._win.size == n_win:
            if self._awin.size == n_win:
                self._retune_lines()
            lines = self._lines.amplitudes(self._win)
            if c.n_sidebands >= 1:
                out['line_ser'] = sideband_energy_ratio(lines[0], min(c.n_sidebands, 6))

        new = 0
        updated = False
        if angle_rad is not None:
            new = self._tsa.push(xs, a)
            if new and self._tsa.full:
                self._update_tsa()
                updated = True
        out.update(self._last_tsa)
        return IndicatorFrame(out, lines, self._lines.freqs_hz if lines is not None else None,
                              self._last_sidebands, updated, new)

    def _retune_lines(self) -> None:
        """Rebuild the line matrix if the window's mean speed moved the top line too far."""
        c = self.config
        aw = self._awin
        f_shaft = (aw[-1] - aw[0]) / TWO_PI * c.sample_rate_hz / (aw.size - 1)
        top = float(np.max(self._lines.freqs_hz))
        shift = abs(f_shaft / self._line_shaft_hz - 1.0) * top
        if f_shaft > 0 and shift > c.retune_bins * self._lines.resolution_hz:
            self._lines = self._make_lines(f_shaft)

    def _update_tsa(self) -> None:
        c = self.config
        got = tsa_indicators(self._tsa.tsa().signal, c.teeth, c.harmonics, c.n_sidebands,
                             c.ser_harmonic, c.n_shaft_orders, self._na4)
        self._last_tsa = {k: got.values[k] for k in _TSA_KEYS}
        self._last_sidebands = got.sidebands
