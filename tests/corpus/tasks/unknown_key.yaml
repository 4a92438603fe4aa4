# expect: field 'dwel': unknown key (did you mean 'dwell'?)
kind: waypoints
waypoints: [{position: [1, 0, 0], dwel: 1}]
