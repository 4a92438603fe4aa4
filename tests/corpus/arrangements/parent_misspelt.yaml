# expect: object 'cup': field 'parrent': unknown key (did you mean 'parent'?)
objects:
  - {name: cup, shape: cylinder, radius: 0.03, height: 0.1, mass: 0.2, parrent: tray}
contacts:
  - {between: [tray, cup], mu: 0.5}
