# Two arms with hands facing a box on a table: the bimanual grasp-and-lift of the thesis
# (O. Kroemer, PhD thesis, TU Darmstadt, 2015, Section 5.5.2).
# World: z up, the robot looks along +x, "left" is +y. Lengths in metres, times in seconds.
name: bimanual_box
# Drake's MultibodyPlantConfig; the fields not listed keep Drake's defaults (and
# simulator_config, Drake's SimulatorConfig, is Drake's default)
plant_config:
  # 5 ms: the grasp, push and lift match the 1 ms step to within 1 mm of box travel and 1 % of
  # the squeeze force, and the closed loop runs ~3x faster (docs/ports.md, "Time step")
  time_step: 0.005
  # lagged: SAP's and "similar"'s convex approximations add a gliding normal velocity to
  # sliding contact, which makes a box pushed across the table hop off it
  discrete_contact_approximation: lagged
  contact_model: hydroelastic_with_fallback
  contact_surface_representation: polygon
control_period: 0.01
arms:
  - name: left_arm
    hand_name: left_hand
    base_xyz: [0.0, 0.32, 0.75]
    base_rpy_deg: [0.0, 0.0, 0.0]
    initial_hand_xyz: [0.6, 0.32, 1.0]
    initial_hand_rpy_deg: [0.0, 180.0, 0.0]
    joint_seed: [0.0, 0.7, 0.0, -1.3, 0.0, 1.1, 0.0]
    initial_grip: 0.0
  - name: right_arm
    hand_name: right_hand
    base_xyz: [0.0, -0.32, 0.75]
    base_rpy_deg: [0.0, 0.0, 0.0]
    initial_hand_xyz: [0.6, -0.32, 1.0]
    # the same palm orientation as the left hand: [180, 0, 0] puts the last joint at its limit
    initial_hand_rpy_deg: [0.0, 180.0, 0.0]
    joint_seed: [0.0, 0.7, 0.0, -1.3, 0.0, 1.1, 0.0]
    initial_grip: 0.0
table:
  model: table.sdf
  top_xyz: [0.6, 0.0, 0.75]
boxes:
  - name: box
    size: [0.2, 0.3, 0.15]
    mass: 1.0
    mu: 1.0
    xyz: [0.6, 0.0, 0.825]
    yaw_deg: 0.0
    compliant: true
    hydroelastic_modulus: 1.0e6
contact_pairs:
  # each hand's palm, fingers and pin pooled; distributions in the box frame
  - name: left_hand.box
    body_a: ["left_hand::palm", "left_hand::finger_left", "left_hand::finger_right", "left_hand::pin"]
    body_b: ["box::box"]
  - name: right_hand.box
    body_a: ["right_hand::palm", "right_hand::finger_left", "right_hand::finger_right", "right_hand::pin"]
    body_b: ["box::box"]
  - {name: box.table, body_a: ["box::box"], body_b: ["table::table"], frame_body: "box::box"}
vibration:
  sensing_joint: "left_hand::finger_right_joint"
  pin_body: "left_hand::finger_right"
  # the finger joint's contact force, pressing positive, is the z entry of the sensed vector;
  # sensing that axis (not |F|) keeps the sensor linear, so it runs as C++ primitives
  # (systems.tactile.make_linear_vibration_sensor); the force never pulls, so both read the same
  axis: [0.0, 0.0, 1.0]
  # one sample per plant step: the contact force only changes at the plant's 5 ms steps
  rate_hz: 200.0
  window_s: 0.05
