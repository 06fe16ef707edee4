# Software in the loop: the simulated session of config/sim.yaml, but the control process
# drives the arm over CAN (the WAM driver), the sim process answers as the WAM (its emulator).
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
                                     # 5-15 ms; the real WAM keeps 0.006
  spin: 0.0                          # sleep only: on 2 cores the planner needs that CPU
mocap:
  rate_hz: 100.0                     # the paper's simulation; the lab's OptiTrack runs at 125 Hz
  noise_std: [0.002, 0.002, 0.004]
sim:
  seed: 0
runtime:
  mocap_source: natnet               # the simulated cameras serve NatNet on 127.0.0.1
  robot: can                         # software in the loop: the control process drives the
                                     # sim process's WAM emulator over the CAN bus
can:
  interface: juggle_shm              # the lab: socketcan / can0 (bitrate from `ip link`)
  channel: juggle-sil
  bitrate: 1000000
  node: 0
  emulator_node: 1
  velocity_limit: 6.0                # [m/s] safety module velocity fault: juggling moves the
                                     # end point at up to 4.6-5.1 m/s (Barrett's samples: 1.5)
  torque_limit: 8000
  heartbeat_timeout: 0.2
  recv_spin: 0.0                     # the reply waits for the sim process's loop anyway
