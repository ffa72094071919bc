// Spectral density of a sampled signal: Welch's method (Hann window, segments overlapping by half,
// periodograms averaged), one-sided, in unit²/Hz; and the white-noise floor read off it.
import FFT from 'fft.js';

export interface Psd {
  f: number[];    // Hz, bin centres from fs/L to fs/2
  psd: number[];  // unit²/Hz, one-sided
  segments: number;
}

const ffts = new Map<number, FFT>();

// One-sided PSD of `x` (at `fs` Hz) from segments of `len` samples (a power of two): for each segment,
// mean removed and Hann-windowed, |X_k|²·2/(fs·Σw²) (DC and Nyquist not doubled), averaged over the
// segments. White noise of variance σ² gives 2σ²/fs in every bin. Null when x is shorter than a segment.
export function welchPsd(x: ArrayLike<number>, fs: number, len: number): Psd | null {
  if (x.length < len || !(fs > 0)) return null;
  let fft = ffts.get(len);
  if (!fft) { fft = new FFT(len); ffts.set(len, fft); }
  const w = new Float64Array(len);
  let w2 = 0;
  for (let i = 0; i < len; i++) { w[i] = 0.5 - 0.5 * Math.cos((2 * Math.PI * i) / len); w2 += w[i] * w[i]; }
  const acc = new Float64Array(len / 2 + 1);
  const seg = new Float64Array(len);
  const out = fft.createComplexArray() as number[];
  let segments = 0;
  for (let start = 0; start + len <= x.length; start += len / 2) {
    let mean = 0;
    for (let i = 0; i < len; i++) mean += x[start + i];
    mean /= len;
    for (let i = 0; i < len; i++) seg[i] = (x[start + i] - mean) * w[i];
    fft.realTransform(out, seg);
    for (let k = 0; k <= len / 2; k++) acc[k] += out[2 * k] * out[2 * k] + out[2 * k + 1] * out[2 * k + 1];
    segments++;
  }
  const f: number[] = [], psd: number[] = [];
  for (let k = 1; k <= len / 2; k++) {
    f.push((k * fs) / len);
    psd.push(((k === len / 2 ? 1 : 2) * acc[k]) / (segments * fs * w2));
  }
  return { f, psd, segments };
}

// The white-noise density, unit/√Hz one-sided (as datasheets quote it, and as `imulab allan` reports N):
// the square root of the median PSD between `lo` and `hi` (fractions of the Nyquist rate), a band
// above the bias drift and below the chip's low-pass roll-off, where a spike of vibration moves a
// median little.
export function noiseFloor(p: Psd, fs: number, lo = 0.1, hi = 0.4): number {
  const band = p.psd.filter((_, i) => p.f[i] >= lo * fs / 2 && p.f[i] <= hi * fs / 2).sort((a, b) => a - b);
  if (!band.length) return NaN;
  const m = band.length >> 1;
  return Math.sqrt(band.length % 2 ? band[m] : (band[m - 1] + band[m]) / 2);
}
