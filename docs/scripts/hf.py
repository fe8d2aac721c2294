#!/usr/bin/env python3
"""High-frequency content of a `bench sim --csv` trajectory (pure Python 3).

Usage: hf.py FILE.csv [CUTOFF_HZ]   (default cut-off 6 Hz)

For u and for the tracking error e = y - yr: a 4th-order Butterworth
high-pass (two bilinear biquads, run forward then backward, so zero phase),
then, on the windows [0, 2), [2, 5) and [5, end) s, the RMS of the
high-passed signal and its dominant frequency (DFT peak between the cut-off
and 200 Hz, 0.25 Hz steps, on the signal resampled at 1 kHz). Also the total
variation of u per second on the same windows (the index `bench sim` reports
for [0, 2) and [5, end)). Prints one line per signal.
"""
import csv, math, sys

def biquad_hp(fc, fs, q):
    w = math.tan(math.pi * fc / fs)
    n = 1 / (1 + w / q + w * w)
    b = (n, -2 * n, n)
    a = (2 * (w * w - 1) * n, (1 - w / q + w * w) * n)
    return b, a

def run(x, b, a):
    y, x1, x2, y1, y2 = [], 0.0, 0.0, 0.0, 0.0
    for v in x:
        o = b[0] * v + b[1] * x1 + b[2] * x2 - a[0] * y1 - a[1] * y2
        x2, x1, y2, y1 = x1, v, y1, o
        y.append(o)
    return y

def highpass(x, fc, fs):
    qs = (1 / (2 * math.cos(math.pi / 8)), 1 / (2 * math.cos(3 * math.pi / 8)))
    y = [v - x[0] for v in x]
    for q in qs:
        y = run(y, *biquad_hp(fc, fs, q))
    y = y[::-1]
    y = [v - y[0] for v in y]
    for q in qs:
        y = run(y, *biquad_hp(fc, fs, q))
    return y[::-1]

def peak(x, dt, fmin, fmax=200.0, df=0.25):
    best, f = (0.0, 0.0), fmin
    while f <= fmax:
        w = 2 * math.pi * f * dt
        c = sum(v * math.cos(w * i) for i, v in enumerate(x))
        s = sum(v * math.sin(w * i) for i, v in enumerate(x))
        best = max(best, (c * c + s * s, f))
        f += df
    return best[1]

def main():
    path = sys.argv[1]
    fc = float(sys.argv[2]) if len(sys.argv) > 2 else 6.0
    with open(path) as fh:
        rows = [(float(r["t"]), float(r["u"]), float(r["y"]) - float(r["yr"]))
                for r in csv.DictReader(fh)]
    t = [r[0] for r in rows]
    dt = t[1] - t[0]
    dec = max(1, int(round(0.001 / dt)))
    end = t[-1] + dt
    for name, col in (("u", 1), ("y-yr", 2)):
        h = highpass([r[col] for r in rows], fc, 1 / dt)
        parts = []
        for a, b in ((0.0, 2.0), (2.0, 5.0), (5.0, end)):
            seg = [v for ti, v in zip(t, h) if a - 1e-12 <= ti < b]
            rms = math.sqrt(sum(v * v for v in seg) / len(seg))
            pk = peak(seg[::dec], dt * dec, fc)
            parts.append(f"[{a:g},{b:g}) s: rms {rms:.3g}, peak {pk:.2f} Hz")
            if name == "u":
                raw = [r[1] for r in rows if a - 1e-12 <= r[0] < b]
                tv = sum(abs(y - x) for x, y in zip(raw, raw[1:])) / ((len(raw) - 1) * dt)
                parts[-1] += f", TV {tv:.3g} N·m/s"
        print(f"{name:5s} > {fc:g} Hz  " + "   ".join(parts))

if __name__ == "__main__":
    main()
