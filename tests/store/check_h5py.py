#!/usr/bin/python3
"""Opens a session file written by brrdf_store_write_sample with h5py and checks its layout.

Usage: check_h5py.py FILE [gzip|blosc] (the frame compression FILE was written with; default
gzip). Exits non-zero (with a message) on the first mismatch. blosc needs nothing but the Debian
package hdf5-filter-plugin-blosc-serial: Debian's libhdf5 searches its plugin folder by default.
"""
import sys

import h5py
import numpy as np


def fail(msg):
    print("FAIL: " + msg, file=sys.stderr)
    sys.exit(1)


def expect(cond, msg):
    if not cond:
        fail(msg)


def main(path, compression):
    with h5py.File(path, "r", libver="latest", swmr=True) as f:
        expect(f.attrs["format"] == b"brrdf-session", f"format attribute is {f.attrs['format']!r}")
        expect(int(f.attrs["format_version"]) == 1, "format_version != 1")
        w, h = int(f.attrs["frame_width_px"]), int(f.attrs["frame_height_px"])
        expect((w, h) == (5, 4), f"frame size {(w, h)}")
        expect(int(f.attrs["pair_count"]) == 3, "pair_count != 3")

        pix = f["/frames/pixels"]
        pix.refresh()
        expect(pix.dtype == np.uint16, f"/frames/pixels dtype {pix.dtype}")
        expect(pix.shape == (5, h, w), f"/frames/pixels shape {pix.shape}")
        expect(pix.fletcher32, "/frames/pixels has no Fletcher32")
        if compression == "gzip":
            expect(pix.compression == "gzip" and pix.shuffle, "/frames/pixels is not shuffle+gzip")
        else:
            # h5py names only the filters it knows; others appear by id. cd_values: filter
            # revision 2, blosc version, 2-byte elements, chunk bytes, clevel 5, byte shuffle, lz4.
            blosc = pix._filters.get("32001")
            expect(blosc is not None, f"/frames/pixels has no blosc filter (32001): {pix._filters}")
            expect(tuple(blosc[2:]) == (2, h * w * 2, 5, 1, 1), f"/frames/pixels blosc cd_values {blosc}")
        expect(pix.chunks == (1, h, w), f"/frames/pixels chunks {pix.chunks}")
        expect(int(pix[0, 0, 0]) == 100 and int(pix[4, 3, 4]) == 3019, "pixel values differ")

        idx = f["/frames/index"][...]
        expect(list(idx["pair_index"]) == [-1, -1, 0, 1, 2], f"/frames/index pair_index {idx['pair_index']}")
        expect(list(idx["dark"]) == [1, 1, 0, 0, 0], "/frames/index dark")

        steps = f["/steps"][...]
        for field in ("step", "pair_index", "turntable_deg", "first_frame", "frame_count",
                      "rig_time_start_s", "rig_time_end_s", "samples"):
            expect(field in steps.dtype.names, f"/steps has no field {field}")
        expect(list(steps["step"]) == [0, 1, 2, 3], f"/steps step {steps['step']}")
        expect(list(steps["first_frame"]) == [0, 2, 3, 4], "/steps first_frame")
        expect(list(steps["frame_count"]) == [2, 1, 1, 1], "/steps frame_count")
        expect(int(steps["first_frame"][-1] + steps["frame_count"][-1]) == pix.shape[0],
               "last step does not end at the last frame")

        pairs = f["/pairs"]
        expect(pairs.shape == (3, 2), f"/pairs shape {pairs.shape}")
        expect(pairs.attrs["units"] == b"nm", f"/pairs units {pairs.attrs.get('units')!r}")
        expect(np.allclose(pairs[...], [[450, 500], [550, 600], [650, 700]]), "/pairs values")
        for name in ("/axes/theta_h_deg", "/axes/theta_d_deg", "/axes/phi_d_deg", "/angles_deg"):
            expect(f[name].attrs["units"] == b"deg", f"{name} units")
        expect(np.allclose(f["/axes/phi_d_deg"][...], [22.5, 67.5, 112.5, 157.5]), "/axes/phi_d_deg values")
        expect(np.allclose(f["/axes/theta_d_deg"][...], [11.25, 33.75, 56.25, 78.75]), "/axes/theta_d_deg values")
        expect(np.allclose(f["/axes/theta_h_deg"][...], ((np.arange(4) + 0.5) / 4) ** 2 * 90),
               "/axes/theta_h_deg values")
        expect(f["/table/mean"].shape == (3, 64), f"/table/mean shape {f['/table/mean'].shape}")
        expect(f["/decisions"][0] == b"sample decision", "/decisions[0]")
        expect(f["/states"][-1]["reason"] == b"done", "/states reason")
        for name, obj in f.items():
            if isinstance(obj, h5py.Dataset):
                expect("description" in obj.attrs, f"{name} has no description")

        print(f"{path}: {pix.shape[0]} frames of {h}x{w} uint16, {len(steps)} steps, "
              f"{pairs.shape[0]} pairs, table {f['/table/mean'].shape}, state {f['/states'][-1]['state']}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3) or (len(sys.argv) == 3 and sys.argv[2] not in ("gzip", "blosc")):
        fail("usage: check_h5py.py FILE [gzip|blosc]")
    sys.exit(main(sys.argv[1], sys.argv[2] if len(sys.argv) == 3 else "gzip"))
