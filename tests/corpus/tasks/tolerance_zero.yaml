# expect: waypoint #1: field 'tolerance'
kind: waypoints
waypoints: [{position: [1, 0, 0], tolerance: 0}]
