#!/usr/bin/env python3
"""A minimal Foxglove WebSocket client (protocol foxglove.sdk.v1, channel advertisements with inline schemas) for `biped-view`.

Connects, reads the server info and the advertised channels, subscribes to every channel,
collects the messages for `--seconds` or until the server closes the connection, and writes
what it saw as JSON:

    {"server": {...serverInfo...}, "channels": [{id, topic, encoding, schemaName, ...}],
     "messages": {topic: {"count": n, "first": [base64, ...], "last": base64,
                          "log_times": [ns, ...]}}}

Usage: foxglove_client.py ws://127.0.0.1:PORT --seconds 3 --out seen.json
"""

import argparse
import base64
import json
import struct
import sys
import time

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
OP_MESSAGE_DATA = 0x01
KEEP_FIRST = 5


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("url")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()

    server, channels, by_sub, seen = None, {}, {}, {}
    with connect(a.url, subprotocols=[SUBPROTOCOL], open_timeout=10, max_size=None) as ws:
        end = time.monotonic() + a.seconds
        next_sub = 1
        while True:
            left = end - time.monotonic()
            if left <= 0:
                break
            try:
                frame = ws.recv(timeout=left)
            except (TimeoutError, ConnectionClosed):
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                op = msg.get("op")
                if op == "serverInfo":
                    server = msg
                elif op == "advertise":
                    subs = []
                    for ch in msg["channels"]:
                        channels[ch["id"]] = ch
                        by_sub[next_sub] = ch["topic"]
                        subs.append({"id": next_sub, "channelId": ch["id"]})
                        next_sub += 1
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif op == "unadvertise":
                    for cid in msg["channelIds"]:
                        channels.pop(cid, None)
                continue
            if not frame or frame[0] != OP_MESSAGE_DATA:
                continue
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            payload = frame[13:]
            topic = by_sub.get(sub, f"?{sub}")
            s = seen.setdefault(topic, {"count": 0, "first": [], "last": None, "log_times": []})
            s["count"] += 1
            enc = base64.b64encode(payload).decode()
            if len(s["first"]) < KEEP_FIRST:
                s["first"].append(enc)
            s["last"] = enc
            s["log_times"].append(log_time)

    out = {"server": server, "channels": list(channels.values()), "messages": seen}
    with open(a.out, "w") as f:
        json.dump(out, f)
    for topic, s in sorted(seen.items()):
        print(f"{topic}: {s['count']} messages", file=sys.stderr)
    return 0 if server is not None else 1


if __name__ == "__main__":
    sys.exit(main())
