# expect: field 'kind': must be one of waypoints, ee_path, joint_path (got 'orbit')
kind: orbit
