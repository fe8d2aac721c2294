"""A Foxglove WebSocket client (by the `websockets` package): subscribes
to every channel the server advertises and records what it receives. It
offers the protocol by both its names: `foxglove.websocket.v1`, and
`foxglove.sdk.v1`, the name the Foxglove SDK 0.30 gives the same
protocol (it accepts no other); the messages are the same.

  foxglove_client.py URL --seconds S --out FILE.json   read for S seconds
  foxglove_client.py URL --seconds S --stuck           subscribe, never read

FILE.json holds, by topic, the messages in the order they came, each with
its log time. A stuck client lets its socket fill: the server must drop
its messages, not stop the others."""

import json
import struct
import sys
import time

from websockets.sync.client import connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01


def main():
    args = sys.argv[1:]
    url = args[0]
    seconds = float(args[args.index("--seconds") + 1])
    stuck = "--stuck" in args
    out = args[args.index("--out") + 1] if "--out" in args else None
    # A stuck client buffers one frame and then leaves the socket unread.
    with connect(url, subprotocols=SUBPROTOCOLS, max_size=None, max_queue=1 if stuck else 4096) as ws:
        assert ws.subprotocol in SUBPROTOCOLS, ws.subprotocol
        channels, subscribed = {}, False
        got, by_sub = {}, {}
        deadline = None
        while True:
            if subscribed and stuck:
                print(json.dumps({"stuck": True, "channels": sorted(channels.values())}), flush=True)
                time.sleep(seconds)
                return
            if deadline is not None and time.monotonic() > deadline:
                break
            try:
                frame = ws.recv(timeout=1.0)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "advertise":
                    for c in msg["channels"]:
                        channels[c["id"]] = c["topic"]
                        assert c["encoding"] == "json" and c["schemaEncoding"] == "jsonschema", c
                    subs = [{"id": i + 1, "channelId": cid} for i, cid in enumerate(sorted(channels))]
                    by_sub = {s["id"]: channels[s["channelId"]] for s in subs}
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    subscribed = True
                    deadline = time.monotonic() + seconds
                continue
            if frame[0] != MESSAGE_DATA:
                continue
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            got.setdefault(by_sub[sub], []).append([log_time, json.loads(frame[13:])])
    json.dump(got, open(out, "w"))
    print(json.dumps({"subprotocol": ws.subprotocol, "messages": {t: len(v) for t, v in got.items()}}))


main()
