# A fixed-base Franka Emika Panda (example-robot-data's model) holding the tray on a bracket
# from its flange, as the paper's robot holds it: the flange axis horizontal, the tray's centre
# 0.2 m out along it and its top 5 cm above it. The hand is left out (it hangs below the
# flange, panda_link8).
description: >
  Fixed-base Franka Panda, tray on a bracket from the flange (panda_link8); home holds the
  tray level 0.6 m in front of and 0.5 m above the arm's base.

payload: 3    # [kg], the Panda's rated payload (Franka Emika): heavier arrangements get a warning

base:
  type: fixed

arm:
  urdf: {example_robot_data: panda_description/urdf/panda.urdf}
  root: panda_link0
  flange: panda_link8
  joints:                # the URDF's position and velocity limits; Franka's acceleration limits
    - {name: panda_joint1, home: 0.0, acceleration: 15, jerk: 80}
    - {name: panda_joint2, home: 0.1241, acceleration: 7.5, jerk: 80}
    - {name: panda_joint3, home: 0.5782, acceleration: 10, jerk: 80}
    - {name: panda_joint4, home: -2.0423, acceleration: 12.5, jerk: 80}
    - {name: panda_joint5, home: -1.5363, acceleration: 15, jerk: 80}
    - {name: panda_joint6, home: 1.395, acceleration: 20, jerk: 80}
    - {name: panda_joint7, home: -0.9866, acceleration: 20, jerk: 80}

tray: {xyz: [-0.05, 0, 0.2], rpy: [0, -90 deg, 0]}   # frame e: its z is the flange's -x

spheres:
  - {name: objects, link: tray, offset: [0, 0, 0.07], radius: 0.2}
  - {name: shoulder, link: panda_link1, radius: 0.12}
  - {name: elbow, link: panda_link4, radius: 0.1}
  - {name: wrist, link: panda_link6, radius: 0.1}

self_collision:
  - [objects, shoulder]
  - [objects, elbow]
