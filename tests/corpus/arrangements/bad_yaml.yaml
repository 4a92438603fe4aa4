# expect: not valid YAML
objects: [
