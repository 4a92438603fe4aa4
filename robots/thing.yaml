# The paper's robot (Heins & Schoellig): a Clearpath Ridgeback omnidirectional base carrying a
# UR10 on the authors' arch, the tray held by a gripper on the flange. The mounting chain and the
# collision spheres are those of the authors' robot description (docs/design.md §Robot).
description: >
  Ridgeback base + arch + UR10 (the paper's "Thing"); the tray's top centre is 1.508 m ahead of,
  0.174 m left of and 0.729 m above the base origin at home.

payload: 10    # [kg], the UR10 arm's rated payload (Universal Robots): heavier arrangements get a warning

base:
  type: planar           # world-aligned x, y (prismatic) and yaw (revolute), in that order
  x:   {home: -1.0, position: [-10, 10], velocity: 1.1, acceleration: 2.5, jerk: 20}
  y:   {home: 1.0, position: [-10, 10], velocity: 1.1, acceleration: 2.5, jerk: 20}
  yaw: {home: 0.0, position: [-10, 10], velocity: 2.0, acceleration: 1.0, jerk: 20}
  box: {size: [0.96, 0.79, 0.268], centre: [0, 0, 0.144]}   # the chassis, 0.01 m clear of the ground

mount:                   # fixed links from the base's top to the arm
  - name: arch_link
    xyz: [0, 0, 0.278]
    rpy: [0, 0, 90 deg]
    box: {size: [0.3, 0.3, 0.375], centre: [0.01, -0.27, 0.1875]}   # the arch column under the arm

arm:
  urdf: {example_robot_data: ur_description/urdf/ur10_robot.urdf}
  root: base_link
  flange: tool0
  placement: {xyz: [0.01, -0.27, 0.375], rpy: [0, 0, 180 deg]}    # the UR10's base on the arch
  joints:                # the authors' limits: +-2 pi, 2 or 3 rad/s, 10 rad/s², 80 rad/s³
    - {name: shoulder_pan_joint, home: 90 deg, position: [-360 deg, 360 deg], velocity: 2.0, acceleration: 10, jerk: 80}
    - {name: shoulder_lift_joint, home: -45 deg, position: [-360 deg, 360 deg], velocity: 2.0, acceleration: 10, jerk: 80}
    - {name: elbow_joint, home: 90 deg, position: [-360 deg, 360 deg], velocity: 3.0, acceleration: 10, jerk: 80}
    - {name: wrist_1_joint, home: -45 deg, position: [-360 deg, 360 deg], velocity: 3.0, acceleration: 10, jerk: 80}
    - {name: wrist_2_joint, home: 90 deg, position: [-360 deg, 360 deg], velocity: 3.0, acceleration: 10, jerk: 80}
    - {name: wrist_3_joint, home: 75.06 deg, position: [-360 deg, 360 deg], velocity: 3.0, acceleration: 10, jerk: 80}

tool:                    # fixed links from the flange to the tray
  - {name: gripper, rpy: [0, 0, 15 deg]}                          # the gripper's mounting is turned 15 deg
tray: {xyz: [0.0367, -0.0004, 0.3086], rpy: [0, -90 deg, 180 deg]}  # frame e: the tray's top centre

# The authors' spheres, in example-robot-data's UR10 link frames: its forearm_link sits at the
# elbow with y on the joint axis, 0.049 m out from the shoulder-pan plane, so their forearm
# centres (0.2 and 0.4 m toward the wrist, 0.06 m out) are y 0.011 here, their wrist-1 centre
# y 0.065, and their wrist-3 centre (the flange) 0.0922 m along y of wrist_3_link.
spheres:
  - {name: objects, link: tray, offset: [0, 0, 0.07], radius: 0.25}
  - {name: shoulder, link: shoulder_link, radius: 0.15}
  - {name: wrist1, link: wrist_1_link, offset: [0, 0.0649, 0], radius: 0.15}
  - {name: wrist3, link: wrist_3_link, offset: [0, 0.0922, 0], radius: 0.15}
  - {name: forearm1, link: forearm_link, offset: [0, 0.010959, 0.2], radius: 0.15}
  - {name: forearm2, link: forearm_link, offset: [0, 0.010959, 0.4], radius: 0.15}
  - {name: base, link: base_link_mobile, radius: 0.5}

# The balanced objects against the links that can swing into them (the wrist spheres touch the
# objects' sphere at home by design, the tray being mounted on the wrist, so they are left out).
self_collision:
  - [objects, shoulder]
  - [objects, forearm1]
  - [objects, forearm2]
  - [objects, base]
