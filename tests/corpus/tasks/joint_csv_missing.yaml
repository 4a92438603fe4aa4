# expect: missing.csv: cannot read file
kind: joint_path
file: missing.csv
