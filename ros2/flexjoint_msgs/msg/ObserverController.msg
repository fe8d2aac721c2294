# The observer-controller's own terms at one cycle, as the law used them:
# the estimate z_hat in the observer's coordinates (z1 the motor angle, z2
# its rate, z3 and z4 their next derivatives; the paper's eq. 56-58), the
# adaptive gains theta of the observer, the switching gain eta of the
# controller and the sliding variable s. The estimate in joint terms is on
# /flexjoint/estimated_joint_states.

# stamp: the sample's time (wall clock).
std_msgs/Header header
uint64 seq
float64[4] z_hat
float64[4] theta
float64 eta
float64 s
