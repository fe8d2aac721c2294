# One cycle of the flexjoint loop as the plant saw it, with the
# controller's stamps where the recording has them: what no standard
# message carries (the cycle's stamps, its latency legs and the cause of
# a miss). The values of the joints are on /flexjoint/joint_states.

# stamp: the sample's time (wall clock); frame_id: empty.
std_msgs/Header header
# The cycle's sequence number, from 0 in a plant episode.
uint64 seq

# The stages on the loop's CLOCK_MONOTONIC (ns); 0 where unknown.
# t_due: when the plant was due to wake; t_sample: when it published the
# sample; t_recv, t_send: when the controller received it and answered;
# t_torque: when the plant had the answer in time.
uint64 t_due_ns
uint64 t_sample_ns
uint64 t_recv_ns
uint64 t_send_ns
uint64 t_torque_ns

# The legs (microseconds); NaN where unknown.
# wake = t_sample - t_due, sensor = t_recv - t_sample,
# compute = t_send - t_recv, torque = t_torque - t_send,
# round_trip = t_torque - t_sample.
float64 wake_us
float64 sensor_us
float64 compute_us
float64 torque_us
float64 round_trip_us

# No valid torque by the deadline; cause names why, one of plant_woke_late,
# sensor_late, compute_long, torque_late, no_answer, bad_answer, unknown
# (empty without a miss).
bool miss
string cause
# Consecutive misses up to this cycle.
uint32 miss_run
# Periods the controller coasted over before its answer.
uint32 coasted
# The plant is in its safe state; it refused the torque (not finite);
# the torque was saturated; the hypervisor took CPU time in the last
# whole second; a warm-up cycle (left out of the statistics).
bool safe
bool rejected
bool saturated
bool steal
bool warmup
