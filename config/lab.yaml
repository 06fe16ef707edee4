# The real lab: the 4-DoF WAM on a CAN adapter and OptiTrack Motive streaming NatNet from its
# own PC. No sim process runs (runtime.world: lab): no simulated balls, partner or ground
# truth; summary.json reports what the tracker saw ("tracked"), and no "robot" results.
# Only what differs from the documented defaults needs to be here; `juggle config show
# config/lab.yaml` prints the resolved configuration and docs/configuration.md lists every
# setting. Check it with `juggle config check config/lab.yaml`, the WAM alone with
# `juggle wam check config/lab.yaml`, the cameras with `juggle mocap listen config/lab.yaml`.
#
# LAB MUST SET: natnet.server and natnet.local (the addresses below are placeholders), and the
# capture-to-world transform natnet.up_axis / yaw_deg / offset from the calibration.
balls:
  count: 3
catch:
  plane_z: 1.0
throw:
  target: [1.30, 0.70, 1.00]         # the partner's hand in the world frame [m]: measure it
  flight_time: 0.9
control:
  rate_hz: 500.0                     # the paper's 500 Hz control loop
  kp: [150.0, 150.0, 150.0, 150.0]   # the paper's uniform gains
  kd: [10.0, 10.0, 10.0, 10.0]
  stale_after: 0.006                 # the strict default: 3 periods at 500 Hz; a WAM state
                                     # older than this stops the arm safely (sim.yaml and
                                     # sil.yaml relax it for a simulated WAM without a
                                     # real-time kernel; the real arm must not)
mocap:
  rate_hz: 125.0                     # the lab's OptiTrack runs at 125 Hz (paper, section IV);
                                     # set Motive's camera frame rate to match
runtime:
  world: lab                         # no sim process: the real robot and cameras
  robot: can                         # the WAM over CAN (the can section below)
  mocap_source: natnet               # Motive's NatNet stream (the natnet section below)
  # CPU pinning for a lab PC with at least 4 cores (a missing CPU only warns, see
  # processes.json): the control loop alone on the last one (boot with isolcpus=3 for the best
  # timing), the planner's SQP on its own core, the 125 Hz mocap and tracking loops together,
  # the logger with the rest of the system on CPU 0.
  control_cpu: 3
  planning_cpu: 2
  mocap_cpu: 1
  tracking_cpu: 1
  logger_cpu: 0
  sim_cpu: -1                        # there is no sim process in the lab
  control_priority: 80               # SCHED_FIFO tiers for the whole pipeline (control 80,
                                     # mocap 60, tracking 55, supervisor 50, planning 40,
                                     # logger 20: the defaults). Needs rtprio for the
                                     # operator's user, e.g. limits.conf
                                     # '@realtime - rtprio 95'; without it every process
                                     # runs at its runtime.<name>_nice and juggle run warns
                                     # that other work on this PC can starve the pipeline
  lock_memory: true                  # mlockall: no page faults in the control loop
can:
  interface: socketcan               # the Linux SocketCAN driver of the adapter (PEAK,
                                     # Kvaser, ... also have python-can's pcan / kvaser)
  channel: can0                      # `ip link set can0 up type can bitrate 1000000` first
  bitrate: 1000000                   # the WAM's bus: 1 Mbit/s (SocketCAN takes it from
                                     # `ip link`; pcan / kvaser use this)
  velocity_limit: 6.0                # [m/s] safety module velocity fault: juggling moves the
                                     # end point at up to 4.6-5.1 m/s (Barrett's samples: 1.5)
  torque_limit: 8000                 # [puck counts] safety module torque fault (max 8191)
  activate_timeout: 60.0             # [s] the operator presses Shift-activate on the pendant
                                     # within this long after `juggle run` starts
natnet:
  server: 192.168.1.100              # PLACEHOLDER: the Motive PC's address on the camera
                                     # network (Motive: Streaming pane, Local Interface)
  local: 192.168.1.20                # PLACEHOLDER: this PC's address on that network (the
                                     # sockets bind to it, the multicast group is joined on it)
  command_port: 1510                 # Motive's defaults
  data_port: 1511
  multicast: true                    # Motive's default Transmission Type; false for Unicast
  group: 239.255.42.99               # Motive's default multicast group
  version: "3.0"                     # until Motive's SERVERINFO names its own
  source: unlabeled                  # the balls are Motive's loose (unlabeled) markers
  up_axis: y                         # Motive's default up axis
  yaw_deg: 0.0                       # PLACEHOLDER: capture-to-world yaw and offset from the
  offset: [0.0, 0.0, 0.0]            # calibration (the world origin: floor below the shoulder)
  connect_timeout: 30.0              # [s] for Motive's SERVERINFO at the start
