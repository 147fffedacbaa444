# One discrete (or segmented) motion step of a revtool run.
# Published on /revtool/action once per step, stamped at the step's end.
# Units: metres and radians; the robot frame is REP 103 (x forward, z up, rotation CCW).

std_msgs/Header header          # stamp = end of the step (simulation clock); frame_id = base_link
builtin_interfaces/Time start   # start of the step (simulation clock)
uint32 episode                  # episode id within the run
uint32 step                     # step index within the run (0-based)
string action                   # action label, e.g. "F" (empty for continuous motion)
int32 action_id                 # index into the run's action set (-1 for continuous motion)
float64[2] action_vec           # commanded motion [m_trans, m_rot]
float64[2] achieved_delta       # ground-truth motion in the start pose's frame [m_trans, m_rot]
float64[2] odom_delta           # wheel-odometry motion [m_trans, m_rot]
bool collision                  # ground truth: the body touched an obstacle during the step (evaluation only)
bool stalled                    # the motors stalled and the command timed out "reporting success"
float64 completed               # fraction of the commanded motion achieved (0..1)
float64 reward                  # reward used by the RL baseline (App. A / App. B definition in the run metadata)
