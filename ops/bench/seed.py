#!/usr/bin/env python3
"""Seeds a running wayfinder-server for the load benchmark (ops/bench/run.sh).

* ~1000 buildings spread over a city: copies of api/buildings/office.json
  with a new `name` and `origin` (a jittered grid over about 10 km x 10 km),
  so that a GPS lookup with a few hundred metres of radius finds a handful
  of buildings among many and the (lat, lon) index does real work;
* one building ("Bench Map Hall") whose level 0 is 100 m x 100 m, and its
  whole shared map uploaded as map updates: all 2000 x 2000 cells known
  (64 tiles of 256 x 256 cells, the last row and column of tiles partly
  outside the level), in the update format of api/src/map_tiles.rs
  (`MapUpdate::encode`), little-endian:

      magic "WFMU" | version u8 = 2 | reserved u8 = 0 | cell_mm u16 = 50 | sequence u64 | tiles u32
      per tile:  tx u32 | ty u32 | cells u32 | cells x (index u16, delta i16)

  (sequence 0: an upload not counted for deduplication, as the admin
  token has no device id anyway)

  then downloads `map/tiles?since=0`, decodes the tile set and checks that
  every cell of the level came back non-zero.

Writes a state file (key=value lines) for run.sh and the Lua scripts:
bounds of the seeded area, the map building's id, and the file with every
building id.

Standard library only.
"""

import argparse
import copy
import http.client
import json
import math
import random
import struct
import sys
import time

CELL_M = 0.05
TILE_CELLS = 256
TILE_AREA = TILE_CELLS * TILE_CELLS
# The server's request body limit (server/src/http/mod.rs MAX_BODY_BYTES).
MAX_BODY_BYTES = 4 << 20
M_PER_DEG_LAT = 6_371_008.8 * math.pi / 180.0
# Values a fully mapped cell gets: the FusionRule clamp bounds (api/src/log_odds.rs).
OCCUPIED = 350
FREE = -200


def die(msg):
    print(f"seed: error: {msg}", file=sys.stderr)
    sys.exit(1)


class Client:
    """One keep-alive HTTP/1.1 connection."""

    def __init__(self, host, port, token):
        self.conn = http.client.HTTPConnection(host, port, timeout=120)
        self.token = token

    def request(self, method, path, body=None, content_type=None, auth=False):
        headers = {}
        if content_type:
            headers["Content-Type"] = content_type
        if auth:
            headers["Authorization"] = f"Bearer {self.token}"
        self.conn.request(method, path, body=body, headers=headers)
        r = self.conn.getresponse()
        data = r.read()
        return r.status, r.headers, data


def city_origins(n, lat0, lon0, span_m, rng):
    """n origins on a jittered square grid of side span_m centred on (lat0, lon0)."""
    side = math.ceil(math.sqrt(n))
    step = span_m / side
    dlat = 1.0 / M_PER_DEG_LAT
    dlon = 1.0 / (M_PER_DEG_LAT * math.cos(math.radians(lat0)))
    out = []
    for k in range(n):
        gx, gy = k % side, k // side
        x = (gx + 0.5) * step - span_m / 2 + rng.uniform(-0.3, 0.3) * step
        y = (gy + 0.5) * step - span_m / 2 + rng.uniform(-0.3, 0.3) * step
        out.append((round(lat0 + y * dlat, 7), round(lon0 + x * dlon, 7)))
    return out


def cell_value(i, j):
    """A plausible level: walls every 5 m (20 cells), 20 cm thick; free elsewhere."""
    return OCCUPIED if (i % 100 < 4 or j % 100 < 4) else FREE


def tile_delta(tx, ty, width, height):
    """(cells, bytes) of one tile's delta: every in-level cell, index order."""
    i0, j0 = tx * TILE_CELLS, ty * TILE_CELLS
    flat = []
    for v in range(TILE_CELLS):
        j = j0 + v
        if j >= height:
            break
        for u in range(TILE_CELLS):
            i = i0 + u
            if i >= width:
                break
            flat.append(v * TILE_CELLS + u)  # index u16
            flat.append(cell_value(i, j))  # delta i16
    n = len(flat) // 2
    head = struct.pack("<III", tx, ty, n)
    return n, head + struct.pack("<" + "Hh" * n, *flat)


