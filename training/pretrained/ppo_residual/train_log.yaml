- timesteps: 6002688
  timesteps_this_call: 6002688
  wall_time_s: 538.1
  interrupted: false
- timesteps: 16005120
  timesteps_this_call: 10002432
  wall_time_s: 554.0
  interrupted: false
