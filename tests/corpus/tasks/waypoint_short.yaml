# expect: waypoint #1: field 'position'
kind: waypoints
waypoints: [{position: [1, 0]}]