def map_updates(width, height):
    """The whole level's map as a few updates, each under the body limit."""
    tiles_x = math.ceil(width / TILE_CELLS)
    tiles_y = math.ceil(height / TILE_CELLS)
    header_len = 20
    updates, current, size, cells = [], [], header_len, 0
    total_cells = 0
    for ty in range(tiles_y):
        for tx in range(tiles_x):
            n, t = tile_delta(tx, ty, width, height)
            total_cells += n
            if current and size + len(t) > MAX_BODY_BYTES - 1024:
                updates.append(current)
                current, size = [], header_len
            current.append(t)
            size += len(t)
    if current:
        updates.append(current)
    out = []
    for tiles in updates:
        # magic | version u8 | reserved u8 | cell_mm u16 | sequence u64 | tiles u32
        head = b"WFMU" + struct.pack("<BBHQI", 2, 0, 50, 0, len(tiles))
        out.append(head + b"".join(tiles))
    return out, total_cells, tiles_x * tiles_y


def decode_tile_set(data):
    """Decodes a tile set (api/src/map_tiles.rs `TileSet::encode`): {(tx,ty): bytes of 65536 i16}."""
    if data[:4] != b"WFMT":
        die(f"tile set magic is {data[:4]!r}")
    version, _reserved, cell_mm, level_version, count = struct.unpack_from("<BBHqI", data, 4)
    if version != 2 or cell_mm != 50:
        die(f"tile set version {version}, cell {cell_mm} mm")
    at = 4 + 16
    tiles = {}
    for _ in range(count):
        tx, ty, _tv, enc, n = struct.unpack_from("<IIqBI", data, at)
        at += 21
        if enc == 0:
            if n != TILE_AREA:
                die(f"dense tile ({tx},{ty}) has {n} cells")
            cells = struct.unpack_from(f"<{TILE_AREA}h", data, at)
            at += 2 * TILE_AREA
        elif enc == 1:
            pairs = struct.unpack_from("<" + "Hh" * n, data, at)
            at += 4 * n
            dense = [0] * TILE_AREA
            for k in range(0, 2 * n, 2):
                dense[pairs[k]] = pairs[k + 1]
            cells = dense
        else:
            die(f"tile ({tx},{ty}) has encoding {enc}")
        tiles[(tx, ty)] = cells
    if at != len(data):
        die(f"{len(data) - at} bytes after the last tile")
    return level_version, tiles


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--token", default="secret")
    ap.add_argument("--office", required=True, help="api/buildings/office.json")
    ap.add_argument("--buildings", type=int, default=1000)
    ap.add_argument("--lat", type=float, default=34.05, help="city centre")
    ap.add_argument("--lon", type=float, default=-118.25, help="city centre")
    ap.add_argument("--span-m", type=float, default=10_000.0, help="side of the seeded square")
    ap.add_argument("--map-size-m", type=float, default=100.0)
    ap.add_argument("--state", required=True, help="state file to write")
    ap.add_argument("--ids", required=True, help="file to write building ids to, one a line")
    args = ap.parse_args()

    rng = random.Random(20240505)  # the same city every run
    office = json.load(open(args.office))
    c = Client(args.host, args.port, args.token)

    t0 = time.time()
    ids = []
    origins = city_origins(args.buildings, args.lat, args.lon, args.span_m, rng)
    for k, (lat, lon) in enumerate(origins):
        b = copy.deepcopy(office)
        b["name"] = f"Bench Building {k + 1:04d}"
        b["origin"] = {"lat": lat, "lon": lon}
        status, _, body = c.request(
            "POST", "/v1/buildings/import", json.dumps(b).encode(), "application/json", auth=True
        )
        if status != 201:
            die(f"import {b['name']}: HTTP {status}: {body[:300]!r}")
        ids.append(json.loads(body)["id"])
    t_import = time.time() - t0

    # The map building: the office's floor plan on a 100 m x 100 m level.
    size = args.map_size_m
    m = copy.deepcopy(office)
    m["name"] = "Bench Map Hall"
    m["origin"] = {"lat": args.lat, "lon": args.lon}
    m["levels"] = [m["levels"][0]]
    m["levels"][0]["size"] = [size, size]
    m["pois"] = [p for p in m["pois"] if p["level"] == 0]
    status, _, body = c.request(
        "POST", "/v1/buildings/import", json.dumps(m).encode(), "application/json", auth=True
    )
    if status != 201:
        die(f"import {m['name']}: HTTP {status}: {body[:300]!r}")
    map_id = json.loads(body)["id"]
    ids.append(map_id)

    width = height = math.ceil(size / CELL_M - 1e-9)
    t1 = time.time()
    updates, total_cells, tile_count = map_updates(width, height)
    if total_cells != width * height:
        die(f"generated {total_cells} cells, not {width * height}")
    t_gen = time.time() - t1
    t1 = time.time()
    upload_bytes = 0
    for k, u in enumerate(updates):
        status, _, body = c.request(
            "POST",
            f"/v1/buildings/{map_id}/levels/0/map/updates",
            u,
            "application/vnd.wayfinder.map-update",
            auth=True,
        )
        if status != 200:
            die(f"map update {k}: HTTP {status}: {body[:300]!r}")
        upload_bytes += len(u)
    t_upload = time.time() - t1

    # Check the whole map came back: every level cell known, none outside.
    status, headers, data = c.request("GET", f"/v1/buildings/{map_id}/levels/0/map/tiles?since=0")
    if status != 200:
        die(f"tiles: HTTP {status}: {data[:300]!r}")
    level_version, tiles = decode_tile_set(data)
    if len(tiles) != tile_count:
        die(f"downloaded {len(tiles)} tiles, expected {tile_count}")
    bad = 0
    for (tx, ty), cells in tiles.items():
        for v in range(TILE_CELLS):
            for u in range(TILE_CELLS):
                i, j = tx * TILE_CELLS + u, ty * TILE_CELLS + v
                want = cell_value(i, j) if (i < width and j < height) else 0
                if cells[v * TILE_CELLS + u] != want:
                    bad += 1
    if bad:
        die(f"{bad} cells of the downloaded map differ from what was uploaded")

    # Sanity: a GPS lookup at the centre finds buildings; POI search finds POIs.
    status, _, body = c.request("GET", f"/v1/buildings?lat={args.lat}&lon={args.lon}&radius_m=500")
    near = json.loads(body) if status == 200 else None
    if not near:
        die(f"GPS lookup at the centre: HTTP {status}: {body[:300]!r}")
    status, _, body = c.request("GET", f"/v1/buildings/{ids[0]}/pois?q=room")
    if status != 200 or not json.loads(body):
        die(f"POI search: HTTP {status}: {body[:300]!r}")

    lat_half = args.span_m / 2 / M_PER_DEG_LAT
    lon_half = args.span_m / 2 / (M_PER_DEG_LAT * math.cos(math.radians(args.lat)))
    with open(args.ids, "w") as f:
        f.write("\n".join(str(i) for i in ids) + "\n")
    state = {
        "SEEDED_BUILDINGS": len(ids),
        "MAP_BUILDING_ID": map_id,
        "MAP_CELLS": f"{width}x{height}",
        "MAP_TILES": len(tiles),
        "MAP_UPDATES": len(updates),
        "MAP_UPLOAD_BYTES": upload_bytes,
        "MAP_DOWNLOAD_BYTES": len(data),
        "MAP_LEVEL_VERSION": level_version,
        "LAT_MIN": f"{args.lat - lat_half:.7f}",
        "LAT_MAX": f"{args.lat + lat_half:.7f}",
        "LON_MIN": f"{args.lon - lon_half:.7f}",
        "LON_MAX": f"{args.lon + lon_half:.7f}",
        "CENTRE_NEAR_500M": len(near),
        "SEED_IMPORT_S": f"{t_import:.1f}",
        "SEED_MAP_GEN_S": f"{t_gen:.1f}",
        "SEED_MAP_UPLOAD_S": f"{t_upload:.1f}",
    }
    with open(args.state, "w") as f:
        for k, v in state.items():
            f.write(f"{k}={v}\n")
    print(
        f"seed: {len(ids)} buildings ({t_import:.1f} s), map {width}x{height} cells in "
        f"{len(tiles)} tiles, {len(updates)} updates of {upload_bytes / 1e6:.1f} MB "
        f"({t_upload:.1f} s), full download {len(data) / 1e6:.2f} MB verified; "
        f"{len(near)} buildings within 500 m of the centre"
    )


if __name__ == "__main__":
    main()
