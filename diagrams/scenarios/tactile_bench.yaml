# One arm whose hand carries the tactile pin, over a row of textured plates: the dynamic tactile
# sensing of the thesis (O. Kroemer, PhD thesis, TU Darmstadt, 2015, Section 6.4.1).
# The plant runs at the sensor rate (5 kHz): the pin's contact force is sampled every step.
name: tactile_bench
# Drake's MultibodyPlantConfig; the fields not listed keep Drake's defaults (and
# simulator_config, Drake's SimulatorConfig, is Drake's default)
plant_config:
  time_step: 0.0002
  discrete_contact_approximation: sap
  contact_model: hydroelastic_with_fallback
  contact_surface_representation: polygon
control_period: 0.002
arms:
  - name: arm
    hand_name: hand
    # the pin on a passive spring joint (500 N/m, 2 g): a welded pin on the 0.58 kg hand cannot
    # follow a texture at tens of Hz and bounces from crest to crest
    hand_model: hand_sprung_pin.sdf
    base_xyz: [0.0, 0.0, 0.75]
    base_rpy_deg: [0.0, 0.0, 0.0]
    # palm facing down; the pin tip is 4.85 cm below the palm pad and 8 mm to its +y side:
    # here 1 mm above the first plate
    initial_hand_xyz: [0.57, -0.008, 0.8055]
    initial_hand_rpy_deg: [180.0, 0.0, 180.0]
    joint_seed: [0.0, 1.0, 0.0, -1.5, 0.0, 0.6, 0.0]
    initial_grip: 0.0
table:
  model: table.sdf
  top_xyz: [0.6, 0.0, 0.75]
plates:
  - {name: ridges_2mm, kind: ridges, params: {period: 0.002, depth: 0.0003}, xyz: [0.6, 0.0, 0.756]}
  - {name: ridges_4mm, kind: ridges, params: {period: 0.004, depth: 0.0004}, xyz: [0.6, 0.03, 0.756]}
  - {name: mosaic, kind: mosaic, params: {tile_size: 0.01}, seed: 4, xyz: [0.6, -0.03, 0.756]}
# no contact-distribution pair: the pin's force goes to the vibration sensor directly; add e.g.
# {name: pin.surface, body_a: "hand::pin", body_b: "ridges_2mm::plate"} to export contact.pin.surface
contact_pairs: []
vibration:
  sensing_joint: "hand::pin_joint"
  pin_body: "hand::pin"
  rate_hz: 5000.0
  window_s: 0.05
  axis: [0.0, 0.0, 1.0]
  robot_hum_hz: 120.0
  robot_hum_amplitudes: [0.004, 0.002, 0.001]
  robot_broadband_std: 0.001
  noise_seed: 0
