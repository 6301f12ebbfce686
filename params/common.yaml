# Graph-wide parameters: generated from bruce_description.params.SHARED_PARAMS by scripts/gen_params_yaml.py; edit values here.
# Every node that declares one of them reads it from here (a ROS 2 wildcard section): launch with --params-file common.yaml --params-file <node>.yaml.
/**:
  ros__parameters:
    control_rate_hz: 500.0  # the control loop's rate: sensors published, the state estimated and torques commanded once per period [Hz] (the paper: 500)
