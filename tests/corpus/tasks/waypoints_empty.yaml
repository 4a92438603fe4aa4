# expect: field 'waypoints'
kind: waypoints
waypoints: []
