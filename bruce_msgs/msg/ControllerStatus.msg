# Mode and health of a controller node (WBC, planner).
uint8 MODE_IDLE=0
uint8 MODE_STANDING=1
uint8 MODE_WALKING=2
uint8 MODE_DAMPING=3
uint8 MODE_FALLEN=4
uint8 MODE_FAULT=5

std_msgs/Header header
string node                # which node reports
uint8 mode
float64 tick_time_us       # whole control tick, median of the last 200 ticks [us]
float64 tick_time_us_p99   # 99th percentile of the last 1000 ticks [us]
float64 qp_solve_time_us   # QP solve alone [us]
int32 qp_status            # backend status code (1 = solved)
uint32 qp_failures         # failures since start
uint32 deadline_misses     # ticks over budget since start
string reason              # why the mode is what it is
