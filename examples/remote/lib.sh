# Sourced by examples/remote/demo.sh and docs/scripts/remote_link.sh: what
# both do to run the two tunnels of examples/remote on one machine. Needs
# $ex (this folder). `name` prefixes the messages.

# Room for one link's relay on each data service, in every process of the
# loop (unset, a service admits the loop's own publisher only and the
# tunnel could bridge nothing a loop process made: docs/remote.md).
export FLEXJOINT_LINK_SLOTS=${FLEXJOINT_LINK_SLOTS:-1}

# Exits 2 unless `iox2 link tunnel zenoh` 0.10.0 is installed.
need_tunnel() {
  local name=$1 v
  v=$(iox2 link tunnel zenoh --version 2>/dev/null)
  [ "$v" = "iox2 link tunnel zenoh 0.10.0" ] || {
    echo "$name: needs the tunnel 0.10.0 (cargo install iceoryx2-integrations-zenoh-link-tunnel-cli --version 0.10.0); found: ${v:-none}" >&2
    exit 2
  }
}

# Every process started into `pids` is killed when the script exits,
# however it exits.
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
  wait 2>/dev/null
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# zenoh_configs DIR: the example zenoh configs on two free loopback ports
# (another demo or test may hold 17447/17448) into DIR; A's port in $pa.
zenoh_configs() {
  local dir=$1 pb
  read -r pa pb < <(python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*[x.getsockname()[1] for x in s])')
  sed "s/17447/$pa/" "$ex/zenoh-a.json5" >"$dir/zenoh-a.json5"
  sed "s/17447/$pa/; s/17448/$pb/" "$ex/zenoh-b.json5" >"$dir/zenoh-b.json5"
}

# tunnels DIR PREFIX "SERVICES" FLAGS...: both tunnels in the background,
# from domain-a/ and domain-b/, with DIR's zenoh configs, bridging
# PREFIX/<each of SERVICES> and `bench link-ready`'s probe (the loop's
# ownership and event services stay home); logs DIR/tunnel-{a,b}.log.
# Their pids are the last two of `pids`.
tunnels() {
  local dir=$1 prefix=$2 services=$3 d s
  shift 3
  local allow=()
  for s in $services link-probe; do allow+=(--allow "$prefix/$s"); done
  for d in a b; do
    (cd "$ex/domain-$d" && exec iox2 link tunnel zenoh -z "$dir/zenoh-$d.json5" "${allow[@]}" "$@" >"$dir/tunnel-$d.log" 2>&1) &
    pids+=($!)
  done
}

# wait_said FILE NEEDLE SECONDS: waits until FILE (a process's stderr)
# holds NEEDLE, such as a logger's "subscribed" line; 1 after SECONDS.
wait_said() {
  local file=$1 needle=$2 tries=$(($3 * 20))
  while ! grep -qF -- "$needle" "$file" 2>/dev/null; do
    tries=$((tries - 1))
    [ "$tries" -gt 0 ] || return 1
    sleep 0.05
  done
}
