# Dexter (Hart, Sen & Grupen §VI) in PyBullet: a pan/tilt stereo head on a torso, two Franka Panda arms
# (loaded from pybullet_data, not copied), a table, a red ball with a blue patch and a window-like distractor.
# Found by name: `--robot dexter`.  The schema is every robot's (dedsctl/backends/robotfile.py); what is
# Dexter's own is under settings: (robots/dexter/settings.py).  Every number is a documented setting
# (docs/dexter.md).
name: dexter
description: the bimanual humanoid of Hart, Sen & Grupen (ICDL 2008), two Pandas and a stereo head
module: __init__.py           # the package: settings, world, sensors, body, laws, experimenter, session
urdf: head.urdf               # the main model: torso + pan/tilt head + two optical camera frames (generate_urdf.py)
base_link: torso
programs: programs.yaml       # the paper's policies, by hand (Figs. 3, 6, 9)
models:                       # the world's other models; "pybullet_data:" paths are loaded from pybullet_data
  left_arm: {urdf: "pybullet_data:franka_panda/panda.urdf", base: [0.0, 0.30, 0.45], yaw: 0.0}
  right_arm: {urdf: "pybullet_data:franka_panda/panda.urdf", base: [0.0, -0.30, 0.45], yaw: 0.0}
  table: {urdf: table.urdf, base: [0.0, 0.0, 0.0]}
  window: {urdf: window.urdf, base: [0.0, 0.0, 0.0]}
  ball: {urdf: ball.urdf, base: [0.45, 0.05, 0.73], free: true}
resources:                    # model: which model's joints and links (absent: the main model, urdf)
  head: {joints: [head_pan, head_tilt]}
  left_arm:
    model: left_arm
    joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
    links: {hand: panda_grasptarget}
  left_hand:
    model: left_arm
    joints: [panda_finger_joint1, panda_finger_joint2]
    links: {tip0: panda_leftfinger, tip1: panda_rightfinger}
laws:                         # spec law -> law kind (laws.py)
  saccade: {kind: saccade}
  track: {kind: track}
  reach: {kind: reach}
  grab: {kind: grab}
  cond: {kind: cond}
physics:                      # what Dexter's world reads of the shared physics settings
  time_step: 0.004166667      # 1/240 s
  control_every: 4            # physics steps per control tick (60 Hz)
  solver_iterations: 100
  friction: 1.0               # fingers, ball, table
execution:                    # the runtime's convergence and settling (dedsctl/control/runtime.py)
  timeout: 2.5                # s of simulated time per action
  settle: 0.2
  observe_window: 0.1
  conv_window: 0.2
  conv_eps: -1.0e-3
  min_time: 0.25
  reset_settle: 0.3
settings:
  world:
    arm_home: [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785]   # both arms; the hand points down
    finger_open: 0.04           # m per finger
    finger_position_gain: 0.02  # soft finger servos: the grab force loop regulates contact force through them
    head_home: [0.0, 0.75]      # pan, tilt (rad): looking at the table
    ball_rolling_friction: 0.002
    neck: [-0.22, 0.0, 1.15]    # must equal generate_urdf.py (a test checks it against PyBullet)
    tilt_offset: 0.08
    eyes: [0.06, 0.04]
    baseline: 0.12
  camera:
    width: 640                  # the analytic camera (triangulation, Jacobians)
    height: 480
    fov_y_deg: 60.0
    render: [64, 48]            # rendered segmentation images (checks, snapshots)
    near: 0.05
    far: 6.0
    pixel_noise: 0.5            # px, Gaussian, on every feature coordinate the sensor reports
    motion_window: 0.5          # s over which the motion detector integrates
  features:                     # what each visual feature responds to, and its detection threshold
    motion: {entities: [ball], min_area: 30, min_motion: 0.005}    # px at 640x480; m within motion_window
    saturated: {entities: [ball, window], min_area: 30}
    blue: {entities: [patch], min_area: 150, min_facing: 0.3}      # cos between patch normal and view ray
  experimenter:                 # the scripted experimenter of §VI (seeded per episode; docs/dexter.md)
    park: [-1.5, 0.0, 0.03]     # where an object not presented waits: on the floor behind the robot, unseen
    stage1:
      present: 0.3              # P(a motion cue is presented in an episode) -- "roughly 30 % of the time"
      direction: [0.2, 0.3]     # pan, tilt (rad): the side it hands from, raised to the top edge of the home view
      spread: 0.08              # rad, uniform jitter of the direction
      distance: [0.7, 0.9]      # m from the cameras, uniform
      amplitude: 0.03           # m, lateral waving of the held object
      frequency: 0.5            # Hz
    stage2:
      graspable: 0.25           # P(a graspable object is presented)
      handed: 0.5               # P(handed to the robot | presented); else placed on the table
      table: [[0.38, 0.52], [0.0, 0.20]]       # x, y ranges (m) of a placement on the table
      hand: [[0.30, 0.42], [0.05, 0.20], [0.90, 1.0]]  # x, y, z ranges of a handed object
    stage3:
      close: 0.25               # P(held close to the cameras, blue patch facing them: visible at once)
      close_distance: 0.40      # m along the home gaze
      table: [[0.40, 0.50], [0.02, 0.14]]
    release_force: 1.0          # N on each fingertip, held 0.2 s: the experimenter lets go of a handed object
  law_settings:                 # gains, rates and tolerances of the laws (docs/dexter.md; defaults in body.py)
    saccade_gain: 6.0           # 1/s
    head_rate: 2.0              # rad/s
    saccade_tol: 0.03           # rad
    saccade_grid: [13, 9]       # pan x tilt cells of Pr(theta_head | u = u0), uniform until learning
    track_gain: 10.0            # 1/s on the pixel error
    track_rate: 900.0           # px/s
    track_tol: 25.0             # px (640x480): the cyclopean point from the image centre
    track_holds_head: true      # no cue: track keeps the head, so saccade <| track is track (docs/dexter.md)
    reach_feature: saturated    # the Cartesian stream reach takes its target from
    approach: 0.10              # m above the target the hand passes first
    waypoint_tol: 0.02          # m
    hand_speed: 0.25            # m/s
    orient_gain: 3.0            # 1/s on the grasp-orientation error
    reach_tol: 0.03             # m
    arm_windup: 0.05            # rad: a blocked arm law leaves the arm where it is, not pressing (docs/dexter.md)
    workspace: [0.0, 0.30, 0.783, 0.78]   # shoulder x, y, z and reach radius (m) of the left arm
    f_ref: 5.0                  # N per fingertip
    grab_gain: 18.0             # 1/s on the force error
    force_rate: 120.0           # N/s
    finger_stiffness: 1000.0    # N/m: the force Jacobian -K
    grab_tol: 1.5               # N
    contact_force: 0.2          # N for a fingertip to be in contact
    near_floor: 0.40            # m along the gaze: where phi_cond stops improving
    cond_speed: 0.15            # m/s
    cond_tol: 0.05              # relative, over the floor
