# expect: waypoint #2: field 'position.1'
kind: waypoints
waypoints:
  - {position: [1, 0, 0]}
  - {position: [1, .nan, 0]}
