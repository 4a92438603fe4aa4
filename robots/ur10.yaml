# A fixed-base UR10 (example-robot-data's model) on a 0.7 m pedestal, holding the tray as the
# paper's robot does: the same gripper turned 15 deg on the flange, the same tray mounting, the
# authors' limits and arm spheres. Home bends the arm more than the paper's (shoulder lift -60,
# elbow 120, wrist 1 -60 deg instead of -45, 90, -45): without a base to drive, the tray must be
# able to move away from the arm, and the paper's home leaves it 1.24 m out, near full reach.
description: >
  UR10 on a 0.7 m pedestal, the paper's gripper and tray mounting; at home the tray is level
  0.99 m in front of the pedestal and 0.78 m above the ground.

payload: 10    # [kg], the UR10's rated payload (Universal Robots): heavier arrangements get a warning

base:
  type: fixed

mount:
  - name: pedestal
    box: {size: [0.3, 0.3, 0.7], centre: [0, 0, 0.35]}

arm:
  urdf: {example_robot_data: ur_description/urdf/ur10_robot.urdf}
  root: base_link
  flange: tool0
  placement: {xyz: [0, 0, 0.7], rpy: [0, 0, -90 deg]}   # the arm reaches along +x of the world at home
  joints:
    - {name: shoulder_pan_joint, home: 90 deg, position: [-360 deg, 360 deg], velocity: 2.0, acceleration: 10, jerk: 80}
    - {name: shoulder_lift_joint, home: -60 deg, position: [-360 deg, 360 deg], velocity: 2.0, acceleration: 10, jerk: 80}
    - {name: elbow_joint, home: 120 deg, position: [-360 deg, 360 deg], velocity: 3.0, acceleration: 10, jerk: 80}
    - {name: wrist_1_joint, home: -60 deg, position: [-360 deg, 360 deg], velocity: 3.0, acceleration: 10, jerk: 80}
    - {name: wrist_2_joint, home: 90 deg, position: [-360 deg, 360 deg], velocity: 3.0, acceleration: 10, jerk: 80}
    - {name: wrist_3_joint, home: 75.06 deg, position: [-360 deg, 360 deg], velocity: 3.0, acceleration: 10, jerk: 80}

tool:
  - {name: gripper, rpy: [0, 0, 15 deg]}
tray: {xyz: [0.0367, -0.0004, 0.3086], rpy: [0, -90 deg, 180 deg]}

spheres:                 # as robots/thing.yaml, the pedestal's top for the base's
  - {name: objects, link: tray, offset: [0, 0, 0.07], radius: 0.25}
  - {name: shoulder, link: shoulder_link, radius: 0.15}
  - {name: wrist1, link: wrist_1_link, offset: [0, 0.0649, 0], radius: 0.15}
  - {name: wrist3, link: wrist_3_link, offset: [0, 0.0922, 0], radius: 0.15}
  - {name: forearm1, link: forearm_link, offset: [0, 0.010959, 0.2], radius: 0.15}
  - {name: forearm2, link: forearm_link, offset: [0, 0.010959, 0.4], radius: 0.15}
  - {name: pedestal, link: pedestal, offset: [0, 0, 0.5], radius: 0.25}

self_collision:
  - [objects, shoulder]
  - [objects, forearm1]
  - [objects, forearm2]
  - [objects, pedestal]
