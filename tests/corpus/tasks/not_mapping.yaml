# expect: expected a mapping with a kind
- 1
- 2
