# Graph-wide parameters: generated from bruce_common.params.SHARED_PARAMS by scripts/gen_params_yaml.py; edit values here.
# Every node that declares one of them reads it from here (a ROS 2 wildcard section): launch with --params-file common.yaml --params-file <node>.yaml.
/**:
  ros__parameters:
    control_rate_hz: 500.0  # the control loop's rate: sensors published, the state estimated and torques commanded once per period [Hz] (the paper: 500)
    step_length_max: 0.2  # reachability: |l_x| of a step in its frame [m]
    step_width_min: 0.05  # reachability: inner lateral bound of a step (the legs never cross) [m]
    step_width_max: 0.25  # reachability: outer lateral bound of a step [m]
    foothold_cop_offset: 0.012  # the planner's foothold, the LIPM's pivot, lies this far behind the sole centre along the foot (heel to toe); the planner measures the stance point there and the WBC lands the swing sole this far ahead of the planned foothold (0 = the sole centre, the paper's; 0.012 = where the WBC's centre of pressure sits, 1.2 cm behind the sole centre: the zero command's forward drift of 0.056 m/s goes; docs/gait.md) [m]
    lipm_drag: [0.7, 0.553]  # the drag per unit mass on the CoM along the heading and across it, in the planner's LIPM (c'' = omega^2 (c - p) - beta c'): the stance joints' damping around rest, joint_kd S^T S / m at the stand posture: 0.70, 0.553 (scripts/stance_drag.py) [1/s]; 0 = the paper's LIPM. With foothold_cop_offset 0.012 the walk is on the plan (vel_scale 0.94 / 0.98, offset 0.003; the paper's LIPM 1.14 / 1.26, -0.058), the push grid at >= 80 % of the LIPM bound as often (395 of 400 walks on 10 seeds, 394), with less margin beyond (the worst cell 1.25 N s against 1.50; docs/gait.md, session 14)
