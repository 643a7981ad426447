# A rail hopper with a four-bar knee, as a plain URDF (what a CAD exporter writes)
# plus this side file: the base, the knee's loop closure, actuators, the foot, a posture.
urdf: fourbar_hopper.urdf
base: {type: rail, frame: torso}
closures:
  - {name: knee_loop, frame1: rocker_tip, frame2: shank_pin, type: point, plane_frame: thigh}
actuators:
  - {joint: hip, gear_ratio: 9, rotor_inertia_kg_m2: 3.0e-5}
  - {joint: crank_drive, peak_torque_nm: 18.0, full_torque_speed_rad_s: 20.0,
     no_load_speed_rad_s: 35.0, gear_ratio: 9, rotor_inertia_kg_m2: 3.0e-5}
contacts:
  - {name: foot, frame: foot, radius_m: 0.02}
nominal_posture: {hip: 0.15, crank_drive: -0.35}
