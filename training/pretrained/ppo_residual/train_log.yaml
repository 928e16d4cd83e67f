- timesteps: 16005120
  timesteps_this_call: 16005120
  wall_time_s: 722.8
  interrupted: false
  note: the committed model is the checkpoint at 2999808 vessel-steps, reached after 133 s
