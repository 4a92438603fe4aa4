# expect: line 4: contains control character U+0001
base:
  type: fixed
# 
