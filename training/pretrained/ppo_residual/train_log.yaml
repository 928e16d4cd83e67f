- timesteps: 16005120
  timesteps_this_call: 16005120
  wall_time_s: 885.4
  interrupted: false
  note: the committed model is the checkpoint at 14749056 vessel-steps, reached after 818 s (a second training run shared the machine)
