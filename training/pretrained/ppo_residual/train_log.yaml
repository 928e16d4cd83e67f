- timesteps: 16005120
  timesteps_this_call: 16005120
  wall_time_s: 708.6
  interrupted: false
  note: the committed model is the checkpoint at 14249088 vessel-steps, reached after 635 s
