# expect: no runs
name: x
