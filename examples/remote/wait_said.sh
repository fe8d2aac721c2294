# Sourced by examples/remote/demo.sh and docs/scripts/remote_link.sh.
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
