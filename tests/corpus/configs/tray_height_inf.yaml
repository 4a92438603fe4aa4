# expect: field 'min_tray_height'
min_tray_height: .inf
