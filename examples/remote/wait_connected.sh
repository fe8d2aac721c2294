# Sourced by examples/remote/demo.sh and docs/scripts/remote_link.sh.
# Waits up to $2 s for B's zenoh session to connect to A's listen port $1
# (an established TCP connection to it in /proc/net/tcp): the tunnels take
# from half a second to several on a loaded machine, and samples sent
# before are lost.
wait_connected() {
  python3 - "$1" "$2" <<'PY'
import sys, time
port, limit = int(sys.argv[1]), float(sys.argv[2])
end = time.monotonic() + limit
while time.monotonic() < end:
    for f in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = [l.split() for l in open(f).read().splitlines()[1:]]
        except OSError:
            continue
        if any(r[3] == "01" and int(r[2].rsplit(":", 1)[1], 16) == port for r in rows):
            sys.exit(0)
    time.sleep(0.05)
sys.exit(1)
PY
}
