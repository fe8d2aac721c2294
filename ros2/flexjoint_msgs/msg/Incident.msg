# What happened to the flexjoint loop at one seq, beyond its values.

# stamp: when it happened (wall clock): a miss when the plant knew it
# (its deadline, or its own late wake-up), the rest at the sample.
std_msgs/Header header
uint64 seq
# One of episode_start, episode_end, miss, safe_enter, safe_exit, lost
# (the recorder lost part of this seq).
string kind
# A miss's cause (as in Cycle.cause); empty for the other kinds.
string cause
