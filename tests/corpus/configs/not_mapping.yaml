# expect: expected a mapping
- 1
