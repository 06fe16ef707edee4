# The default configuration: a simulated juggling session with the scripted partner.
# Only what differs from the documented defaults needs to be here; `juggle config show`
# prints the resolved configuration and docs/configuration.md lists every setting.
balls:
  count: 3
catch:
  plane_z: 1.0
throw:
  target: [1.30, 0.70, 1.00]
  flight_time: 0.9
control:
  rate_hz: 500.0
  kp: [150.0, 150.0, 150.0, 150.0]   # the paper's uniform gains
  kd: [10.0, 10.0, 10.0, 10.0]
  stale_after: 0.05                  # juggle run: the simulated WAM is a process on a machine
                                     # without a real-time kernel, and the scripted partner's
                                     # aim (an ODE solve per throw) stalls its physics for
                                     # 10-30 ms; the real WAM keeps 0.006
mocap:
  rate_hz: 100.0                     # the paper's simulation; the lab's OptiTrack runs at 125 Hz
  noise_std: [0.002, 0.002, 0.004]
sim:
  seed: 0
