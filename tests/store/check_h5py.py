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
        expect(int(f.attrs["format_version"]) == 2, "format_version != 2")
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
        mean = f["/table/mean"]
        expect(mean.shape == (3, 4, 4, 4), f"/table/mean shape {mean.shape}")
        # Dimension scales: h5py's dims name each axis and hand back its coordinates.
        expect([d.label for d in mean.dims] == ["pair", "theta_h", "theta_d", "phi_d"], "table dimension labels")
        expect(list(mean.dims[0].keys()) == ["excitation_nm", "emission_nm"], "pair axis scales")
        expect(np.allclose(mean.dims[0]["emission_nm"][...], [500, 600, 700]), "emission_nm scale values")
        expect(np.allclose(mean.dims[3][0][...], f["/axes/phi_d_deg"][...]), "phi_d scale values")
        expect(f["/table"].attrs["NX_class"] == b"NXdata" and f["/table"].attrs["signal"] == b"mean", "/table NXdata")
        expect(f.attrs["NX_class"] == b"NXroot" and f.attrs["default"] == b"table", "root NeXus attributes")
        expect(h5py.check_enum_dtype(f["/table/state"].dtype) ==
               {"empty": 0, "measured": 1, "filled": 2, "reconstructed": 3}, "/table/state enum")
        expect(h5py.check_enum_dtype(f["/states"].dtype["state"])["DONE"] == 4, "/states state enum")
        expect(f["/frames/pixels"].attrs["units"] == b"DN", "/frames/pixels units")
        attrs = f["/frames/attributes"]
        expect(sorted(attrs.keys()) == ["camera_temperature_degC", "detection_nm", "exposure_time_us",
                                        "illumination_nm", "led_slot"], f"/frames/attributes {list(attrs.keys())}")
        expect(attrs["camera_temperature_degC"].shape == (5,), "one temperature per frame")
        expect(np.allclose(attrs["camera_temperature_degC"][...], [30, 30.5, 31, 31.5, 32]), "temperatures")
        expect(list(attrs["led_slot"][...]) == [6, 6, 1, 1, 1], "LED slots")
        expect(attrs["exposure_time_us"].attrs["units"] == b"us", "exposure_time_us units")
        expect(attrs["exposure_time_us"].attrs["NDAttrName"] == b"ExposureTime", "NDAttrName")
        expect(f["/decisions"][0] == b"sample decision", "/decisions[0]")
        expect(f["/states"][-1]["reason"] == b"done", "/states reason")
        def check(name, obj):
            if isinstance(obj, h5py.Dataset):
                expect("description" in obj.attrs, f"{name} has no description")
                if obj.dtype.kind in "iuf" and h5py.check_enum_dtype(obj.dtype) is None:
                    expect("units" in obj.attrs, f"{name} has no units")
        f.visititems(check)

        print(f"{path}: {pix.shape[0]} frames of {h}x{w} uint16, {len(steps)} steps, "
              f"{pairs.shape[0]} pairs, table {f['/table/mean'].shape}, state {f['/states'][-1]['state']}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3) or (len(sys.argv) == 3 and sys.argv[2] not in ("gzip", "blosc")):
        fail("usage: check_h5py.py FILE [gzip|blosc]")
    sys.exit(main(sys.argv[1], sys.argv[2] if len(sys.argv) == 3 else "gzip"))
