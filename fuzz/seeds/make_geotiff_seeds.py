#!/usr/bin/env python3
"""Writes the GeoTIFF fuzz seeds (synthetic: no real terrain is copied into the repo).

Little-endian int16, uncompressed strips, ModelPixelScale + ModelTiepoint, GeoKeys
(geographic, pixel-is-area), GDAL_NODATA -32768 with one void. Each seed starts with the
8 window-choice bytes of fuzz/common/mod.rs. Run from the project root.
"""
import struct


def tiff(w, h, rows_per_strip, nodata=b"-32768\0"):
    data = b"".join(struct.pack("<h", (100 + 3 * c + 7 * r) if (r, c) != (1, 2) else -32768)
                    for r in range(h) for c in range(w))
    nstrips = (h + rows_per_strip - 1) // rows_per_strip
    strip_bytes = [min(rows_per_strip, h - k * rows_per_strip) * w * 2 for k in range(nstrips)]
    short = lambda v: struct.pack("<H", v)
    long = lambda v: struct.pack("<I", v)
    tags = [
        (256, 3, 1, short(w)), (257, 3, 1, short(h)), (258, 3, 1, short(16)), (259, 3, 1, short(1)),
        (262, 3, 1, short(1)), (273, 4, nstrips, None), (277, 3, 1, short(1)),
        (278, 3, 1, short(rows_per_strip)), (279, 4, nstrips, b"".join(long(b) for b in strip_bytes)),
        (339, 3, 1, short(2)),
        (33550, 12, 3, struct.pack("<3d", 0.01, 0.01, 0.0)),
        (33922, 12, 6, struct.pack("<6d", 0, 0, 0, 5.74, 50.19, 0)),
        (34735, 3, 12, struct.pack("<12H", 1, 1, 0, 2, 1024, 0, 1, 2, 1025, 0, 1, 1)),
        (42113, 2, len(nodata), nodata),
    ]
    extra_at = 8 + 2 + 12 * len(tags) + 4
    extra, offsets = b"", {}
    for tag, _, _, val in tags:
        if val is not None and len(val) > 4:
            offsets[tag] = extra_at + len(extra)
            extra += val + (b"\0" if len(val) % 2 else b"")
    so_at = extra_at + len(extra)
    img_at = so_at + (4 * nstrips if nstrips > 1 else 0)
    so_vals, o = [], img_at
    for b in strip_bytes:
        so_vals.append(o)
        o += b
    so_bytes = b"".join(long(v) for v in so_vals)
    if nstrips > 1:
        extra += so_bytes
    out = b"II*\0" + long(8) + short(len(tags))
    for tag, ty, cnt, val in tags:
        if tag == 273:
            field = so_bytes if nstrips == 1 else long(so_at)
        elif len(val) > 4:
            field = long(offsets[tag])
        else:
            field = val.ljust(4, b"\0")
        out += short(tag) + short(ty) + long(cnt) + field
    return out + long(0) + extra + data


if __name__ == "__main__":
    none, window = bytes(8), bytes([1, 0, 5, 0, 9, 0, 3, 0])
    for name, pre, args in [("strips0", none, (13, 11, 4)), ("strips1", window, (13, 11, 4)),
                            ("onestrip", none, (6, 5, 5))]:
        with open(f"fuzz/seeds/geotiff/{name}.bin", "wb") as f:
            f.write(pre + tiff(*args))
