# expect: expected a mapping
- x
