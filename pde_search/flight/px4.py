"""PX4 multicopter missions (placeholder layout; the model follows)."""
K_CRUISE = 0
K_VEL_MAX = 1
K_ACCEL = 2
K_JERK = 3
K_TRAJ_P = 4
K_RADIUS = 5
K_YAW_RATE = 6
K_YAW_ACCEL = 7
K_YAW_ERR = 8
K_START_LATENCY = 9
K_YAW_STEP = 10
N_PARAMS = 11
