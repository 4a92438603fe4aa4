# expect: expected a mapping
- base
- arm
