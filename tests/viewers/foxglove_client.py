"""A Foxglove WebSocket client (by the `websockets` package): subscribes
to every channel the server advertises and records what it receives. It
offers the protocol by both its names, `foxglove.sdk.v1` (the Foxglove
SDK 0.30's) first and `foxglove.websocket.v1` (the spec's); a server
answers with one of them, and the messages are the same.

  foxglove_client.py URL --seconds S --out FILE.json   read for S seconds
  foxglove_client.py URL --seconds S --stuck           subscribe, never read

FILE.json holds, by topic, the messages in the order they came, each with
its log time. A stuck client, its receive buffer as small as Linux
allows, lets its socket fill: the server must drop its messages, count
them, and not stop the others. It prints its own address, which the
server's count of it names."""

import json
import socket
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
    sock = None
    if stuck:
        host, port = url.removeprefix("ws://").rsplit(":", 1)
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.connect((host, int(port)))
    # A stuck client buffers one frame and then leaves the socket unread.
    with connect(url, sock=sock, subprotocols=SUBPROTOCOLS, max_size=None, max_queue=1 if stuck else 4096) as ws:
        assert ws.subprotocol in SUBPROTOCOLS, ws.subprotocol
        channels, subscribed = {}, False
        got, by_sub = {}, {}
        deadline = None
        while True:
            if subscribed and stuck:
                addr = "%s:%d" % ws.socket.getsockname()[:2]
                print(json.dumps({"stuck": True, "addr": addr, "channels": sorted(channels.values())}), flush=True)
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
