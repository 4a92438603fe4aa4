# expect: field 'kind': must be one of
waypoints: [{position: [1, 0, 0]}]
