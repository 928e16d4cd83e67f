- timesteps: 6008832
  timesteps_this_call: 6008832
  wall_time_s: 683.4
  interrupted: false
