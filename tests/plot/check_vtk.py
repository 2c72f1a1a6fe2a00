#!/usr/bin/env python3
"""Parses milltwin's ParaView files back: a .pvd time collection and the VTK XML PolyData
(.vtp, appended raw binary) files it lists, as ParaView would read them.

Checks: the .pvd is well-formed, its times do not decrease, every time has the balls
(part 0) and the walls (part 1) and their files exist; each .vtp's XML header is well-formed,
each appended array's byte count matches its declared size and the blocks fill the
appended section exactly; the balls file has --balls points, ball_id 0..n-1, radii > 0,
finite positions and one vertex per ball; the walls file has polygons whose offsets and
connectivity are consistent, body_id covering 0..--bodies-1, finite points; with
--moving-body B the walls of body B are not where they were at the first time.
Standard library only. Exit 0 when every check passes; 1 with one line per failure.
"""
import argparse
import math
import os
import struct
import sys
import xml.etree.ElementTree as ET

SIZES = {"Int32": ("i", 4), "Int64": ("q", 8), "UInt64": ("Q", 8), "Float64": ("d", 8), "Float32": ("f", 4)}


class VtpError(Exception):
    pass


def read_vtp(path):
    data = open(path, "rb").read()
    mark = b'<AppendedData encoding="raw">'
    at = data.find(mark)
    if at < 0:
        raise VtpError(f"{path}: no raw AppendedData section")
    header = data[:at].decode("utf-8") + "</VTKFile>"
    try:
        root = ET.fromstring(header)
    except ET.ParseError as e:
        raise VtpError(f"{path}: XML header not well-formed: {e}")
    if root.get("type") != "PolyData" or root.get("header_type") != "UInt64":
        raise VtpError(f"{path}: type {root.get('type')}, header_type {root.get('header_type')}")
    endian = "<" if root.get("byte_order") == "LittleEndian" else ">"
    start = data.index(b"_", at + len(mark)) + 1
    tail = b"\n</AppendedData>\n</VTKFile>\n"
    if not data.endswith(tail):
        raise VtpError(f"{path}: does not end with </AppendedData></VTKFile>")
    blob = data[start:len(data) - len(tail)]
    piece = root.find("PolyData/Piece")
    if piece is None:
        raise VtpError(f"{path}: no PolyData/Piece")
    arrays, used = {}, 0
    for da in root.iter("DataArray"):
        if da.get("format") != "appended":
            continue
        off = int(da.get("offset"))
        if off + 8 > len(blob):
            raise VtpError(f"{path}: array {da.get('Name')} at offset {off}, past the appended section")
        (nbytes,) = struct.unpack(endian + "Q", blob[off:off + 8])
        if off + 8 + nbytes > len(blob):
            raise VtpError(f"{path}: array {da.get('Name')}: {nbytes} bytes declared, the section ends before")
        code, size = SIZES[da.get("type")]
        if nbytes % size:
            raise VtpError(f"{path}: array {da.get('Name')}: {nbytes} bytes is not a whole number of {da.get('type')}")
        values = struct.unpack(endian + code * (nbytes // size), blob[off + 8:off + 8 + nbytes])
        parent = next(p for p in root.iter() if da in list(p)).tag
        arrays[(parent, da.get("Name"))] = (values, int(da.get("NumberOfComponents", "1")))
        used += 8 + nbytes
    if used != len(blob):
        raise VtpError(f"{path}: arrays take {used} bytes, the appended section holds {len(blob)}")
    counts = {k: int(piece.get("NumberOf" + k)) for k in ("Points", "Verts", "Lines", "Strips", "Polys")}
    time = root.find("PolyData/FieldData/DataArray[@Name='TimeValue']")
    return counts, arrays, float(time.text) if time is not None else None


def check_cells(path, counts, arrays, kind, errs):
    conn, _ = arrays[(kind, "connectivity")]
    offs, _ = arrays[(kind, "offsets")]
    n = counts["Verts" if kind == "Verts" else "Polys"]
    if len(offs) != n:
        errs.append(f"{path}: {len(offs)} {kind} offsets for {n} cells")
    if any(b <= a for a, b in zip((0,) + offs, offs)):
        errs.append(f"{path}: {kind} offsets do not increase")
    if offs and offs[-1] != len(conn):
        errs.append(f"{path}: last {kind} offset {offs[-1]}, connectivity has {len(conn)}")
    if conn and (min(conn) < 0 or max(conn) >= counts["Points"]):
        errs.append(f"{path}: {kind} connectivity outside 0..{counts['Points'] - 1}")
    return conn, offs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pvd")
    ap.add_argument("--balls", type=int, required=True)
    ap.add_argument("--bodies", type=int, required=True)
    ap.add_argument("--moving-body", type=int)
    ap.add_argument("--min-times", type=int, default=2)
    a = ap.parse_args()
    errs = []
    try:
        root = ET.parse(a.pvd).getroot()
    except (ET.ParseError, OSError) as e:
        print(f"{a.pvd}: {e}")
        return 1
    if root.get("type") != "Collection":
        errs.append(f"{a.pvd}: type {root.get('type')}, not Collection")
    times = {}
    for ds in root.iter("DataSet"):
        times.setdefault(float(ds.get("timestep")), {})[ds.get("part")] = ds.get("file")
    order = [float(ds.get("timestep")) for ds in root.iter("DataSet")]
    if any(b < a_ for a_, b in zip(order, order[1:])):
        errs.append(f"{a.pvd}: timesteps decrease: {order}")
    if len(times) < a.min_times:
        errs.append(f"{a.pvd}: {len(times)} times, want at least {a.min_times}")
    base = os.path.dirname(a.pvd)
    first_walls = None
    checked = 0
    for t, parts in sorted(times.items()):
        if set(parts) != {"0", "1"}:
            errs.append(f"{a.pvd}: time {t}: parts {sorted(parts)}, want 0 (balls) and 1 (walls)")
            continue
        try:
            bc, ba, bt = read_vtp(os.path.join(base, parts["0"]))
            wc, wa, wt = read_vtp(os.path.join(base, parts["1"]))
        except (VtpError, OSError, KeyError, struct.error) as e:
            errs.append(str(e))
            continue
        checked += 1
        bp, wp = parts["0"], parts["1"]
        for p, ft in ((bp, bt), (wp, wt)):
            if ft is None or abs(ft - t) > 1e-9 * max(1.0, abs(t)):
                errs.append(f"{p}: TimeValue {ft}, the .pvd says {t}")
        if bc["Points"] != a.balls or bc["Verts"] != a.balls:
            errs.append(f"{bp}: {bc['Points']} points, {bc['Verts']} vertices, want {a.balls}")
        ids, _ = ba[("PointData", "ball_id")]
        if list(ids) != list(range(a.balls)):
            errs.append(f"{bp}: ball_id is not 0..{a.balls - 1}")
        radius, _ = ba[("PointData", "radius_m")]
        if len(radius) != a.balls or not all(r > 0 for r in radius):
            errs.append(f"{bp}: radius_m: {len(radius)} values, not all > 0")
        for name in ("speed_m_per_s", "dissipated_power_W"):
            if len(ba[("PointData", name)][0]) != a.balls:
                errs.append(f"{bp}: {name} has not one value per ball")
        v, vc = ba[("PointData", "velocity_m_per_s")]
        if vc != 3 or len(v) != 3 * a.balls:
            errs.append(f"{bp}: velocity_m_per_s: {len(v)} values in {vc} components")
        pts, pc = ba[("Points", "Points")]
        if pc != 3 or len(pts) != 3 * a.balls or not all(math.isfinite(x) for x in pts):
            errs.append(f"{bp}: ball positions: {len(pts)} values, {pc} components, or not finite")
        check_cells(bp, bc, ba, "Verts", errs)
        if wc["Polys"] == 0:
            errs.append(f"{wp}: no polygons")
            continue
        check_cells(wp, wc, wa, "Polys", errs)
        body, _ = wa[("CellData", "body_id")]
        if len(body) != wc["Polys"] or set(body) != set(range(a.bodies)):
            errs.append(f"{wp}: body_id covers {sorted(set(body))}, want 0..{a.bodies - 1}")
        wpts, _ = wa[("Points", "Points")]
        if len(wpts) != 3 * wc["Points"] or not all(math.isfinite(x) for x in wpts):
            errs.append(f"{wp}: wall points: {len(wpts)} values for {wc['Points']} points, or not finite")
        if a.moving_body is not None:
            conn, _ = wa[("Polys", "connectivity")]
            offs, _ = wa[("Polys", "offsets")]
            mine = sorted({conn[k] for c, b in enumerate(body) if b == a.moving_body
                           for k in range(offs[c - 1] if c else 0, offs[c])})
            where = [tuple(wpts[3 * i:3 * i + 3]) for i in mine]
            if first_walls is None:
                first_walls, first_t = where, t
            elif t == max(times) and where == first_walls:
                errs.append(f"{wp}: body {a.moving_body}'s walls at t = {t} s are where they were at t = {first_t} s")
    for e in errs:
        print(e)
    print(f"check_vtk: {a.pvd}: {len(times)} times, {checked} checked, {len(errs)} problems")
    return 1 if errs else 0


if __name__ == "__main__":
    sys.exit(main())
