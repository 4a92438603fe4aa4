# expect: waypoint #1: field 'position.0': must be within
kind: waypoints
waypoints: [{position: [25, 0, 0]}]
