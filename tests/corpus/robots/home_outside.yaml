# expect: home 7.85398 is outside the position limits
description: 'UR10 on a 0.7 m pedestal, the paper''s gripper and tray mounting; at
  home the tray is level 0.99 m in front of the pedestal and 0.78 m above the ground.

  '
payload: 10
base:
  type: fixed
mount:
- name: pedestal
  box:
    size:
    - 0.3
    - 0.3
    - 0.7
    centre:
    - 0
    - 0
    - 0.35
arm:
  urdf:
    example_robot_data: ur_description/urdf/ur10_robot.urdf
  root: base_link
  flange: tool0
  placement:
    xyz:
    - 0
    - 0
    - 0.7
    rpy:
    - 0
    - 0
    - -90 deg
  joints:
  - name: shoulder_pan_joint
    home: 90 deg
    position:
    - -360 deg
    - 360 deg
    velocity: 2.0
    acceleration: 10
    jerk: 80
  - name: shoulder_lift_joint
    home: 450 deg
    position:
    - -360 deg
    - 360 deg
    velocity: 2.0
    acceleration: 10
    jerk: 80
  - name: elbow_joint
    home: 120 deg
    position:
    - -360 deg
    - 360 deg
    velocity: 3.0
    acceleration: 10
    jerk: 80
  - name: wrist_1_joint
    home: -60 deg
    position:
    - -360 deg
    - 360 deg
    velocity: 3.0
    acceleration: 10
    jerk: 80
  - name: wrist_2_joint
    home: 90 deg
    position:
    - -360 deg
    - 360 deg
    velocity: 3.0
    acceleration: 10
    jerk: 80
  - name: wrist_3_joint
    home: 75.06 deg
    position:
    - -360 deg
    - 360 deg
    velocity: 3.0
    acceleration: 10
    jerk: 80
tool:
- name: gripper
  rpy:
  - 0
  - 0
  - 15 deg
tray:
  xyz:
  - 0.0367
  - -0.0004
  - 0.3086
  rpy:
  - 0
  - -90 deg
  - 180 deg
spheres:
- name: objects
  link: tray
  offset:
  - 0
  - 0
  - 0.07
  radius: 0.25
- name: shoulder
  link: shoulder_link
  radius: 0.15
- name: wrist1
  link: wrist_1_link
  offset:
  - 0
  - 0.0649
  - 0
  radius: 0.15
- name: wrist3
  link: wrist_3_link
  offset:
  - 0
  - 0.0922
  - 0
  radius: 0.15
- name: forearm1
  link: forearm_link
  offset:
  - 0
  - 0.010959
  - 0.2
  radius: 0.15
- name: forearm2
  link: forearm_link
  offset:
  - 0
  - 0.010959
  - 0.4
  radius: 0.15
- name: pedestal
  link: pedestal
  offset:
  - 0
  - 0
  - 0.5
  radius: 0.25
self_collision:
- - objects
  - shoulder
- - objects
  - forearm1
- - objects
  - forearm2
- - objects
  - pedestal
