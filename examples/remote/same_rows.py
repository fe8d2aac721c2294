#!/usr/bin/env python3
"""Does B's logger CSV hold what the design guarantees of A's?

    same_rows.py A.csv B.csv    # each logger-proc CSV with its report beside it (A.csv.json)

What the design guarantees on any machine, however loaded (docs/remote.md):
B never logs a value A did not (a cell B has equals A's, but for the fill
of a row B has without its telemetry), every row B lacks is a plant-state
its logger counted lost, and every row B has without its telemetry is one
its logger counted so. Prints what it found; exit 0 when all hold, 1 when
one does not. examples/remote/demo.sh calls it when the CSVs are not
byte for byte the same.
"""
import csv
import json
import sys

# A row without telemetry has its estimates NaN and its times 0
# (logger-proc's csv_out.rs): on B, where A has the telemetry, those cells
# are the logger's fill, not values; the plant-state cells must still be A's.
TEL = {"yr", "z_hat1", "z_hat2", "z_hat3", "z_hat4", "theta1", "theta2", "theta3",
       "theta4", "eta", "s", "t_recv_ns", "t_send_ns", "compute_ns"}


def rows(f):
    with open(f) as fh:
        return {int(r["seq"]): r for r in csv.DictReader(fh)}


def without_tel(r):
    return r["t_send_ns"] == "0"


def fill(c, v):
    return v == ("0" if c.endswith("_ns") else "NaN")


def main(a_csv, b_csv):
    a, b = rows(a_csv), rows(b_csv)
    with open(b_csv + ".json") as f:
        rep = json.load(f)
    with open(a_csv + ".json") as f:
        rep_a = json.load(f)
    ps = rep["plant_state"]

    def filled(k):
        """Row k is A's but for the fill of the telemetry B lost."""
        return (without_tel(b[k]) and not without_tel(a[k])
                and all(fill(c, v) if c in TEL else v == a[k][c] for c, v in b[k].items()))

    changed = [k for k in b if k in a and b[k] != a[k]]
    differ = [k for k in changed if not filled(k)]
    only_b = sorted(b.keys() - a.keys())
    lacks = sorted(a.keys() - b.keys())
    # Rows without telemetry that B has beyond A's on the same seqs
    # (unanswered cycles have none on either). A row B lacks entirely is in
    # A's count and not in B's: out of the baseline.
    no_tel_lacked = sum(1 for k in lacks if without_tel(a[k]))
    lost_tel = rep["rows_without_telemetry"] - (rep_a["rows_without_telemetry"] - no_tel_lacked)
    first, last = ps["first_seq"], ps["last_seq"]
    outside = [k for k in lacks if first is None or k < first or k > last]
    partial = len(changed) - len(differ)
    print(f"demo: the CSVs differ: {len(a)} rows on A, {len(b)} on B; B lacks {len(lacks)} "
          f"(its logger counted {ps['missed']} plant-states lost, {len(outside)} outside its first..last seq), "
          f"{partial} rows on B without the telemetry A has (its logger counted {lost_tel} more rows without telemetry than A's), "
          f"{len(differ)} rows with a value other than A's (first {differ[:5]}), {len(only_b)} only on B")
    held = (not differ and not only_b and not outside and len(lacks) == ps["missed"]
            and partial == lost_tel)
    print("demo: " + ("every value B logged is A's, and every row it lacks or has in part is one its logger counted lost"
                      if held else "the guarantee does not hold"))
    return 0 if held else 1


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print("usage:" + __doc__.split("\n\n")[1], file=sys.stderr)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))
