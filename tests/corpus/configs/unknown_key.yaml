# expect: field 'warp'
warp: 9
