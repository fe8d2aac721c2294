#!/usr/bin/env python3
"""Re-encode a PPM (e.g. `convert FILE.png ppm:-`) as a 256-colour PNG: the
256 most frequent colours, every other colour mapped to the nearest of them.
Used to shrink the figures under docs/figures/. Usage: png256.py IN.ppm OUT.png"""
import sys, zlib, struct, collections
src, dst = sys.argv[1], sys.argv[2]
data = open(src,'rb').read()
# parse P6 header
parts = data.split(b'\n', 3)
w, h = map(int, parts[1].split()); mx = int(parts[2]); pix = parts[3]
assert mx == 255 and len(pix) == w*h*3
cnt = collections.Counter(pix[i:i+3] for i in range(0, len(pix), 3))
print("unique colours", len(cnt))
pal = [c for c,_ in cnt.most_common(256)]
idx = {c:i for i,c in enumerate(pal)}
cache = {}
def near(c):
    if c in idx: return idx[c]
    if c in cache: return cache[c]
    r,g,b = c
    best = min(range(len(pal)), key=lambda i: (pal[i][0]-r)**2+(pal[i][1]-g)**2+(pal[i][2]-b)**2)
    cache[c] = best; return best
raw = bytearray()
for y in range(h):
    raw.append(0)
    row = pix[y*w*3:(y+1)*w*3]
    raw.extend(near(row[i:i+3]) for i in range(0, len(row), 3))
def chunk(t, d): return struct.pack('>I', len(d)) + t + d + struct.pack('>I', zlib.crc32(t+d) & 0xffffffff)
png = b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, 3, 0, 0, 0)) \
    + chunk(b'PLTE', b''.join(pal)) + chunk(b'IDAT', zlib.compress(bytes(raw), 9)) + chunk(b'IEND', b'')
open(dst,'wb').write(png); print(dst, len(png))
