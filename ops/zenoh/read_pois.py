#!/usr/bin/env python3
"""Read a building's POIs from the Wayfinder servers with the official
Python Zenoh client (PyPI package `eclipse-zenoh`, 1.10), using only the
documented key space (api/src/keys.rs) and payloads (JSON).

    pip install "eclipse-zenoh==1.10.*"
    python3 ops/zenoh/read_pois.py tcp/127.0.0.1:7447 "Hall of Engineering"

Prints one line per POI: name, kind, level, x and y in metres. Exits 1 if
no building matches, or if a server answers with an error.
"""
import json
import sys

import zenoh


def get_json(session, selector):
    """The JSON of the first reply to a query; errors are fatal."""
    for reply in session.get(selector, timeout=5.0):
        if reply.ok is not None:
            return json.loads(reply.ok.payload.to_bytes())
        sys.exit(f"{selector}: the server says {reply.err.payload.to_string()}")
    sys.exit(f"{selector}: no server answered")


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: read_pois.py ENDPOINT BUILDING_NAME")
    endpoint, name = sys.argv[1], sys.argv[2]
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        # Building search: the same JSON array as GET /v1/buildings?q=.
        buildings = get_json(session, f"wayfinder/buildings?q={name}")
        if not buildings:
            sys.exit(f'no building is named like "{name}"')
        building = buildings[0]
        # The POI list: the same JSON array as GET /v1/buildings/{id}/pois.
        pois = get_json(session, f"wayfinder/buildings/{building['id']}/pois")
        print(f"{building['name']} (id {building['id']}): {len(pois)} POIs")
        for p in pois:
            print(f"{p['name']}\t{p['kind']}\tlevel {p['level']}\t{p['at'][0]:.2f}\t{p['at'][1]:.2f}")


if __name__ == "__main__":
    main()
